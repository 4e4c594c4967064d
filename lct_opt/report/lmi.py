"""The LMI results set on disk: region costs and the wind comparison as CSV and Markdown.

Writes a :class:`~lct_opt.studies.lmi.LmiTables` under the folder it is given. Must not
compute.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lct_opt.io.atomic import atomic_write_json, atomic_write_text
from lct_opt.studies.lmi import LmiTables


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.6g}"
    return str(v)


def rows_csv(rows: Sequence[Any]) -> str:
    """Dataclass rows as CSV, one column per field."""
    buf = io.StringIO()
    fields = [f.name for f in dataclasses.fields(rows[0])]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(fields)
    for r in rows:
        w.writerow([_cell(getattr(r, f)) for f in fields])
    return buf.getvalue()


def rows_markdown(rows: Sequence[Any], title: str) -> str:
    """Dataclass rows as a Markdown table under ``title``."""
    fields = [f.name for f in dataclasses.fields(rows[0])]
    lines = [f"# {title}", "", "| " + " | ".join(fields) + " |", "|" + "---|" * len(fields)]
    lines += ["| " + " | ".join(_cell(getattr(r, f)) or "-" for f in fields) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_lmi_tables(tables: LmiTables, out: str | Path) -> list[Path]:
    """``regions.csv/.md``, ``wind_<scenario>.csv/.md``, ``hinf_lmi.json``, ``h2hinf.json`` and
    ``summary.json`` under ``out``."""
    d = Path(out)
    sc = tables.scenario
    files = [
        atomic_write_text(d / "regions.csv", rows_csv(tables.regions)),
        atomic_write_text(
            d / "regions.md", rows_markdown(tables.regions, "Gamma cost of LMI pole regions")
        ),
        atomic_write_text(d / f"wind_{sc}.csv", rows_csv(tables.wind)),
        atomic_write_text(
            d / f"wind_{sc}.md", rows_markdown(tables.wind, f"Stationary RMS under {sc} wind")
        ),
        tables.lmi.save(d / "hinf_lmi.json"),
        tables.h2hinf.save(d / "h2hinf.json"),
    ]
    files.append(atomic_write_json(d / "summary.json", tables.summary()))
    return files
