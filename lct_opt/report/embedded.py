"""The embedded report: RMS against rate, encoder resolution and rate measurement; rendering only.

Owns the tables (quantisation alone, and the differenced antenna rate, apart), the figure of
RMS against encoder bits with one line per rate, and the text that explains the cells that
are not monotone in rate from the cells' own numbers. Must not simulate.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lct_opt.io.atomic import atomic_write_json, atomic_write_text
from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.model.params import ModelData
from lct_opt.studies.embedded import CHATTER_FINE_FRACTION, EmbeddedCell

TABLES = (
    (
        False,
        "Quantisation alone (ideal antenna rate)",
        "Encoder angles quantised to the column's resolution; the antenna rate the controller "
        "reads is the ideal (instantaneous) rate, sampled at the controller rate.",
    ),
    (
        True,
        "Differenced antenna rate",
        "The antenna rate is differenced from the encoder angle over one controller period "
        "(the column's resolution; 'exact angles' differences unquantised angles).",
    ),
)
"""The two tables per gain set: (differenced rate, title, what the columns mean)."""

CHATTER_MARK = "‡"
"""Marks a cell whose switch leaves fine tracking in the window (see the text below the tables)."""


def _bits_order(cells: Sequence[EmbeddedCell]) -> list[int]:
    return sorted({c.bits for c in cells}, key=lambda b: (b != 0, -b))


def _value(c: EmbeddedCell) -> str:
    if c.status != "ok":
        return "unstable" if c.status.startswith("unstable: linear") else "diverged"
    txt = f"{c.rms_arcsec:.3f}"
    if c.chatters:
        txt += f" {CHATTER_MARK} (fine {100 * c.fine_fraction:.0f} %)"
    return txt


def _table(sub: list[EmbeddedCell], diff: bool, bits: list[int]) -> list[str]:
    zero = "exact angles" if diff else "ideal"
    head = ["rate"] + [zero if b == 0 else f"{b} bit" for b in bits]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for rate in dict.fromkeys(c.rate_hz for c in sub):
        row = [f"{rate:g} Hz"]
        for b in bits:
            c = next(
                (x for x in sub if x.rate_hz == rate and x.bits == b and x.diff_velocity == diff),
                None,
            )
            row.append("-" if c is None else _value(c))
        lines.append("| " + " | ".join(row) + " |")
    return lines


def _span(values: Sequence[float], fmt: str) -> str:
    """``a`` or ``a-b`` (the range of ``values``) in format ``fmt``."""
    lo, hi = format(min(values), fmt), format(max(values), fmt)
    return lo if lo == hi else f"{lo}-{hi}"


def _explain_unstable(cells: Sequence[EmbeddedCell]) -> list[str]:
    """Rates where the linear loop with the ideal rate is unstable, and what differencing does."""
    out = []
    for rate in sorted({c.rate_hz for c in cells}, reverse=True):
        at = [c for c in cells if c.rate_hz == rate and c.bits == 0]
        bad = [c for c in at if not c.diff_velocity and c.loop_spectral_radius >= 1.0]
        if not bad:
            continue
        good = [c for c in at if c.diff_velocity and c.loop_spectral_radius < 1.0]
        text = (
            f"- **{rate:g} Hz with the ideal antenna rate: unstable** "
            f"({', '.join(c.gain_set for c in bad)}). The linear fine-tracking loop has a "
            f"spectral radius of {_span([c.loop_spectral_radius for c in bad], '.5g')} over one "
            f"controller period, set by a {_span([c.loop_mode_hz for c in bad], '.3g')} Hz mode. "
        )
        if good:
            text += (
                "With the antenna rate differenced from the encoder angle the same gains are "
                f"stable at this rate (spectral radius "
                f"{_span([c.loop_spectral_radius for c in good], '.6g')}, "
                f"{', '.join(c.gain_set for c in good)}): this is why the encoder columns, "
                "which difference the angle, have numbers where 'ideal' is unstable. "
                f"`lct-opt export-c --rate {rate:g}` refuses the ideal-rate controller for the "
                "same reason and accepts it with `--diff-velocity`."
            )
        out.append(text)
    return out


def _explain_chatter(cells: Sequence[EmbeddedCell]) -> list[str]:
    ch = [c for c in cells if c.chatters]
    if not ch:
        return []
    text = (
        f"- **{CHATTER_MARK} The switch chatters** ({len(ch)} cell{'s' if len(ch) > 1 else ''}). "
        "The linear loop is stable, but the runs spend less than "
        f"{100 * CHATTER_FINE_FRACTION:.0f} % of the scoring window in fine tracking "
        f"({_span([100 * c.fine_fraction for c in ch], '.0f')} %, with the command saturated "
        f"{_span([100 * c.sat_fraction for c in ch], '.0f')} % of the time): the error "
        "crosses the CSP threshold delta_h, the policy falls back to P, the command saturates "
        "and the loop re-enters fine tracking, over and over. It is a limit cycle of the "
        "switching policy, not an unstable loop, and it is why a slower rate can do better "
        "than a faster one. "
    )
    exact = [c for c in ch if c.bits == 0]
    if exact:
        where = ", ".join(dict.fromkeys(f"{c.gain_set} at {c.rate_hz:g} Hz" for c in exact))
        text += f"With exact angles it happens at {where}: there the rate alone causes it. "
    text += (
        "The gain sets were tuned at 1 kHz; a hysteresis band in the switch (the "
        "`hysteresis` gain) or gains tuned at the rate are the remedies to try."
    )
    return [text]


def embedded_markdown(cells: Sequence[EmbeddedCell], model: ModelData) -> str:
    """The report's Markdown: two tables per gain set and the explanations."""
    seeds = sorted({s for c in cells for s in c.seeds})
    bits = _bits_order(cells)
    md = [
        "# RMS pointing error against controller rate and encoder resolution",
        "",
        f"Mean RMS over the scoring window, arcsec, over held-out seeds {seeds} of each gain "
        f"set; model {model.hash[:12]}. Encoders of the antenna and the motor share the "
        "resolution (bits per revolution). Quantisation and the differenced antenna rate are "
        "shown apart: the first table changes only the quantisation, the second only how the "
        "antenna rate is measured. 'unstable': the linear fine-tracking loop is unstable at "
        "that rate (not simulated); 'diverged': a run left its bounds. The gain sets were "
        "tuned at 1 kHz with the ideal rate.",
        "",
    ]
    for gs in dict.fromkeys(c.gain_set for c in cells):
        sub = [c for c in cells if c.gain_set == gs]
        md += [f"## {gs} ({sub[0].controller} on {sub[0].scenario})", ""]
        for diff, title, what in TABLES:
            if not any(c.diff_velocity == diff for c in sub):
                continue
            md += [f"### {title}", "", what, "", *_table(sub, diff, bits), ""]
    why = _explain_unstable(cells) + _explain_chatter(cells)
    if why:
        md += ["## Why some results are not monotone in rate", "", *why, ""]
    md += ["![RMS against encoder bits](rate_resolution.png)", ""]
    return "\n".join(md)


def plot_embedded(cells: Sequence[EmbeddedCell], path: Path) -> Path:
    """RMS against encoder bits, one line per rate; a panel per gain set (PNG).

    Solid: differenced antenna rate; dashed: quantisation alone (ideal rate). Open circles
    mark cells where the switch chatters; unstable cells are left out.
    """
    from matplotlib.lines import Line2D

    from lct_opt.report.figures import plt, save_figure
    from lct_opt.report.styles import series_colors

    sets = list(dict.fromkeys(c.gain_set for c in cells))
    rates = sorted({c.rate_hz for c in cells}, reverse=True)
    colors = series_colors([f"{r:g} Hz" for r in rates])
    bits = [b for b in _bits_order(cells) if b > 0]
    x_exact = (max(bits) + 2) if bits else 1
    fig, axes = plt.subplots(
        1, len(sets), figsize=(5.2 * len(sets), 4.2), squeeze=False, sharey=True
    )
    for ax, gs in zip(axes[0], sets, strict=True):
        for rate in rates:
            for diff, ls in ((True, "-"), (False, "--")):
                sub = sorted(
                    (
                        c
                        for c in cells
                        if c.gain_set == gs and c.rate_hz == rate and c.diff_velocity == diff
                    ),
                    key=lambda c: -(c.bits or x_exact),
                )
                _embedded_line(ax, sub, x_exact, colors[f"{rate:g} Hz"], ls)
        ax.axhline(REQUIREMENT_ARCSEC, color="k", lw=0.8, ls=":")
        ax.set_yscale("log")
        ax.set_xticks([*bits, x_exact], [*(str(b) for b in bits), "exact"])
        ax.invert_xaxis()
        ax.set_xlabel("encoder resolution [bits per revolution]")
        ax.set_title(gs, fontsize=10)
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("mean RMS over the window [arcsec]")
    handles = [Line2D([], [], color=colors[f"{r:g} Hz"], lw=2, label=f"{r:g} Hz") for r in rates]
    handles += [
        Line2D([], [], color="0.3", ls="-", label="differenced antenna rate"),
        Line2D([], [], color="0.3", ls="--", label="ideal antenna rate (quantisation alone)"),
        Line2D([], [], color="0.3", marker="o", ms=10, mfc="none", ls="", label="switch chatters"),
    ]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=len(handles),
        fontsize=8,
        frameon=False,
        bbox_to_anchor=(0.5, -0.1),
    )
    gone = sorted(
        {c.rate_hz for c in cells if c.status != "ok" and not c.diff_velocity}, reverse=True
    )
    fig.text(
        0.01,
        -0.15,
        'Dotted: the 3" requirement. A line stops where the loop is unstable or a run '
        "diverged"
        + (
            f" (with the ideal antenna rate: at {', '.join(f'{r:g}' for r in gone)} Hz)."
            if gone
            else "."
        ),
        fontsize=8,
    )
    return save_figure(fig, path)


def _embedded_line(ax, sub: list[EmbeddedCell], x_exact: float, color: str, ls: str) -> None:
    """One rate's cells of one rate measurement, RMS against bits; chattering cells circled."""
    x = np.array([x_exact if c.bits == 0 else c.bits for c in sub], dtype=float)
    y = np.array([c.rms_arcsec if c.status == "ok" else np.nan for c in sub])
    if not np.isfinite(y).any():
        return
    ax.plot(x, y, ls, color=color, marker="o", ms=4, lw=1.4)
    ch = np.array([c.chatters for c in sub], dtype=bool)
    if ch.any():
        ax.plot(x[ch], y[ch], "o", ms=10, mfc="none", mec=color, mew=1.5)


def _row(c: EmbeddedCell) -> dict:
    d = dataclasses.asdict(c)
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            d[k] = None
    d["chatters"] = c.chatters
    return d


def write_embedded(cells: list[EmbeddedCell], out: str | Path, model: ModelData) -> list[Path]:
    """The report (Markdown), its figure, and the cells as CSV and JSON, under ``out``."""
    out = Path(out)
    seeds = sorted({s for c in cells for s in c.seeds})
    rows = [_row(c) for c in cells]
    keys = list(rows[0]) if rows else []
    csv = [",".join(keys)] + [
        ",".join("" if r[k] is None else str(r[k]).replace(",", ";") for k in keys) for r in rows
    ]
    return [
        atomic_write_text(out / "rate_resolution.md", embedded_markdown(cells, model) + "\n"),
        plot_embedded(cells, out / "rate_resolution.png"),
        atomic_write_text(out / "rate_resolution.csv", "\n".join(csv) + "\n"),
        atomic_write_json(
            out / "rate_resolution.json", {"seeds": seeds, "model_hash": model.hash, "cells": rows}
        ),
    ]
