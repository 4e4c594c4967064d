"""The figure of one wind realisation: speeds and torque against time, and their spectra.

Owns drawing what ``lct-opt wind`` computed. Must not compute: the realisation and the
spectra come in (lct_opt.model.wind, lct_opt.analysis.wind_stats).
"""

from __future__ import annotations

from pathlib import Path

from lct_opt.analysis.wind_stats import WindSpectra
from lct_opt.model.wind.realization import WindRealization
from lct_opt.report.figures import plt, save_figure


def plot_wind(
    real: WindRealization,
    path: str | Path,
    title: str = "",
    spectra: WindSpectra | None = None,
) -> Path:
    """Free-stream and effective speed and the torque against time; with ``spectra`` also
    their Welch spectra beside the model's PSDs.

    Parameters
    ----------
    real : WindRealization
    path : str or Path
        PNG to write.
    title : str
    spectra : WindSpectra, optional
        Adds a right-hand column of spectra.
    """
    ncol = 1 if spectra is None else 2
    fig, axes = plt.subplots(2, ncol, figsize=(9 * ncol, 6.5), squeeze=False)
    ax_v, ax_t = axes[0, 0], axes[1, 0]
    ax_v.plot(real.t, real.v, lw=0.7, label="v, free stream")
    ax_v.plot(real.t, real.v_e, lw=0.9, label="v_e, effective (after the admittance)")
    ax_v.set_ylabel("wind speed [m/s]")
    ax_v.legend(loc="upper right", fontsize=8)
    ax_t.plot(real.t, real.T_d * 1e-3, lw=0.8, color="tab:red")
    ax_t.set_ylabel("torque T_d [kN m]")
    ax_t.set_xlabel("t [s]")
    for ax in (ax_v, ax_t):
        ax.grid(alpha=0.3)
    if spectra is not None:
        _plot_spectra(axes[0, 1], axes[1, 1], spectra)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def _plot_spectra(ax_v, ax_t, s: WindSpectra) -> None:
    ax_v.loglog(s.f_hz, s.v, lw=0.6, alpha=0.7, label="v (Welch)")
    ax_v.loglog(s.f_hz, s.v_e, lw=0.6, alpha=0.7, label="v_e (Welch)")
    ax_v.loglog(s.f_hz, s.model_v, "k--", lw=1.0, label="model, free stream")
    ax_v.loglog(s.f_hz, s.model_v_e, "k-", lw=1.0, label="model, effective")
    ax_v.set_ylabel("PSD [(m/s)^2/Hz]")
    ax_v.legend(loc="lower left", fontsize=8)
    ax_t.loglog(s.f_hz, s.torque, lw=0.6, color="tab:red", alpha=0.7, label="T_d (Welch)")
    ax_t.loglog(s.f_hz, s.model_torque, "k-", lw=1.0, label="model, linearised about vbar")
    ax_t.set_ylabel("PSD [(N m)^2/Hz]")
    ax_t.set_xlabel("f [Hz]")
    ax_t.legend(loc="lower left", fontsize=8)
    for ax in (ax_v, ax_t):
        ax.grid(alpha=0.3, which="both")
