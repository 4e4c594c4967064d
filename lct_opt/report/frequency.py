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

# ------------------------------------------------------------------------ figure, tables


def plot_frequency(
    analyses: Sequence[FrequencyAnalysis], path: str | Path, title: str = ""
) -> Path:
    """Bode magnitudes of S, T and T_d -> e for several loops on one figure (PNG).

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

    fig, axes = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    hz = 1.0 / (2.0 * math.pi)
    for an in analyses:
        f = an.omega * hz
        tag = "" if an.stable else " (unstable)"
        ls = "--" if an.controller.endswith("lqrdob") else "-"
        kw = {"lw": 1.0, "ls": ls, "label": an.label + tag}
        axes[0].semilogx(f, 20 * np.log10(np.abs(an.S)), **kw)
        axes[1].semilogx(f, 20 * np.log10(np.abs(an.T)), **kw)
        axes[2].loglog(f, np.abs(an.Td_to_e), **kw)
    if analyses:
        f_nyq = 0.5 / analyses[0].dt
        for ax in axes:
            ax.axvline(f_nyq, color="k", lw=0.6, ls=":")
            ax.grid(alpha=0.3, which="both")
    axes[0].axhline(6.0, color="tab:red", lw=0.6, ls="--", label="|S| = 6 dB (MM 0.5)")
    axes[0].set_ylabel("|S| [dB]")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].set_ylabel("|T| [dB]")
    axes[2].set_ylabel("|T_d -> e| [arcsec / kN m]")
    axes[2].set_xlabel("frequency [Hz]  (dotted: Nyquist)")
    axes[0].set_ylim(-60, 30)
    axes[1].set_ylim(-80, 30)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[0].set_title(title or "Loop broken at the plant input u_c (discrete, nominal model)")
    return save_figure(fig, path)


MARGIN_COLUMNS = (
    ("label", "controller"),
    ("stable", "stable"),
    ("gain_margin", "GM"),
    ("gain_margin_db", "GM [dB]"),
    ("phase_crossover_hz", "f_pc [Hz]"),
    ("phase_margin_deg", "PM [deg]"),
    ("gain_crossover_hz", "f_gc [Hz]"),
    ("first_gain_crossover_hz", "first f_gc [Hz]"),
    ("first_phase_margin_deg", "PM at first f_gc [deg]"),
    ("modulus_margin", "MM"),
    ("max_sensitivity_db", "max|S| [dB]"),
    ("modulus_frequency_hz", "f(max|S|) [Hz]"),
    ("Td_to_e_dc_arcsec_per_kNm", 'T_d->e DC ["/kN m]'),
    ("Td_to_e_peak_arcsec_per_kNm", 'T_d->e peak ["/kN m]'),
    ("Td_to_e_peak_hz", "f(peak) [Hz]"),
    ("dob_T_do_analytic_rad_s", "DOB T_do -3dB analytic [rad/s]"),
    ("dob_T_do_loop_rad_s", "DOB T_do -3dB loop [rad/s]"),
    ("dob_d_hat_loop_rad_s", "DOB d_hat -3dB loop [rad/s]"),
)
"""Columns of the margins table: summary key and header."""


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def margins_table(analyses: Sequence[FrequencyAnalysis]) -> tuple[str, str]:
    """The margins table as (CSV, Markdown) text."""
    rows = [an.summary() for an in analyses]
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(
        [k for k, _ in MARGIN_COLUMNS] + ["all_gain_crossovers_hz", "all_phase_margins_deg"]
    )
    for r in rows:
        wr.writerow(
            [r.get(k) if r.get(k) is not None else "" for k, _ in MARGIN_COLUMNS]
            + [
                " ".join(f"{x:.6g}" for x in r["all_gain_crossovers_hz"]),
                " ".join(f"{x:.6g}" for x in r["all_phase_margins_deg"]),
            ]
        )
    head = "| " + " | ".join(h for _, h in MARGIN_COLUMNS) + " |"
    sep = "|" + "|".join("---" for _ in MARGIN_COLUMNS) + "|"
    lines = [head, sep]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(k)) for k, _ in MARGIN_COLUMNS) + " |")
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


def write_frequency_report(
    analyses: Sequence[FrequencyAnalysis], out_dir: str | Path
) -> list[Path]:
    """Write ``frequency_bode.png``, ``margins.csv`` and ``margins.md`` under ``out_dir``."""
    out = Path(out_dir)
    csv_text, md = margins_table(analyses)
    dt = analyses[0].dt if analyses else 1e-3
    intro = (
        "# Frequency-domain margins of the fine-tracking loops\n\n"
        f"Discrete loop (step {dt:g} s) broken at the plant input u_c, nominal model; "
        "S = 1/(1+L), T = L/(1+L), L = -K(z) P_y(z). Margins as control.stability_margins "
        "(GM closest to 1, PM smallest in magnitude); MM = 1/max|S|. DOB bandwidth: -3 dB "
        "of T_do/T_d, analytic (continuous observer L2/J_A with the lam filter) and from "
        "the discrete closed loop.\n\n"
    )
    return [
        plot_frequency(analyses, out / "frequency_bode.png"),
        atomic_write_text(out / "margins.csv", csv_text),
        atomic_write_text(out / "margins.md", intro + md),
    ]
