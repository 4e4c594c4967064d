"""Exact against simulated RMS: the tables (CSV and Markdown) and the scatter figure.

Owns formatting :class:`lct_opt.analysis.validation.ComparisonCell` rows. Must not compute:
every number comes from the cells.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lct_opt.analysis.validation import ComparisonCell

COMPARISON_HEADERS = (
    "scenario",
    "controller",
    "exact RMS",
    "exact RMS (v^2)",
    "simulated RMS +- SE",
    "z (v^2)",
    "window [s]",
    "fine tracking",
)
"""Column headers of the Markdown comparison table; the CSV has every number."""

ERROR_BAR_SE = 2.0
"""Half-length of the figure's error bars, standard errors (about a 95 % interval)."""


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
    window = f"{r['window_start_s']:g}-{r['window_end_s']:g}" + ("" if r["settled"] else " (!)")
    cells = [
        str(r["scenario"]),
        str(r["label"]),
        _f(r["exact_rms_arcsec"]),
        _f(r["exact_quadratic_rms_arcsec"]),
        sim,
        _f(r["z_quadratic"], 2),
        window,
        f"{100 * r['fine_fraction']:.1f} %",
    ]
    return "| " + " | ".join(cells) + " |"


def comparison_tables(cells: Sequence[ComparisonCell]) -> tuple[str, str]:
    """The grid as (CSV, Markdown) text."""
    rows = [c.row() for c in cells]
    head = COMPARISON_HEADERS
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += [_markdown_row(r) for r in rows]
    return _comparison_csv(rows), "\n".join(lines) + "\n"


def plot_exact_vs_simulated(cells: Sequence[ComparisonCell], path: str | Path) -> Path:
    """Simulated against exact stationary RMS, one colour per controller (PNG).

    (a) simulated RMS against the exact (v^2) figure, log-log, with +- :data:`ERROR_BAR_SE`
    standard-error bars and the line of agreement; (b) the relative difference, %, against
    the exact figure, with the same bars. Open markers: a cell not settled in its window.
    """
    from lct_opt.report.figures import plt, save_figure
    from lct_opt.report.styles import controller_styles

    looks = controller_styles((c.label, c.controller) for c in cells)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5.2), constrained_layout=True)
    lo, hi = math.inf, 0.0
    for label, st in looks.items():
        sub = [c for c in cells if c.label == label and c.sim.n_diverged == 0 and c.exact.stable]
        if not sub:
            continue
        x = np.array([c.exact_quadratic.rms_arcsec for c in sub])
        y = np.array([c.sim.rms_arcsec for c in sub])
        e = ERROR_BAR_SE * np.array([c.sim.rms_std_error for c in sub])
        ok = np.array([c.settled for c in sub])
        lo, hi = min(lo, float(x.min()), float(y.min())), max(hi, float(x.max()), float(y.max()))
        for mask, face in ((ok, st.color), (~ok, "none")):
            if not mask.any():
                continue
            lab = label if face != "none" else f"{label} (not settled)"
            kw = {"fmt": st.marker, "color": st.color, "mfc": face, "ms": 5, "capsize": 2}
            ax1.errorbar(x[mask], y[mask], yerr=e[mask], label=lab, lw=0.9, **kw)
            rel = 100.0 * (y[mask] / x[mask] - 1.0)
            ax2.errorbar(x[mask], rel, yerr=100.0 * e[mask] / x[mask], lw=0.9, **kw)
    if hi > 0:
        span = np.array([0.8 * lo, 1.25 * hi])
        ax1.plot(span, span, color="k", lw=0.8, label="simulated = exact")
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_xlabel('exact stationary RMS with the dv^2 torque term ["]')
    ax1.set_ylabel('simulated RMS over the window ["]')
    ax1.set_title(f"(a) simulated against exact, bars +-{ERROR_BAR_SE:g} SE", fontsize=10)
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.set_xscale("log")
    ax2.set_xlabel('exact stationary RMS with the dv^2 torque term ["]')
    ax2.set_ylabel("simulated / exact - 1 [%]")
    ax2.set_title("(b) relative difference, same bars", fontsize=10)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, which="both")
    ax1.legend(fontsize=8, loc="upper left")
    return save_figure(fig, path)
