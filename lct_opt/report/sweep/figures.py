"""The sweep report's figures: heat maps, tolerance, reduction against P, parameter curves.

Owns the drawing. Every number comes from the saved results; must not simulate.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lct_opt.model.paper import RELAXED_ARCSEC, REQUIREMENT_ARCSEC
from lct_opt.report.figures import plt, save_figure
from lct_opt.report.styles import CONTROLLER_COLORS as COLORS
from lct_opt.report.styles import controller_styles
from lct_opt.report.sweep.grids import (
    FIGURE_DPI,
    LEVELS_ARCSEC,
    PAPER_CLAIM_REDUCTION_PCT,
    _grids,
    _name,
    _plural,
    _reduction,
    _reference,
    envelope,
)
from lct_opt.studies.sweep.keys import PAPER_POINTS
from lct_opt.studies.sweep.results import CellRecord, ParamAxisRecord, SweepDocument

# -------------------------------------------------------------------------- figures


def _edges(x: np.ndarray) -> np.ndarray:
    if x.size == 1:
        return np.array([x[0] - 0.5, x[0] + 0.5])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])


def _hatch(ax, V: np.ndarray, A: np.ndarray, mask: np.ndarray, label: str | None) -> None:
    """Grey, cross-hatched rectangles on the masked grid points (diverged)."""
    from matplotlib.patches import Rectangle

    ev, ea = _edges(V), _edges(A)
    first = True
    for i, j in zip(*np.nonzero(mask), strict=True):
        ax.add_patch(
            Rectangle(
                (ev[j], ea[i]),
                ev[j + 1] - ev[j],
                ea[i + 1] - ea[i],
                facecolor="0.82",
                edgecolor="0.35",
                hatch="xx",
                lw=0.0,
                label=label if first else None,
            )
        )
        first = False


def _paper_marks(ax, V: np.ndarray, A: np.ndarray, label: str | None) -> None:
    pts = [(v, a) for v, a in PAPER_POINTS if V[0] <= v <= V[-1] and A[0] <= a <= A[-1]]
    if pts:
        ax.scatter(
            [p[0] for p in pts],
            [p[1] for p in pts],
            s=38,
            facecolor="none",
            edgecolor="k",
            lw=1.3,
            zorder=5,
            label=label,
        )


def _panel_grid(n: int) -> tuple[int, int]:
    cols = 1 if n == 1 else 2
    return math.ceil(n / cols), cols


def fig_heatmaps(doc: SweepDocument, path: Path) -> Path:
    """RMS heat maps over (mean speed, gust amplitude), one panel per controller."""
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    V, A, grids = _grids(doc)
    rows, cols = _panel_grid(len(grids))
    fig, axes = plt.subplots(
        rows, cols, figsize=(6.3 * cols, 4.3 * rows), squeeze=False, constrained_layout=True
    )
    finite = np.concatenate([g.mean[np.isfinite(g.mean)] for g in grids] + [np.array([])])
    lo = min(float(finite.min()) if finite.size else 1.0, 1.0)
    hi = max(float(finite.max()) if finite.size else 10.0, 10.0)
    norm = TwoSlopeNorm(
        vmin=math.log10(lo), vcenter=math.log10(REQUIREMENT_ARCSEC), vmax=math.log10(hi)
    )
    ev, ea = _edges(V), _edges(A)
    mesh = None
    for k, g in enumerate(grids):
        ax = axes[k // cols][k % cols]
        with np.errstate(divide="ignore", invalid="ignore"):
            L = np.ma.masked_invalid(np.log10(g.mean))
        mesh = ax.pcolormesh(ev, ea, L, cmap="RdBu_r", norm=norm, shading="flat")
        _hatch(ax, V, A, g.diverged, None)
        if len(V) > 1 and len(A) > 1 and L.count() > 3:
            for level, ls in ((REQUIREMENT_ARCSEC, "-"), (RELAXED_ARCSEC, "--")):
                lv = math.log10(level)
                if L.min() < lv < L.max():
                    cs = ax.contour(V, A, L, levels=[lv], colors="k", linewidths=1.6, linestyles=ls)
                    ax.clabel(cs, fmt={lv: f'{level:g}"'}, fontsize=8, inline=True)
        _paper_marks(ax, V, A, None)
        n = g.present.sum()
        ax.set_title(
            f'{g.display}: meets 3" at {g.meets(REQUIREMENT_ARCSEC).sum()} of {n} points'
            + (f", diverged at {g.diverged.sum()}" if g.diverged.any() else ""),
            fontsize=10,
        )
        ax.set_xlabel("mean wind speed [m/s]")
        ax.set_ylabel("gust amplitude [m/s]")
    for k in range(len(grids), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    if mesh is not None:
        ticks = [t for t in (0.1, 0.3, 1, 3, 10, 30, 100, 300, 1000) if lo <= t <= hi]
        cb = fig.colorbar(mesh, ax=axes, shrink=0.9, pad=0.01)
        cb.set_ticks([math.log10(t) for t in ticks])
        cb.set_ticklabels([f"{t:g}" for t in ticks])
        cb.set_label("RMS pointing error over the window [arcsec], log scale")
    handles = [
        Line2D([], [], color="k", lw=1.6, label='3" requirement contour'),
        Line2D([], [], color="k", lw=1.6, ls="--", label='10" contour'),
        Line2D([], [], marker="o", ls="", mfc="none", mec="k", label="the paper's nine cases"),
        Patch(facecolor="0.82", edgecolor="0.35", hatch="xx", label="diverged"),
    ]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=4,
        bbox_to_anchor=(0.5, -0.05),
        frameon=False,
        fontsize=9,
    )
    return save_figure(fig, path, dpi=FIGURE_DPI)


def fig_tolerance(doc: SweepDocument, path: Path) -> Path:
    """Largest tolerated wind at 3 and 10 arcsec: speed per gust and gust per speed."""
    V, A, grids = _grids(doc)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12.5, 4.2), constrained_layout=True)
    styles = {REQUIREMENT_ARCSEC: "-", RELAXED_ARCSEC: "--"}
    looks = controller_styles((g.label, g.controller) for g in grids)
    for g in grids:
        color, marker = looks[g.label].color, looks[g.label].marker
        for level in LEVELS_ARCSEC:
            ok = g.meets(level)
            for ax, env, x in ((ax1, envelope(ok, V), A), (ax2, envelope(ok.T, A), V)):
                y = np.array([np.nan if v is None else v for v, _ in env])
                edge = np.array([e for _, e in env])
                ax.plot(
                    x,
                    y,
                    styles[level],
                    color=color,
                    marker=marker,
                    ms=3.5,
                    lw=1.5,
                    label=f'{g.display}, {level:g}"' if ax is ax1 else None,
                )
                if edge.any():
                    ax.plot(x[edge], y[edge], "^", color=color, ms=7)
    ax1.set_xlabel("gust amplitude [m/s]")
    ax1.set_ylabel("largest mean speed meeting the level [m/s]")
    ax1.set_title("(a) mean speed tolerated, per gust amplitude", fontsize=10)
    ax1.set_ylim(V[0] - 0.5, V[-1] + 1.0)
    ax2.set_xlabel("mean wind speed [m/s]")
    ax2.set_ylabel("largest gust amplitude meeting the level [m/s]")
    ax2.set_title("(b) gust tolerated, per mean speed", fontsize=10)
    ax2.set_ylim(A[0] - 0.5, A[-1] + 1.0)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.legend(loc="outside right center", fontsize=8, frameon=False)
    fig.text(
        0.01,
        -0.04,
        'Solid: 3" requirement; dashed: 10". ▲: the whole row meets it (the limit lies beyond '
        "the grid). A missing point: even the lowest value fails.",
        fontsize=8,
    )
    return save_figure(fig, path, dpi=FIGURE_DPI)


def fig_reduction(doc: SweepDocument, path: Path) -> Path | None:
    """Percentage reduction of the RMS against P per grid point, one panel per controller."""
    from matplotlib.colors import TwoSlopeNorm

    V, A, grids = _grids(doc)
    ref = _reference(grids)
    others = [g for g in grids if g is not ref]
    if ref is None or not others:
        return None
    rows, cols = _panel_grid(len(others))
    fig, axes = plt.subplots(
        rows, cols, figsize=(6.3 * cols, 4.1 * rows), squeeze=False, constrained_layout=True
    )
    norm = TwoSlopeNorm(vmin=-100.0, vcenter=0.0, vmax=100.0)
    ev, ea = _edges(V), _edges(A)
    mesh = None
    for k, g in enumerate(others):
        ax = axes[k // cols][k % cols]
        R = np.ma.masked_invalid(_reduction(g, ref))
        mesh = ax.pcolormesh(ev, ea, np.ma.clip(R, -100, 100), cmap="RdBu", norm=norm)
        _hatch(ax, V, A, g.diverged | ref.diverged, None)
        lv = PAPER_CLAIM_REDUCTION_PCT
        if len(V) > 1 and len(A) > 1 and R.count() > 3 and R.min() < lv < R.max():
            cs = ax.contour(V, A, R, levels=[lv], colors="k", linewidths=1.3, linestyles=":")
            ax.clabel(cs, fmt={lv: f"{lv:g} %"}, fontsize=8)
        _paper_marks(ax, V, A, None)
        med = float(np.ma.median(R)) if R.count() else float("nan")
        ax.set_title(
            f"{g.display} vs P: median {med:.0f} %"
            if math.isfinite(med)
            else f"{g.display} vs P: no finite point",
            fontsize=10,
        )
        ax.set_xlabel("mean wind speed [m/s]")
        ax.set_ylabel("gust amplitude [m/s]")
    for k in range(len(others), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    if mesh is not None:
        cb = fig.colorbar(mesh, ax=axes, shrink=0.9, pad=0.01, extend="min")
        cb.set_label("RMS reduction against P [%]  (blue: better than P)")
    return save_figure(fig, path, dpi=FIGURE_DPI)


def _param_cells(doc: SweepDocument, i: int, name: str) -> list[CellRecord]:
    """The cells of parameter sweep ``i`` that vary ``name``, by increasing value.

    A parameter cell always has a value; one without (a hand-made document) goes last.
    """
    cells = [c for c in doc.cells if c.kind == "param" and c.sweep == i and c.param == name]
    return sorted(cells, key=lambda c: math.inf if c.value is None else c.value)


def _param_panel(ax, cells: list[CellRecord], axis: ParamAxisRecord, color: str) -> None:
    """One axis of a parameter sweep: mean RMS over seeds (arcsec) with a ± one std band."""
    x = np.array([c.value for c in cells], dtype=float)
    m = np.array([np.nan if c.mean_rms_arcsec is None else c.mean_rms_arcsec for c in cells])
    s = np.array([np.nan if c.std_rms_arcsec is None else c.std_rms_arcsec for c in cells])
    div = np.array([c.n_diverged > 0 for c in cells])
    ok = np.isfinite(m)
    if ok.any():
        ax.fill_between(
            x[ok],
            (m - s)[ok],
            (m + s)[ok],
            color=color,
            alpha=0.22,
            lw=0,
            label="± 1 std over seeds",
        )
        ax.plot(x[ok], m[ok], "-o", color=color, ms=4, lw=1.5, label="mean over seeds")
    if (x > 0).all() and x.size > 1 and x.max() / x.min() >= 10:
        ax.set_xscale("log")
    ax.axhline(REQUIREMENT_ARCSEC, color="k", ls="--", lw=0.9, label='3" requirement')
    if axis.base is not None:
        ax.axvline(axis.base, color="0.4", ls=":", lw=1.0, label="gain-set value")
    top = (
        max(float(np.nanmax(m + s)) if ok.any() else REQUIREMENT_ARCSEC, REQUIREMENT_ARCSEC) * 1.15
    )
    ax.set_ylim(0.0, top)
    if div.any():
        ax.plot(
            x[div],
            np.full(div.sum(), top * 0.95),
            "x",
            color="tab:red",
            ms=8,
            mew=2,
            label="diverged",
            clip_on=False,
        )
    if not ok.any():
        ax.text(
            0.5,
            0.5,
            "diverged at every value",
            transform=ax.transAxes,
            ha="center",
            va="center",
            color="tab:red",
        )
    unit = f" [{axis.unit}]" if axis.unit else ""
    ax.set_xlabel(f"{axis.name}{unit}")
    ax.set_ylabel("RMS [arcsec]")
    ax.grid(alpha=0.3)


def _shared_legend(fig, axes) -> None:
    """One legend below the panels, each label once."""
    handles, labels = [], []
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(
        handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8, frameon=False
    )


def fig_param_sweep(doc: SweepDocument, i: int, path: Path) -> Path:
    """Curves of one parameter sweep: mean RMS over seeds with a ± one std band per axis."""
    ps = doc.param_sweeps[i]
    n = len(ps.axes)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(4.6 * cols, 3.6 * rows), squeeze=False, constrained_layout=True
    )
    color = COLORS.get(ps.controller, "C0")
    for k, axis in enumerate(ps.axes):
        _param_panel(axes[k // cols][k % cols], _param_cells(doc, i, axis.name), axis, color)
    _shared_legend(fig, axes)
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    fig.suptitle(
        f"{ps.label if ps.label != ps.controller else _name(ps.controller)} at "
        f"{ps.mean_speed:g} m/s mean, {ps.gust_amplitude:g} m/s gusts, "
        f"{_plural(len(ps.seeds), 'seed')}; one parameter varied at a time",
        fontsize=10,
    )
    return save_figure(fig, path, dpi=FIGURE_DPI)
