"""The Pareto fronts of a constrained tuning: their figure and their section of the sweep report.

Owns drawing a saved :class:`lct_opt.tuning.pareto.ParetoFront` (RMS, mean over winds, against
the modulus margin and against the encoder bits) and the report section showing it. Must not
tune: every number comes from ``pareto.json``.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.report.figures import plt, save_figure
from lct_opt.report.html import Fragment, figure, heading, join, note, table
from lct_opt.report.sweep.grids import FIGURE_DPI
from lct_opt.tuning.pareto import ParetoFront, ParetoPoint

PARETO_FIGURE = "pareto.png"


def fig_pareto(front: ParetoFront, path: str | Path) -> Path:
    """Two panels: objective and held-out RMS against the margin bound and against the bits;
    infeasible points as crosses on the axis."""
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 3.9))
    panels = (
        ("modulus_margin", "modulus margin bound m (|1 + L| ≥ m)"),
        ("encoder_bits", "antenna encoder resolution (bits per revolution)"),
    )
    for ax, (axis, xlabel) in zip(axes, panels, strict=True):
        pts = front.axis(axis)
        ok = [p for p in pts if p.feasible]
        if ok:
            x = [p.value for p in ok]
            ax.plot(
                x, [p.objective for p in ok], "o-", color="#2c6fbb", label="objective (stationary)"
            )
            ax.plot(
                x, [p.heldout for p in ok], "s--", color="#c0392b", label="held-out (simulated)"
            )
        bad = [p.value for p in pts if not p.feasible]
        if bad:
            ax.plot(
                bad,
                [REQUIREMENT_ARCSEC] * len(bad),
                "x",
                color="0.3",
                ms=9,
                label="no feasible point",
            )
        ax.axhline(REQUIREMENT_ARCSEC, color="0.55", lw=0.8, ls=":")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("RMS pointing error, mean over winds [arcsec]")
        ax.grid(True, which="both", alpha=0.3)
        if not pts:
            ax.text(0.5, 0.5, "not traced", ha="center", va="center", transform=ax.transAxes)
        else:
            ax.legend(fontsize=8)
    fig.suptitle(f"Pareto fronts of {front.controller} over {len(front.scenarios)} winds")
    fig.tight_layout()
    out = save_figure(fig, path, dpi=FIGURE_DPI)
    plt.close(fig)
    return out


def _fmt(v: float, nd: int = 4) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{nd}g}"


def _rows(points: list[ParetoPoint]) -> list[list[tuple[str, str]]]:
    rows = []
    for p in points:
        meets = p.feasible and p.heldout < REQUIREMENT_ARCSEC
        rows.append(
            [
                (f"{p.value:g}", ""),
                ("yes" if p.feasible else "no", "" if p.feasible else "div"),
                (_fmt(p.objective), "ok" if meets else ""),
                (_fmt(p.heldout), "ok" if meets else ""),
                (_fmt(p.modulus_margin, 3), ""),
                (_fmt(p.noise_rms, 3), ""),
                (p.gain_set or html.escape(p.message[:80]), ""),
            ]
        )
    return rows


def pareto_section(front: ParetoFront, out_dir: Path, number: int) -> Fragment:
    """The section: the figure (written to ``out_dir``) and one table per front."""
    fig = fig_pareto(front, Path(out_dir) / PARETO_FIGURE)
    head = [
        "bound",
        "feasible",
        "objective [arcsec]",
        "held-out [arcsec]",
        "nominal modulus margin",
        "noise RMS [arcsec]",
        "gain set",
    ]
    pieces = [
        heading(2, f"{number}. Pareto fronts of the constrained tuning"),
        figure(fig, "RMS against the modulus margin and the encoder bits", "Pareto fronts"),
    ]
    for axis, title in (
        ("modulus_margin", "RMS against the modulus-margin bound"),
        ("encoder_bits", "RMS against the encoder bits"),
    ):
        pts = front.axis(axis)
        if pts:
            pieces += [
                heading(3, title),
                table([head[0].replace("bound", axis), *head[1:]], _rows(pts), left=1),
            ]
    text = (
        f"One gain set tuned for all {len(front.scenarios)} winds per point (spec "
        f"{front.spec_file}): the objective is the exact stationary RMS, mean over winds (on the "
        "bits front with the quantisation noise, white with variance q²/12, added); held-out: "
        "simulated RMS over 10–20 s on held-out seeds. Green: meets 3 arcsec."
    )
    pieces.append(note(html.escape(text), text))
    return join(pieces)
