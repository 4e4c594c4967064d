"""Identities of sweep work: cache schema, source and library hashes, shared constants.

Owns what makes a cell's cache key. Must not simulate or read results.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, overload

import numpy as np

from lct_opt.controllers.feedback import StateSpaceController
from lct_opt.loop.simulator import SimOptions
from lct_opt.model.paper import WIND_CASES

CACHE_SCHEMA = 1
"""Bumped whenever a cell's stored result changes meaning; part of every cache key."""

SIM_OPTIONS = SimOptions(keep_traces=False)
"""Simulator options of every sweep run (scores only)."""

PAPER_POINTS = WIND_CASES
"""The paper's nine wind cases (mean speed, gust amplitude), m/s (seed §4.1)."""

_PKG = Path(__file__).resolve().parents[2]


def _sources(*folders: str) -> tuple[Path, ...]:
    return tuple(sorted(p for f in folders for p in (_PKG / f).rglob("*.py")))


NUMERICS_SOURCES = _sources("model", "controllers", "loop")
"""Source files that define a run's numbers (the model with its wind, the controller blocks,
the loop and its simulator); their hash is part of every cache key."""

RETUNE_SOURCES = _sources("tuning")
"""Extra sources in the key of retuned cells."""


def _sha(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def source_hash(files: Sequence[Path] = NUMERICS_SOURCES) -> str:
    """SHA-256 over the names and bytes of ``files`` (the numerics' source)."""
    h = hashlib.sha256()
    for p in files:
        h.update(p.relative_to(_PKG).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def library_versions() -> dict[str, str]:
    """Versions of the numerical libraries a run's last bits depend on."""
    import scipy

    from lct_opt.loop.compiled import CASADI_VERSION

    return {"numpy": np.__version__, "scipy": scipy.__version__, "casadi": CASADI_VERSION}


@overload
def hinf_hash(K: StateSpaceController) -> str: ...


@overload
def hinf_hash(K: None) -> None: ...


def hinf_hash(K: StateSpaceController | None) -> str | None:
    """SHA-256 of an H-inf controller's matrices (shapes and float64 bytes), or None."""
    if K is None:
        return None
    h = hashlib.sha256()
    for M in (K.A, K.B, K.C, K.D):
        a = np.ascontiguousarray(M, dtype=np.float64)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
