"""Tables of exact against simulated RMS (CSV and Markdown).

Owns formatting :class:`lct_opt.analysis.validation.ComparisonCell` rows. Must not compute:
every number comes from the cells.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence

from lct_opt.analysis.validation import ComparisonCell

COMPARISON_HEADERS = (
    "scenario",
    "controller",
    "exact bias",
    "exact std",
    "exact RMS",
    "exact RMS (v^2)",
    "simulated RMS +- SE",
    "z (lin)",
    "z (v^2)",
    "tau slowest [s]",
    "tau ringing [s] at [Hz]",
    "settled",
)
"""Column headers of the Markdown comparison table."""


def _f(v: float, nd: int = 4) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "unstable"
    return f"{v:.{nd}g}"


def _comparison_csv(rows: list[dict]) -> str:
    """The cells' rows as CSV text (empty without cells)."""
    buf = io.StringIO()
    if rows:
        wr = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        wr.writeheader()
        wr.writerows(rows)
    return buf.getvalue()


def _markdown_row(r: dict) -> str:
    """One cell's row of the Markdown table."""
    sim = (
        "diverged"
        if r["n_diverged"]
        else f"{_f(r['sim_rms_arcsec'])} +- {_f(r['sim_rms_std_error_arcsec'], 2)}"
    )
    cells = [
        str(r["scenario"]),
        str(r["label"]),
        _f(r["exact_bias_arcsec"]),
        _f(r["exact_std_arcsec"]),
        _f(r["exact_rms_arcsec"]),
        _f(r["exact_quadratic_rms_arcsec"]),
        sim,
        _f(r["z_linear"], 3),
        _f(r["z_quadratic"], 3),
        _f(r["slowest_time_constant_s"], 3),
        f"{_f(r['ringing_time_constant_s'], 3)} at {_f(r['ringing_frequency_hz'], 4)}",
        "yes" if r["settled"] else "no",
    ]
    return "| " + " | ".join(cells) + " |"


def comparison_tables(cells: Sequence[ComparisonCell]) -> tuple[str, str]:
    """The grid as (CSV, Markdown) text."""
    rows = [c.row() for c in cells]
    head = COMPARISON_HEADERS
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += [_markdown_row(r) for r in rows]
    return _comparison_csv(rows), "\n".join(lines) + "\n"
