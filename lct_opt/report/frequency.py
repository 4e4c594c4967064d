"""Bode figures and margin tables of frequency analyses; rendering only."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lct_opt.analysis.frequency import FrequencyAnalysis
from lct_opt.io.atomic import atomic_write_text

# ------------------------------------------------------------------------------- figures


def _looks(analyses: Sequence[FrequencyAnalysis]) -> dict:
    """A style per label; loops with the LQR-DOB feedforward dashed and thinner, so that a
    curve lying on its feedback-only twin (P and P+LQR-DOB share L below the DOB's band)
    still shows both."""
    import dataclasses

    from lct_opt.report.styles import controller_styles

    looks = controller_styles((an.label, an.controller) for an in analyses)
    for an in analyses:
        if an.controller.endswith("lqrdob") and looks[an.label].ls == "-":
            looks[an.label] = dataclasses.replace(looks[an.label], ls="--")
    return looks


def _width(ls: str) -> float:
    """Solid lines wide underneath, the others narrow on top, lw."""
    return 2.6 if ls == "-" else 1.3


def plot_frequency(
    analyses: Sequence[FrequencyAnalysis], path: str | Path, title: str = ""
) -> Path:
    """Bode plots of L, S and T, magnitude and phase, for several loops on one figure (PNG).

    Parameters
    ----------
    analyses : sequence of FrequencyAnalysis
    path : str or Path
        PNG to write (atomically, through :func:`lct_opt.report.figures.save_figure`).
    title : str
        Figure title.

    Returns
    -------
    Path
    """
    from lct_opt.report.figures import plt, save_figure

    fig, axes = plt.subplots(3, 2, figsize=(13, 10.5), sharex=True)
    hz = 1.0 / (2.0 * math.pi)
    looks = _looks(analyses)
    for an in analyses:
        f = an.omega * hz
        tag = "" if an.stable else " (unstable)"
        kw = looks[an.label].line(lw=_width(looks[an.label].ls))
        for row, H in enumerate((an.L, an.S, an.T)):
            axes[row, 0].semilogx(f, 20 * np.log10(np.abs(H)), label=an.label + tag, **kw)
            axes[row, 1].semilogx(f, np.degrees(np.unwrap(np.angle(H))), **kw)
    names = ("L = -K P (loop gain)", "S = 1/(1+L)", "T = L/(1+L)")
    for row, name in enumerate(names):
        axes[row, 0].set_ylabel(f"|{name.split(' ')[0]}| [dB]")
        axes[row, 1].set_ylabel(f"arg {name.split(' ')[0]} [deg]")
        axes[row, 0].set_title(f"{name}: magnitude", fontsize=9)
        axes[row, 1].set_title(f"{name}: phase", fontsize=9)
    axes[0, 0].axhline(0.0, color="k", lw=0.6)
    for k in range(-3, 2):
        axes[0, 1].axhline(-180.0 + 360.0 * k, color="k", lw=0.5, ls="--")
    axes[1, 0].axhline(6.0, color="0.3", lw=0.7, ls="--", label="|S| = 6 dB (MM 0.5)")
    axes[2, 0].axhline(0.0, color="k", lw=0.5)
    axes[0, 0].set_ylim(-80, 80)
    axes[1, 0].set_ylim(-60, 30)
    axes[2, 0].set_ylim(-80, 30)
    if analyses:
        f_nyq = 0.5 / analyses[0].dt
        for ax in axes.ravel():
            ax.axvline(f_nyq, color="k", lw=0.6, ls=":")
            ax.grid(alpha=0.3, which="both")
    for ax in axes[-1]:
        ax.set_xlabel("frequency [Hz]  (dotted: Nyquist)")
    axes[1, 0].legend(fontsize=8, loc="lower right")
    fig.suptitle(
        title or "Loop broken at the plant input u_c (discrete, nominal model)", fontsize=11
    )
    return save_figure(fig, path)


def plot_disturbance(analyses: Sequence[FrequencyAnalysis], path: str | Path) -> Path:
    """|T_d -> e|, wind torque to pointing error, for several loops (PNG)."""
    from lct_opt.report.figures import plt, save_figure

    fig, ax = plt.subplots(figsize=(9, 4.2))
    hz = 1.0 / (2.0 * math.pi)
    looks = _looks(analyses)
    for an in analyses:
        tag = "" if an.stable else " (unstable)"
        st = looks[an.label]
        ax.loglog(
            an.omega * hz, np.abs(an.Td_to_e), label=an.label + tag, **st.line(lw=_width(st.ls))
        )
    ax.set_ylabel("|T_d -> e| [arcsec / kN m]")
    ax.set_xlabel("frequency [Hz]")
    ax.set_title("Wind torque to pointing error (closed loop, nominal model)", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_nyquist(
    analyses: Sequence[FrequencyAnalysis], path: str | Path, radius: float = 2.5
) -> Path:
    """Nyquist plots of L near -1, with each loop's modulus-margin circle (PNG).

    The circle about -1 of radius ``min |1 + L|`` touches the curve where the loop is
    closest to instability; the view is the square of half-width ``radius`` about -1.
    """
    from matplotlib.patches import Circle

    from lct_opt.report.figures import plt, save_figure

    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    looks = _looks(analyses)
    for an in analyses:
        st = looks[an.label]
        L = an.L
        ax.plot(
            L.real,
            L.imag,
            label=f"{an.label} (MM {an.margins.modulus_margin:.3f})",
            **st.line(lw=_width(st.ls)),
        )
        ax.plot(L.real, -L.imag, color=st.color, lw=0.5, ls=":", alpha=0.7)
        mm = an.margins.modulus_margin
        ax.add_patch(Circle((-1.0, 0.0), mm, fill=False, color=st.color, lw=1.0, ls="-."))
        k = int(np.argmin(np.abs(1.0 + L)))
        ax.plot([-1.0, L[k].real], [0.0, L[k].imag], color=st.color, lw=0.8)
        ax.plot(L[k].real, L[k].imag, st.marker, color=st.color, ms=5)
    t = np.linspace(0.0, 2.0 * math.pi, 400)
    ax.plot(np.cos(t), np.sin(t), color="0.5", lw=0.6, ls=":", label="|L| = 1")
    ax.plot([-1.0], [0.0], "k+", ms=12, mew=2)
    ax.set_xlim(-1.0 - radius, -1.0 + radius)
    ax.set_ylim(-radius, radius)
    ax.set_aspect("equal")
    ax.axhline(0.0, color="k", lw=0.4)
    ax.axvline(0.0, color="k", lw=0.4)
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.set_title(
        "Nyquist plot of L near -1 (+). Dash-dot circles: radius = modulus margin min|1+L|;\n"
        "solid: positive frequencies, dotted: negative",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return save_figure(fig, path)


# ------------------------------------------------------------------------------- tables


MARGIN_COLUMNS = (
    ("label", "controller"),
    ("stable", "stable"),
    ("first_gain_margin_db", "GM [dB]"),
    ("first_phase_crossover_hz", "at [Hz]"),
    ("first_phase_margin_deg", "PM [deg]"),
    ("first_gain_crossover_hz", "at [Hz]"),
    ("modulus_margin", "modulus margin"),
    ("disk_margin", "disk margin"),
    ("disk_gain_margin_db", "disk GM [dB]"),
    ("disk_phase_margin_deg", "disk PM [deg]"),
    ("delay_margin_ms", "delay margin [ms]"),
)
"""Columns of the Markdown margins table: summary key and header. Every other number of the
summaries goes to the CSV only."""

CSV_EXCLUDE = (
    "all_gain_margins",
    "all_phase_crossovers_hz",
    "all_phase_margins_deg",
    "all_gain_crossovers_hz",
)
"""List-valued summary keys, written to the CSV as space-separated columns of their own."""


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _markdown_row(r: dict) -> list[str]:
    vals = dict(r)
    vals["delay_margin_ms"] = 1e3 * r["delay_margin_s"]
    return [_fmt(vals.get(k)) for k, _ in MARGIN_COLUMNS]


def margins_table(analyses: Sequence[FrequencyAnalysis]) -> tuple[str, str]:
    """The margins table as (CSV, Markdown) text.

    The Markdown shows what a control engineer reads first: gain and phase margins at the
    first crossovers, the modulus, disk and delay margins. The CSV has every number of the
    summaries, including every crossing.
    """
    rows = [an.summary() for an in analyses]
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys and k not in CSV_EXCLUDE]
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(keys + list(CSV_EXCLUDE))
    for r in rows:
        wr.writerow(
            [r.get(k) if r.get(k) is not None else "" for k in keys]
            + [" ".join(f"{x:.6g}" for x in r.get(k, [])) for k in CSV_EXCLUDE]
        )
    head = "| " + " | ".join(h for _, h in MARGIN_COLUMNS) + " |"
    sep = "|" + "|".join("---" for _ in MARGIN_COLUMNS) + "|"
    lines = [head, sep]
    for r in rows:
        lines.append("| " + " | ".join(_markdown_row(r)) + " |")
    lines.append("")
    lines.append("Every unit-gain crossing (Hz) and its phase margin (deg):")
    lines.append("")
    for r in rows:
        pairs = ", ".join(
            f"{f:.4g} Hz: {p:+.1f} deg"
            for f, p in zip(r["all_gain_crossovers_hz"], r["all_phase_margins_deg"], strict=True)
        )
        lines.append(f"- {r['label']}: {pairs or 'none'}")
    return buf.getvalue(), "\n".join(lines) + "\n"


MARGINS_INTRO = (
    "# Frequency-domain margins of the fine-tracking loops\n\n"
    "Discrete loop (step {dt:g} s) broken at the plant input u_c, nominal model; "
    "S = 1/(1+L), T = L/(1+L), L = -K(z) P_y(z). *GM*: gain margin at the first (lowest) "
    "phase crossover; *PM*: phase margin at the first gain crossover (the loop's "
    "bandwidth). A lightly damped mode can lift |L| above 0 dB again (the P loops near "
    "13 Hz): the phase margins at those later crossings are listed below the table and in "
    "margins.csv; a negative one there does not mean the loop is unstable. *Modulus "
    "margin*: min |1 + L| = 1/max|S|. *Disk margin*: the balanced disk margin "
    "alpha = 1/max|S - 1/2|; the loop tolerates any simultaneous gain change within +-disk "
    "GM and phase change within +-disk PM. *Delay margin*: the smallest extra loop delay "
    "that makes the loop unstable, min over the crossings of PM (mod 360 deg) / omega. "
    "margins.csv has every number (all crossings, the GM closest to 1, T_d -> e, the DOB "
    "bandwidths).\n\n"
)
"""Introduction of ``margins.md`` (``dt`` formatted in)."""


def write_frequency_report(
    analyses: Sequence[FrequencyAnalysis], out_dir: str | Path
) -> list[Path]:
    """Write ``frequency_bode.png`` (L, S, T with phase), ``frequency_nyquist.png``,
    ``frequency_disturbance.png`` (T_d -> e), ``margins.csv`` and ``margins.md``."""
    out = Path(out_dir)
    csv_text, md = margins_table(analyses)
    dt = analyses[0].dt if analyses else 1e-3
    return [
        plot_frequency(analyses, out / "frequency_bode.png"),
        plot_nyquist(analyses, out / "frequency_nyquist.png"),
        plot_disturbance(analyses, out / "frequency_disturbance.png"),
        atomic_write_text(out / "margins.csv", csv_text),
        atomic_write_text(out / "margins.md", MARGINS_INTRO.format(dt=dt) + md),
    ]
