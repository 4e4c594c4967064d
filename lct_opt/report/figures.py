"""Figures from results already computed; no simulation here. Writes files atomically."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lct_opt.loop.simulator import SimResult
from lct_opt.model.paper import REQUIREMENT_ARCSEC


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Save a figure atomically (temp file in the same folder, then rename)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=p.suffix, dir=p.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        plt.close(fig)
    return p


def plot_error_trace(
    results: dict[str, SimResult],
    path: str | Path,
    title: str = "",
    run: int = 0,
    zoom_arcsec: float | None = None,
) -> Path:
    """Pointing error over time for one or more controllers, with the window and 3" band.

    Parameters
    ----------
    results : dict
        Label to SimResult (traces kept).
    path : str or Path
        PNG to write.
    run : int
        Which run of each batch to draw.
    zoom_arcsec : float, optional
        Lower panel y-limit, arcsec; default from the data in the window.
    """
    fig, (ax1, ax2) = plt.subplots(
        2, 1, figsize=(9, 6.5), sharex=True, gridspec_kw={"height_ratios": [1, 1.6]}
    )
    win = next(iter(results.values())).window
    peak = 0.0
    for label, res in results.items():
        t = res.t
        e = res.e_arcsec[run]
        sc = res.scores[run]
        tag = "diverged" if sc.diverged else f'RMS {sc.rms_arcsec:.3f}"'
        ax1.plot(t, res.theta_A_deg[run], lw=1.0, label=label)
        ax2.plot(t, e, lw=0.8, label=f"{label} ({tag})")
        m = (t >= win[0]) & (t < win[1])
        if not sc.diverged:
            peak = max(peak, float(abs(e[m]).max()))
    ax1.set_ylabel("theta_A [deg]")
    ax1.legend(loc="lower right", fontsize=8)
    for ax in (ax1, ax2):
        ax.axvspan(win[0], win[1], color="tab:green", alpha=0.07, lw=0)
        ax.grid(alpha=0.3)
    ax2.axhspan(
        -REQUIREMENT_ARCSEC,
        REQUIREMENT_ARCSEC,
        color="tab:orange",
        alpha=0.15,
        lw=0,
        label='±3" requirement band',
    )
    lim = zoom_arcsec or max(3 * REQUIREMENT_ARCSEC, 1.2 * peak)
    ax2.set_ylim(-lim, lim)
    ax2.set_ylabel("error r - theta_A [arcsec]")
    ax2.set_xlabel("time [s]  (shaded green: scoring window)")
    ax2.legend(loc="upper right", fontsize=8)
    if title:
        ax1.set_title(title)
    return save_figure(fig, path)
