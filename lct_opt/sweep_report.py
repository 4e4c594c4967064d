"""The sweep report: figures and tables from a saved ``results.json``, written atomically.

Owns the reading-at-a-glance presentation of a sweep: the headline, RMS heat maps over the
wind grid with the 3 arcsec contour, the largest wind each controller tolerates, the reduction
against P, parameter-sweep curves, the gain sets used and the provenance of every number.
Must not simulate or resolve anything: every number comes from ``results.json`` (and the
timings from ``run.json``); the page is one self-contained HTML file (PNG figures as base64
data URIs, inline CSS, no external assets) beside Markdown, CSV and PNG copies.
"""

from __future__ import annotations

import base64
import csv
import hashlib
import html
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lct_opt.atomic import atomic_write_text
from lct_opt.compare_report import COLORS, LABELS
from lct_opt.plots import plt, save_figure
from lct_opt.sweep import PAPER_POINTS, load_results

LEVELS_ARCSEC = (3.0, 10.0)
"""Pointing levels of the tolerance tables, arcsec RMS: the requirement and a 10 arcsec mark."""

PAPER_CLAIM_REDUCTION_PCT = 90.0
"""The paper's claimed RMS reduction of H-inf+LQR-DOB against P (seed §4.2), percent."""

FIGURE_DPI = 110
"""Resolution of the PNG figures, dots per inch."""


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    html : Path
        The self-contained page.
    markdown : Path
    csv : tuple of Path
    figures : tuple of Path
        The PNG files (also embedded in the page).
    headline : tuple of str
        The headline sentences (plain text).
    """

    html: Path
    markdown: Path
    csv: tuple[Path, ...]
    figures: tuple[Path, ...]
    headline: tuple[str, ...]


# ------------------------------------------------------------------------- the data


@dataclass(frozen=True)
class _Grid:
    """One controller entry on the wind grid (arrays are (n_gust, n_speed))."""

    label: str
    controller: str
    gains: str
    mean: np.ndarray  # arcsec, NaN where diverged or missing
    std: np.ndarray
    diverged: np.ndarray  # bool: any seed diverged
    present: np.ndarray  # bool: the cell is in the results
    reasons: tuple[str, ...]

    @property
    def display(self) -> str:
        return self.label if self.label != self.controller else _name(self.controller)

    def meets(self, level: float) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return self.present & ~self.diverged & (self.mean < level)


def _name(controller: str) -> str:
    return LABELS.get(controller, controller)


def _grids(doc: dict) -> tuple[np.ndarray, np.ndarray, list[_Grid]]:
    V = np.array(doc["axes"]["mean_speed"], dtype=float)
    A = np.array(doc["axes"]["gust_amplitude"], dtype=float)
    iv = {float(v): j for j, v in enumerate(V)}
    ia = {float(a): i for i, a in enumerate(A)}
    out = []
    for ent in doc["controllers"]:
        shape = (len(A), len(V))
        mean, std = np.full(shape, np.nan), np.full(shape, np.nan)
        div, present = np.zeros(shape, bool), np.zeros(shape, bool)
        reasons: list[str] = []
        for c in doc["cells"]:
            if c["kind"] != "grid" or c["label"] != ent["label"]:
                continue
            i, j = ia[float(c["gust_amplitude"])], iv[float(c["mean_speed"])]
            present[i, j] = True
            div[i, j] = c["n_diverged"] > 0
            if c["mean_rms_arcsec"] is not None:
                mean[i, j] = c["mean_rms_arcsec"]
                std[i, j] = c["std_rms_arcsec"]
            if c["reason"]:
                reasons.append(c["reason"])
        out.append(
            _Grid(
                ent["label"],
                ent["controller"],
                ent["gains"],
                mean,
                std,
                div,
                present,
                tuple(reasons),
            )
        )
    return V, A, out


def _reference(grids: list[_Grid]) -> _Grid | None:
    """The P entry that reductions are measured against (the first one)."""
    return next((g for g in grids if g.controller == "p"), None)


def _reduction(g: _Grid, ref: _Grid) -> np.ndarray:
    """100 (1 - RMS / RMS_P) per grid point, percent; NaN where either diverged."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return 100.0 * (1.0 - g.mean / ref.mean)


def envelope(ok: np.ndarray, values: np.ndarray) -> list[tuple[float | None, bool]]:
    """Per row, the largest value up to which every point of the row meets the level.

    Parameters
    ----------
    ok : ndarray of bool, (n_rows, n_values)
        Point meets the level.
    values : ndarray, (n_values,)
        Increasing axis values (m/s).

    Returns
    -------
    list of (value or None, at_edge)
        None when even the first value fails; ``at_edge`` when the whole row meets (the
        true limit is beyond the grid).
    """
    out: list[tuple[float | None, bool]] = []
    for row in ok:
        if not row[0]:
            out.append((None, False))
            continue
        bad = np.flatnonzero(~row)
        if bad.size == 0:
            out.append((float(values[-1]), True))
        else:
            out.append((float(values[bad[0] - 1]), False))
    return out


def _fmt_env(v: float | None, edge: bool) -> str:
    if v is None:
        return "none"
    return f"≥ {v:g}" if edge else f"{v:g}"


def _common_reason(reasons: tuple[str, ...]) -> str:
    """The most frequent divergence reason, with numbers in brackets dropped."""
    if not reasons:
        return ""
    stems = [r.split(" (")[0] for r in reasons]
    return max(sorted(set(stems)), key=stems.count)


def _nearest_index(values: np.ndarray, x: float) -> int:
    return int(np.argmin(np.abs(values - x)))


def _paper_gusts(A: np.ndarray) -> list[int]:
    """Grid rows nearest the paper's gust amplitudes 2, 6, 10 m/s (distinct)."""
    idx: list[int] = []
    for a in (2.0, 6.0, 10.0):
        i = _nearest_index(A, a)
        if i not in idx:
            idx.append(i)
    return idx


# ------------------------------------------------------------------------- headline


def _pct(n: int, d: int) -> str:
    return f"{100.0 * n / d:.0f} %" if d else "—"


def _paper_on_grid(V: np.ndarray, A: np.ndarray) -> list[tuple[int, int]]:
    """(row, column) of the paper's nine cases that are grid points."""
    out = []
    for v, a in PAPER_POINTS:
        j, i = np.flatnonzero(np.isclose(V, v)), np.flatnonzero(np.isclose(A, a))
        if j.size and i.size:
            out.append((int(i[0]), int(j[0])))
    return out


def _reach(env: tuple[float | None, bool]) -> str:
    v, edge = env
    if v is None:
        return "nowhere"
    return "at every mean speed on the grid" if edge else f"up to {v:g} m/s mean"


def headline(doc: dict) -> tuple[list[str], list[dict]]:
    """Headline sentences and the per-controller summary rows.

    Returns
    -------
    sentences : list of str
    rows : list of dict
        One per grid controller: ``label``, ``gains``, ``n``, ``meets_3``, ``meets_10``,
        ``diverged``, ``paper_3`` (paper cases meeting 3 arcsec, of ``paper_n``),
        ``up_to_3`` ((gust, text) at the paper's gust levels), ``median_reduction``,
        ``reason``.
    """
    V, A, grids = _grids(doc)
    sentences: list[str] = []
    rows: list[dict] = []
    if not grids:
        return ["No wind grid in this sweep; see the parameter-sweep curves."], rows
    n = len(V) * len(A)
    ref = _reference(grids)
    prow = _paper_gusts(A)
    paper = _paper_on_grid(V, A)
    for g in grids:
        ok3 = g.meets(3.0)
        env3 = envelope(ok3, V)
        red = None
        if ref is not None and g is not ref:
            r = _reduction(g, ref)
            red = float(np.nanmedian(r)) if np.isfinite(r).any() else None
        rows.append(
            {
                "label": g.display,
                "controller": g.controller,
                "gains": g.gains,
                "n": n,
                "meets_3": int(ok3.sum()),
                "meets_10": int(g.meets(10.0).sum()),
                "diverged": int(g.diverged.sum()),
                "paper_3": int(sum(ok3[i, j] for i, j in paper)),
                "paper_n": len(paper),
                "up_to_3": [(float(A[i]), _fmt_env(*env3[i])) for i in prow],
                "reach_3": [(float(A[i]), _reach(env3[i])) for i in prow],
                "median_reduction": red,
                "reason": _common_reason(g.reasons),
            }
        )
    best = max(rows, key=lambda r: (r["meets_3"], r["meets_10"]))
    if best["meets_3"] == 0:
        sentences.append(
            f"No controller meets the 3 arcsec requirement anywhere on the grid "
            f"({V[0]:g}–{V[-1]:g} m/s mean, {A[0]:g}–{A[-1]:g} m/s gusts)."
        )
    else:
        groups: dict[str, list[float]] = {}
        for a, txt in best["reach_3"]:
            groups.setdefault(txt, []).append(a)
        reach = "; ".join(
            f"{txt} with {' and '.join(f'{a:g}' for a in amps)} m/s gusts"
            for txt, amps in groups.items()
        )
        sentences.append(
            f"{best['label']} meets the 3 arcsec requirement on the most of the grid: "
            f"{best['meets_3']} of {n} wind cases ({_pct(best['meets_3'], n)}); it holds "
            f"{reach}."
        )
    others = [r for r in rows if r is not best]
    if others:
        sentences.append(
            "The others meet it at "
            + "; ".join(f"{r['label']} {r['meets_3']} ({_pct(r['meets_3'], n)})" for r in others)
            + f" of the {n} cases."
        )
    if paper:
        sentences.append(
            "At the paper's nine cases, 3 arcsec is met by: "
            + "; ".join(f"{r['label']} {r['paper_3']} of {r['paper_n']}" for r in rows)
            + " (the paper: P none, H-inf+LQR-DOB all but (15, 10), (20, 6) and (20, 10))."
        )
    reds = [r for r in rows if r["median_reduction"] is not None]
    if reds:
        sentences.append(
            "Median RMS reduction against P over the grid: "
            + "; ".join(f"{r['label']} {r['median_reduction']:.0f} %" for r in reds)
            + f" (the paper claims over {PAPER_CLAIM_REDUCTION_PCT:.0f} % for H-inf+LQR-DOB)."
        )
    for r in rows:
        if r["diverged"]:
            sentences.append(
                f"{r['label']} diverged at {r['diverged']} of {n} wind cases"
                + (f" ({r['reason']})" if r["reason"] else "")
                + ": hatched in the figures, never shown as a number."
            )
    return sentences, rows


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


def fig_heatmaps(doc: dict, path: Path) -> Path:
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
    norm = TwoSlopeNorm(vmin=math.log10(lo), vcenter=math.log10(3.0), vmax=math.log10(hi))
    ev, ea = _edges(V), _edges(A)
    mesh = None
    for k, g in enumerate(grids):
        ax = axes[k // cols][k % cols]
        with np.errstate(divide="ignore", invalid="ignore"):
            L = np.ma.masked_invalid(np.log10(g.mean))
        mesh = ax.pcolormesh(ev, ea, L, cmap="RdBu_r", norm=norm, shading="flat")
        _hatch(ax, V, A, g.diverged, None)
        if len(V) > 1 and len(A) > 1 and L.count() > 3:
            for level, ls in ((3.0, "-"), (10.0, "--")):
                lv = math.log10(level)
                if L.min() < lv < L.max():
                    cs = ax.contour(V, A, L, levels=[lv], colors="k", linewidths=1.6, linestyles=ls)
                    ax.clabel(cs, fmt={lv: f'{level:g}"'}, fontsize=8, inline=True)
        _paper_marks(ax, V, A, None)
        n = g.present.sum()
        ax.set_title(
            f'{g.display}: meets 3" at {g.meets(3.0).sum()} of {n} points'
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


def fig_tolerance(doc: dict, path: Path) -> Path:
    """Largest tolerated wind at 3 and 10 arcsec: speed per gust and gust per speed."""
    V, A, grids = _grids(doc)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12.5, 4.2), constrained_layout=True)
    styles = {3.0: "-", 10.0: "--"}
    for k, g in enumerate(grids):
        color = COLORS.get(g.controller, f"C{k}")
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
                    marker="o",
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


def fig_reduction(doc: dict, path: Path) -> Path | None:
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


def _param_cells(doc: dict, i: int, name: str) -> list[dict]:
    cells = [c for c in doc["cells"] if c["kind"] == "param" and c["sweep"] == i]
    return sorted((c for c in cells if c["param"] == name), key=lambda c: c["value"])


def fig_param_sweep(doc: dict, i: int, path: Path) -> Path:
    """Curves of one parameter sweep: mean RMS over seeds with a ± one std band per axis."""
    ps = doc["param_sweeps"][i]
    n = len(ps["axes"])
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(4.6 * cols, 3.6 * rows), squeeze=False, constrained_layout=True
    )
    color = COLORS.get(ps["controller"], "C0")
    for k, axis in enumerate(ps["axes"]):
        ax = axes[k // cols][k % cols]
        cells = _param_cells(doc, i, axis["name"])
        x = np.array([c["value"] for c in cells], dtype=float)
        m = np.array(
            [np.nan if c["mean_rms_arcsec"] is None else c["mean_rms_arcsec"] for c in cells]
        )
        s = np.array(
            [np.nan if c["std_rms_arcsec"] is None else c["std_rms_arcsec"] for c in cells]
        )
        div = np.array([c["n_diverged"] > 0 for c in cells])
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
        ax.axhline(3.0, color="k", ls="--", lw=0.9, label='3" requirement')
        if axis["base"] is not None:
            ax.axvline(axis["base"], color="0.4", ls=":", lw=1.0, label="gain-set value")
        top = max(float(np.nanmax(m + s)) if ok.any() else 3.0, 3.0) * 1.15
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
        unit = f" [{axis['unit']}]" if axis["unit"] else ""
        ax.set_xlabel(f"{axis['name']}{unit}")
        ax.set_ylabel("RMS [arcsec]")
        ax.grid(alpha=0.3)
    handles, labels = [], []
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(
        handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8, frameon=False
    )
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    fig.suptitle(
        f"{ps['label'] if ps['label'] != ps['controller'] else _name(ps['controller'])} at "
        f"{ps['mean_speed']:g} m/s mean, {ps['gust_amplitude']:g} m/s gusts, "
        f"{len(ps['seeds'])} seeds; one parameter varied at a time",
        fontsize=10,
    )
    return save_figure(fig, path, dpi=FIGURE_DPI)


# --------------------------------------------------------------------------- tables


def _rms_text(mean: float, std: float, diverged: bool, n_seeds: int) -> str:
    if diverged:
        return "diverged"
    if not math.isfinite(mean):
        return "—"
    return f"{mean:.2f}" if n_seeds < 2 else f"{mean:.2f} ± {std:.2f}"


def tolerance_rows(doc: dict) -> list[dict]:
    """Largest wind meeting each level: per gust amplitude and per mean speed."""
    V, A, grids = _grids(doc)
    rows = []
    for g in grids:
        for level in LEVELS_ARCSEC:
            ok = g.meets(level)
            for i, (v, edge) in enumerate(envelope(ok, V)):
                rows.append(
                    {
                        "label": g.display,
                        "level_arcsec": level,
                        "given": "gust_amplitude",
                        "at_mps": float(A[i]),
                        "largest": "mean_speed",
                        "value_mps": v,
                        "beyond_grid": edge,
                    }
                )
            for j, (a, edge) in enumerate(envelope(ok.T, A)):
                rows.append(
                    {
                        "label": g.display,
                        "level_arcsec": level,
                        "given": "mean_speed",
                        "at_mps": float(V[j]),
                        "largest": "gust_amplitude",
                        "value_mps": a,
                        "beyond_grid": edge,
                    }
                )
    return rows


def paper_point_rows(doc: dict) -> list[dict]:
    """RMS at the grid points nearest the paper's nine cases, per controller."""
    V, A, grids = _grids(doc)
    ref = _reference(grids)
    n_seeds = len(doc["axes"]["seeds"])
    rows = []
    for v, a in PAPER_POINTS:
        j, i = _nearest_index(V, v), _nearest_index(A, a)
        row = {"case": f"v{v:g}-a{a:g}", "grid_point": (float(V[j]), float(A[i])), "cells": {}}
        for g in grids:
            red = None
            if ref is not None and g is not ref:
                r = _reduction(g, ref)[i, j]
                red = float(r) if math.isfinite(r) else None
            row["cells"][g.display] = {
                "text": _rms_text(g.mean[i, j], g.std[i, j], bool(g.diverged[i, j]), n_seeds),
                "meets": bool(g.meets(3.0)[i, j]),
                "diverged": bool(g.diverged[i, j]),
                "reduction": red,
            }
        rows.append(row)
    return rows


def _used_by(tag: str) -> str:
    """``"hinf+lqrdob (grid)"`` -> ``"H-inf+LQR-DOB (grid)"``."""
    label, _, kind = tag.rpartition(" (")
    return f"{_name(label)} ({kind}" if label else tag


def _gain_rows(doc: dict) -> list[dict]:
    keys = ("K_p", "L2", "lam", "Q", "R", "k_b", "k_f", "delta_h", "hysteresis")
    rows = []
    for h, gs in doc["gain_sets"].items():
        params = {}
        for k in keys:
            v = gs["params"][k]["value"]
            if k == "K_p" and v is None:
                v = gs.get("K_p_model")
            params[k] = v
        hinf = gs["hinf"]
        rows.append(
            {
                "used_by": ", ".join(_used_by(u) for u in gs["used_by"]),
                "source": gs["source"] + (f" → {gs['scenario']}" if gs["scenario"] else ""),
                "file": gs["file"],
                "file_sha256": gs["file_sha256"][:12],
                "content_hash": h[:12],
                "params": params,
                "units": {k: gs["params"][k]["unit"] for k in keys},
                "hinf": "—"
                if hinf is None
                else f"order {hinf['order']}, {hinf['sha256'][:12]} ({hinf['source']})",
            }
        )
    return rows


def _num(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int | float):
        return f"{v:.4g}"
    return str(v)


def _provenance_rows(doc: dict, run: dict | None, results_sha: str) -> list[tuple[str, str]]:
    p = doc["provenance"]
    b = p["base_scenario"]
    rows = [
        ("results file", f"results.json, sha256 {results_sha}"),
        ("spec", f"{doc['spec']['file']} (sha256 {p['spec_hash']})"),
        (
            "model",
            f"{p['model_file']} (model hash {p['model_hash']})"
            + (f", calibration {p['calibration_file']}" if p["calibration_file"] else ""),
        ),
        ("package", f"lct-opt {p['package_version']}"),
        ("numerics source hash", f"{p['numerics_hash']} over {', '.join(p['numerics_files'])}"),
        ("libraries", ", ".join(f"{k} {v}" for k, v in p["libraries"].items())),
        (
            "base scenario",
            f"{b['name']} (hash {b['hash'][:16]}): dt {b['dt_s'] * 1e3:g} ms, horizon "
            f"{b['horizon_s']:g} s, window {b['window_s'][0]:g}–{b['window_s'][1]:g} s, step "
            f"{b['step_deg']:g} deg, gust scaling {b['gust_scaling']}",
        ),
        ("seeds", f"{p['seeds']} on the grid; {p['seeding']} with gust_seed {b['gust_seed']}"),
        (
            "divergence",
            f"|e| > {p['sim_options']['divergence_bound_deg']:g} deg, a non-finite "
            "state, or a linearly unstable tracking loop (spectral radius >= 1)",
        ),
        ("cells", f"{len(doc['cells'])} (cache schema {p['cache_schema']})"),
    ]
    if run is not None:
        s = run["stats"]
        rows.append(
            (
                "last run",
                f"{s['cells_computed']} cells computed, {s['cells_cached']} from the cache, "
                f"{s['runs_computed']} runs in {s['wall_s']:.1f} s on {s['executor']} "
                f"({s['workers']} worker(s), {s['batches']} tasks)",
            )
        )
    return rows


# ------------------------------------------------------------------------- writing


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#1d1d1f;
 max-width:1320px;margin:0 auto;padding:18px 26px;line-height:1.45;background:#fff}
h1{font-size:1.55em;margin:0.2em 0}h2{font-size:1.2em;margin-top:1.6em;
 border-bottom:2px solid #e3e3e8;padding-bottom:3px}
.sub{color:#555;margin-top:0}
.headline{background:#f3f6fb;border-left:5px solid #2c6fbb;padding:10px 18px;margin:14px 0}
.headline li{margin:4px 0}
table{border-collapse:collapse;font-size:0.86em;margin:8px 0 14px}
th,td{border:1px solid #d5d5dc;padding:3px 7px;text-align:right;white-space:nowrap}
th{background:#f0f0f4;white-space:normal;max-width:12em;vertical-align:bottom}
td.w{white-space:normal;text-align:left;max-width:30em}td.l,th.l{text-align:left}
td.ok{color:#0b5d1e;font-weight:600;background:#eaf6ec}
td.div{color:#555;background:repeating-linear-gradient(45deg,#e4e4e4 0 4px,#f7f7f7 4px 8px)}
img{max-width:100%;height:auto;display:block;margin:6px 0}
.scroll{overflow-x:auto}
.note{color:#555;font-size:0.88em}
code{background:#f3f3f5;padding:0 3px}
dl.prov{display:grid;grid-template-columns:max-content 1fr;gap:3px 14px;font-size:0.86em}
dl.prov dt{font-weight:600}dl.prov dd{margin:0;word-break:break-all}
"""


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _table_html(head: list[str], rows: list[list[tuple[str, str]]], left: int = 1) -> str:
    """rows: cells as (text, css class)."""
    h = "".join(
        f'<th class="{"l" if k < left else ""}">{html.escape(t)}</th>' for k, t in enumerate(head)
    )
    body = []
    for r in rows:
        tds = "".join(
            f'<td class="{(cls + (" l" if k < left else "")).strip()}">{html.escape(t)}</td>'
            for k, (t, cls) in enumerate(r)
        )
        body.append(f"<tr>{tds}</tr>")
    return f'<div class="scroll"><table><tr>{h}</tr>{"".join(body)}</table></div>'


def _table_md(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _write_csv(path: Path, rows: list[dict]) -> Path:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return atomic_write_text(path, buf.getvalue())


def _cells_csv_rows(doc: dict) -> list[dict]:
    return [
        {
            "kind": c["kind"],
            "label": c["label"],
            "controller": c["controller"],
            "mean_speed_mps": c["mean_speed"],
            "gust_amplitude_mps": c["gust_amplitude"],
            "param": c["param"],
            "value": c["value"],
            "n_seeds": len(c["seeds"]),
            "mean_rms_arcsec": c["mean_rms_arcsec"],
            "std_rms_arcsec": c["std_rms_arcsec"],
            "n_diverged": c["n_diverged"],
            "diverged": c["n_diverged"] > 0,
            "reason": c["reason"],
            "spectral_radius": c["spectral_radius"],
            "gain_set": c["gain_set"][:12],
            "key": c["key"],
        }
        for c in doc["cells"]
    ]


def _reduction_csv_rows(doc: dict) -> list[dict]:
    V, A, grids = _grids(doc)
    ref = _reference(grids)
    rows: list[dict] = []
    if ref is None:
        return rows
    for g in grids:
        if g is ref:
            continue
        R = _reduction(g, ref)
        for i, a in enumerate(A):
            for j, v in enumerate(V):
                rows.append(
                    {
                        "label": g.display,
                        "mean_speed_mps": float(v),
                        "gust_amplitude_mps": float(a),
                        "reduction_pct": float(R[i, j]) if math.isfinite(R[i, j]) else None,
                        "diverged": bool(g.diverged[i, j] or ref.diverged[i, j]),
                    }
                )
    return rows


def write_report(out_dir: str | Path) -> ReportFiles:
    """Render the report of a finished sweep from its saved results; computes nothing new.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder (holding ``results.json``; ``run.json`` is optional).

    Returns
    -------
    ReportFiles
        ``report.html`` (self-contained), ``report.md``, CSV tables and PNG figures, all in
        ``out_dir``.

    Raises
    ------
    ConfigError
        No ``results.json`` in ``out_dir``, or one of another schema.
    """
    out = Path(out_dir)
    doc = load_results(out)
    results_sha = hashlib.sha256((out / "results.json").read_bytes()).hexdigest()
    run_path = out / "run.json"
    run = json.loads(run_path.read_text(encoding="utf-8")) if run_path.exists() else None
    V, A, grids = _grids(doc)
    sentences, summary = headline(doc)
    n_seeds = len(doc["axes"]["seeds"])
    prov = doc["provenance"]
    b = prov["base_scenario"]

    figs: list[tuple[str, Path, str]] = []  # (section, file, caption)
    if grids:
        figs.append(
            (
                "rms",
                fig_heatmaps(doc, out / "fig_rms_heatmaps.png"),
                "RMS pointing error over the wind grid",
            )
        )
        figs.append(
            (
                "tol",
                fig_tolerance(doc, out / "fig_tolerance.png"),
                "Largest wind meeting 3 and 10 arcsec",
            )
        )
        red = fig_reduction(doc, out / "fig_reduction_vs_p.png")
        if red is not None:
            figs.append(("red", red, "RMS reduction against P"))
    for i in range(len(doc["param_sweeps"])):
        figs.append(
            (
                f"ps{i}",
                fig_param_sweep(doc, i, out / f"fig_param_sweep_{i + 1}.png"),
                "Parameter sweep",
            )
        )
    fig_of = {s: (p, c) for s, p, c in figs}

    csvs = [
        _write_csv(out / "cells.csv", _cells_csv_rows(doc)),
        _write_csv(out / "tolerance.csv", tolerance_rows(doc)),
    ]
    red_rows = _reduction_csv_rows(doc)
    if red_rows:
        csvs.append(_write_csv(out / "reduction_vs_p.csv", red_rows))

    title = f"Wind sweep “{doc['name']}”: pointing error of the LCT azimuth loop"
    sub = (
        f"RMS of r − θ_A over {b['window_s'][0]:g}–{b['window_s'][1]:g} s in arcsec, mean over "
        f"{n_seeds} seeds; {len(V)} mean speeds ({V[0]:g}–{V[-1]:g} m/s) × {len(A)} gust "
        f"amplitudes ({A[0]:g}–{A[-1]:g} m/s); requirement 3 arcsec RMS."
        if grids
        else "Parameter sweeps only."
    )
    H: list[str] = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p class='sub'>{html.escape(sub)}</p>",
        "<div class='headline'><ul>"
        + "".join(f"<li>{html.escape(s)}</li>" for s in sentences)
        + "</ul>",
    ]
    M: list[str] = [f"# {title}", "", sub, ""] + [f"- {s}" for s in sentences] + [""]

    if summary:
        gusts = " / ".join(f"{a:g}" for a, _ in summary[0]["up_to_3"])
        head = [
            "controller",
            "gains",
            'grid points meeting 3"',
            'meeting 10"',
            "diverged",
            'paper cases meeting 3"',
            f'largest v̄ meeting 3" [m/s] at {gusts} m/s gusts',
            "median reduction vs P",
        ]
        rows_h, rows_m = [], []
        for r in summary:
            n = r["n"]
            cells = [
                (r["label"], ""),
                (r["gains"], ""),
                (f"{r['meets_3']}/{n} ({_pct(r['meets_3'], n)})", "ok" if r["meets_3"] else ""),
                (f"{r['meets_10']}/{n} ({_pct(r['meets_10'], n)})", ""),
                (f"{r['diverged']}/{n}", "div" if r["diverged"] else ""),
                (f"{r['paper_3']}/{r['paper_n']}" if r["paper_n"] else "—", ""),
                (" / ".join(t for _, t in r["up_to_3"]), ""),
                ("—" if r["median_reduction"] is None else f"{r['median_reduction']:.0f} %", ""),
            ]
            rows_h.append(cells)
            rows_m.append([c for c, _ in cells])
        H.append(_table_html(head, rows_h, left=2))
        M += [_table_md(head, rows_m), ""]
    H.append(
        "<p class='note'>“Largest v̄”: every grid point up to that mean speed meets the level; "
        "≥ means the whole row does (the limit lies beyond the grid). Diverged cells are "
        "hatched and never counted as meeting anything.</p></div>"
    )

    if "rms" in fig_of:
        H.append("<h2>1. RMS over the wind grid</h2>")
        H.append(_img(fig_of["rms"][0], fig_of["rms"][1]))
        H.append(
            "<p class='note'>Colour: RMS on a log scale, white at the 3 arcsec requirement, "
            "blue below (meets), red above. Solid contour: 3 arcsec; dashed: 10 arcsec. "
            "Circles: the paper's nine cases (10/15/20 m/s × 2/6/10 m/s). Grey cross-hatched: "
            "diverged.</p>"
        )
        M += ["## 1. RMS over the wind grid", "", f"![RMS heat maps]({fig_of['rms'][0].name})", ""]
        # the paper's nine cases
        pr = paper_point_rows(doc)
        labels = [g.display for g in grids]
        head = ["case", "grid point (v̄, gust) m/s", *labels]
        ref = _reference(grids)
        if ref is not None:
            head += [f"{g.display} reduction vs P" for g in grids if g is not ref]
        rows_h, rows_m = [], []
        for row in pr:
            cells = [(row["case"], ""), (f"{row['grid_point'][0]:g}, {row['grid_point'][1]:g}", "")]
            for lab in labels:
                c = row["cells"][lab]
                cells.append((c["text"], "div" if c["diverged"] else ("ok" if c["meets"] else "")))
            if ref is not None:
                for g in grids:
                    if g is ref:
                        continue
                    red = row["cells"][g.display]["reduction"]
                    cells.append(("—" if red is None else f"{red:.1f} %", ""))
            rows_h.append(cells)
            rows_m.append([c for c, _ in cells])
        H.append("<h3>At the paper's nine wind cases</h3>")
        H.append(_table_html(head, rows_h, left=2))
        H.append(
            f"<p class='note'>RMS in arcsec, mean ± sample std over {n_seeds} seeds, at the grid "
            "point nearest each case. Green: meets 3 arcsec.</p>"
        )
        M += ["### At the paper's nine wind cases", "", _table_md(head, rows_m), ""]

    if "tol" in fig_of:
        H.append("<h2>2. The largest wind each controller tolerates</h2>")
        H.append(_img(fig_of["tol"][0], fig_of["tol"][1]))
        M += [
            "## 2. The largest wind each controller tolerates",
            "",
            f"![tolerance]({fig_of['tol'][0].name})",
            "",
        ]
        for given, axis_vals, other in (("gust", A, "mean speed"), ("speed", V, "gust amplitude")):
            head = ["controller", "level"] + [f"{x:g}" for x in axis_vals]
            rows_h, rows_m = [], []
            for g in grids:
                for level in LEVELS_ARCSEC:
                    ok = g.meets(level)
                    env = envelope(ok, V) if given == "gust" else envelope(ok.T, A)
                    cells = [(g.display, ""), (f'{level:g}"', "")]
                    cells += [(_fmt_env(v, e), "" if v is None else "ok") for v, e in env]
                    rows_h.append(cells)
                    rows_m.append([c for c, _ in cells])
            cap = f"Largest {other} [m/s] meeting each level, " + (
                "per gust amplitude [m/s]" if given == "gust" else "per mean speed [m/s]"
            )
            H.append(f"<h3>{html.escape(cap)}</h3>")
            H.append(_table_html(head, rows_h, left=2))
            M += [f"### {cap}", "", _table_md(head, rows_m), ""]
        H.append(
            "<p class='note'>“none”: even the lowest value fails; “≥”: the whole row meets "
            "the level (the limit lies beyond the grid). Full list in "
            "<code>tolerance.csv</code>.</p>"
        )

    if "red" in fig_of:
        H.append("<h2>3. Reduction against P</h2>")
        H.append(_img(fig_of["red"][0], fig_of["red"][1]))
        H.append(
            "<p class='note'>100 (1 − RMS / RMS<sub>P</sub>) at each grid point; blue: better "
            f"than P; dotted contour: the paper's {PAPER_CLAIM_REDUCTION_PCT:g} % claim. Values "
            "per point in <code>reduction_vs_p.csv</code>.</p>"
        )
        M += ["## 3. Reduction against P", "", f"![reduction]({fig_of['red'][0].name})", ""]

    if doc["param_sweeps"]:
        H.append("<h2>4. Parameter sweeps</h2>")
        M += ["## 4. Parameter sweeps", ""]
        for i, ps in enumerate(doc["param_sweeps"]):
            p, cap = fig_of[f"ps{i}"]
            H.append(_img(p, cap))
            M += [f"![parameter sweep {i + 1}]({p.name})", ""]
            head = ["parameter", "value", "RMS [arcsec]", "diverged seeds"]
            rows_h, rows_m = [], []
            for axis in ps["axes"]:
                for c in _param_cells(doc, i, axis["name"]):
                    m = c["mean_rms_arcsec"]
                    txt = _rms_text(
                        float("nan") if m is None else m,
                        c["std_rms_arcsec"] or 0.0,
                        c["n_diverged"] > 0,
                        len(c["seeds"]),
                    )
                    unit = f" {axis['unit']}" if axis["unit"] else ""
                    cls = "div" if c["n_diverged"] else ("ok" if m is not None and m < 3 else "")
                    cells = [
                        (axis["name"], ""),
                        (f"{c['value']:.4g}{unit}", ""),
                        (txt, cls),
                        (f"{c['n_diverged']}/{len(c['seeds'])}", ""),
                    ]
                    rows_h.append(cells)
                    rows_m.append([t for t, _ in cells])
            H.append(
                "<details><summary class='note'>values of the curves</summary>"
                + _table_html(head, rows_h, left=1)
                + "</details>"
            )
            M += [_table_md(head, rows_m), ""]
        H.append(
            "<p class='note'>Band: mean ± one sample standard deviation over the seeds. Red ×: "
            "a value at which a seed diverged. Dotted: the gain set's own value.</p>"
        )

    H.append("<h2>5. Gain sets used</h2>")
    M += ["## 5. Gain sets used", ""]
    gr = _gain_rows(doc)
    pkeys = ["K_p", "L2", "lam", "Q", "R", "k_b", "k_f", "delta_h", "hysteresis"]
    if gr:
        units = gr[0]["units"]
        head = ["", *[f"gain set {k + 1}" for k in range(len(gr))]]
        table: list[list[str]] = [
            ["used by", *[r["used_by"] for r in gr]],
            ["source", *[r["source"] for r in gr]],
            ["file", *[r["file"] for r in gr]],
            ["file sha256", *[r["file_sha256"] for r in gr]],
        ]
        for k in pkeys:
            name = f"{k} [{units[k]}]" if units[k] else k
            table.append([name, *[_num(r["params"][k]) for r in gr]])
        table.append(["H-inf block", *[r["hinf"] for r in gr]])
        table.append(["content hash", *[r["content_hash"] for r in gr]])
        rows_h = [[(c, "") for c in row] for row in table]
        H.append(_table_html(head, rows_h, left=1))
        H.append(
            "<p class='note'>Parameter sweeps vary one of these values at a time; tuned sources "
            "take, at each grid point, the gain set of the nearest paper case (→). The content "
            "hash covers the values and the H-inf matrices.</p>"
        )
        retuned = [_name(c["label"]) for c in doc["controllers"] if c.get("retune")]
        if retuned:
            note = (
                f"{', '.join(retuned)}: retuned at every grid point from the set above; the "
                "retuned values of each point are in results.json (cells[].retuned)."
            )
            H.append(f"<p class='note'>{html.escape(note)}</p>")
            M += [note, ""]
        M += [_table_md(head, table), ""]

    H.append("<h2>6. Provenance</h2><dl class='prov'>")
    M += ["## 6. Provenance", ""]
    for k, v in _provenance_rows(doc, run, results_sha):
        H.append(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>")
        M.append(f"- **{k}**: {v}")
    H.append("</dl>")
    files = [p.name for _, p, _ in figs] + [p.name for p in csvs]
    H.append(
        "<p class='note'>Every number on this page is read from <code>results.json</code>; "
        "re-render with <code>lct-opt report DIR</code>. Files beside this page: "
        + ", ".join(f"<code>{html.escape(f)}</code>" for f in ["report.md", *files])
        + ".</p></body></html>"
    )
    M += ["", "Files: " + ", ".join(["report.html", *files]), ""]
    page = atomic_write_text(out / "report.html", "\n".join(H) + "\n")
    md = atomic_write_text(out / "report.md", "\n".join(M) + "\n")
    return ReportFiles(page, md, tuple(csvs), tuple(p for _, p, _ in figs), tuple(sentences))
