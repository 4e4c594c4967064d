"""Tables of exact against simulated RMS; formatting only."""

from __future__ import annotations

import math
from collections.abc import Sequence

from lct_opt.analysis.validation import ComparisonCell


def comparison_tables(cells: Sequence[ComparisonCell]) -> tuple[str, str]:
    """The grid as (CSV, Markdown) text."""
    import csv
    import io

    rows = [c.row() for c in cells]
    buf = io.StringIO()
    if rows:
        wr = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        wr.writeheader()
        wr.writerows(rows)

    def f(v: float, nd: int = 4) -> str:
        if isinstance(v, float) and math.isnan(v):
            return "-"
        if isinstance(v, float) and math.isinf(v):
            return "unstable"
        return f"{v:.{nd}g}"

    head = [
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
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r in rows:
        sim = (
            "diverged"
            if r["n_diverged"]
            else f"{f(r['sim_rms_arcsec'])} +- {f(r['sim_rms_std_error_arcsec'], 2)}"
        )
        lines.append(
            "| "
            + " | ".join(
                [
                    str(r["scenario"]),
                    str(r["label"]),
                    f(r["exact_bias_arcsec"]),
                    f(r["exact_std_arcsec"]),
                    f(r["exact_rms_arcsec"]),
                    f(r["exact_quadratic_rms_arcsec"]),
                    sim,
                    f(r["z_linear"], 3),
                    f(r["z_quadratic"], 3),
                    f(r["slowest_time_constant_s"], 3),
                    f"{f(r['ringing_time_constant_s'], 3)} at {f(r['ringing_frequency_hz'], 4)}",
                    "yes" if r["settled"] else "no",
                ]
            )
            + " |"
        )
    return buf.getvalue(), "\n".join(lines) + "\n"
