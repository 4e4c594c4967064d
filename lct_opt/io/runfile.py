"""The run file: what a command's run depended on (wall times, host), kept apart from results.

Owns ``run.json`` beside a command's outputs, so that re-running a deterministic command
leaves every other file byte-identical. Must not hold any number a result depends on.
"""

from __future__ import annotations

import platform
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lct_opt.io.atomic import atomic_write_json

RUN_FILE = "run.json"
"""Name of the run file in an output folder."""


def run_facts() -> dict[str, Any]:
    """Facts of this process: host name, Python and lct-opt versions, UTC time."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("lct-opt")
    except PackageNotFoundError:
        v = "0+unknown"
    return {
        "host": platform.node(),
        "python": sys.version.split()[0],
        "lct_opt": v,
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def write_run_file(
    out: str | Path, command: str, timings: Mapping[str, Any], name: str = RUN_FILE
) -> Path:
    """Write ``<out>/<name>`` with the command, its timings (s) and :func:`run_facts`."""
    doc = {"command": command, "wall_s": dict(timings), **run_facts()}
    return atomic_write_json(Path(out) / name, doc)
