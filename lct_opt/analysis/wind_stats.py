"""Statistics and spectra of one wind realisation, beside the model's spectra.

Owns the numbers ``lct-opt wind`` prints and plots: means and spreads of the free-stream and
effective speeds and of the torque, their Welch spectra, and the model's one-sided PSDs of
the same quantities. Must not draw random numbers (the realisation comes in), read or write
files, or plot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lct_opt.model.params import WindParams
from lct_opt.model.scenario import Scenario
from lct_opt.model.wind.realization import WindRealization

WELCH_SEGMENT = 8192
"""Samples per Welch segment (Hann window, half overlap): 0.12 Hz resolution at 1 kHz."""


@dataclass(frozen=True)
class WindSummary:
    """Moments of one realisation.

    Attributes
    ----------
    n_samples : int
    dt_s : float
        Step, s.
    duration_s : float
        ``n_samples dt``, s.
    mean_speed_mps : float
        The scenario's vbar, m/s.
    v_mean_mps, v_std_mps : float
        Mean and standard deviation of the free-stream speed, m/s.
    v_e_std_mps : float
        Standard deviation of the effective speed (after the admittance), m/s.
    amplitude_mps : float
        Eq. 35 amplitude ``(max dv - min dv) / 2`` of the free-stream gust, m/s.
    scale : float
        Gain applied to the unscaled gust filter output, 1.
    torque_mean_Nm, torque_std_Nm : float
        Mean and standard deviation of the torque, N m.
    k_T : float
        Torque factor, N m s^2/m^2.
    admittance : str
        The admittance kind of the model.
    """

    n_samples: int
    dt_s: float
    duration_s: float
    mean_speed_mps: float
    v_mean_mps: float
    v_std_mps: float
    v_e_std_mps: float
    amplitude_mps: float
    scale: float
    torque_mean_Nm: float
    torque_std_Nm: float
    k_T: float
    admittance: str

    def as_dict(self) -> dict[str, float | int | str]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def summarize_realization(
    real: WindRealization, scenario: Scenario, wind: WindParams
) -> WindSummary:
    """The moments of ``real``, a realisation of ``scenario`` under ``wind``."""
    return WindSummary(
        n_samples=int(real.t.size),
        dt_s=float(scenario.dt),
        duration_s=float(real.t.size * scenario.dt),
        mean_speed_mps=float(scenario.mean_speed),
        v_mean_mps=float(np.mean(real.v)),
        v_std_mps=float(np.std(real.v)),
        v_e_std_mps=float(np.std(real.v_e)),
        amplitude_mps=float(real.amplitude),
        scale=float(real.scale),
        torque_mean_Nm=float(np.mean(real.T_d)),
        torque_std_Nm=float(np.std(real.T_d)),
        k_T=float(real.k_T),
        admittance=wind.admittance,
    )


@dataclass(frozen=True, eq=False)
class WindSpectra:
    """Welch spectra of one realisation and the model's PSDs, all one-sided.

    Attributes
    ----------
    f_hz : ndarray, (m,)
        Welch frequencies, Hz (0 left out).
    v, v_e : ndarray, (m,)
        Free-stream and effective speed, (m/s)^2/Hz.
    torque : ndarray, (m,)
        Torque, (N m)^2/Hz.
    model_v, model_v_e : ndarray, (m,)
        The model's: ``s^2 2|H|^2`` of the gust filter without and with the admittance,
        (m/s)^2/Hz (zeros without a gust).
    model_torque : ndarray, (m,)
        ``(2 k_T vbar)^2`` times ``model_v_e``: the linearised torque, (N m)^2/Hz.
    """

    f_hz: np.ndarray
    v: np.ndarray
    v_e: np.ndarray
    torque: np.ndarray
    model_v: np.ndarray
    model_v_e: np.ndarray
    model_torque: np.ndarray


def realization_spectra(
    real: WindRealization, scenario: Scenario, wind: WindParams, segment: int = WELCH_SEGMENT
) -> WindSpectra:
    """Welch spectra of ``real`` (segments of ``min(segment, n)`` samples) and the model's."""
    import scipy.signal

    from lct_opt.model.wind.filter import gust_filter

    fs = 1.0 / scenario.dt
    seg = int(min(segment, real.t.size))
    est = [
        scipy.signal.welch(x, fs=fs, nperseg=seg, detrend="constant")
        for x in (real.v, real.v_e, real.T_d)
    ]
    f = est[0][0][1:]
    if scenario.gust_amplitude > 0.0 and scenario.mean_speed > 0.0:
        filt = gust_filter(scenario.mean_speed, wind)
        mv = real.scale**2 * filt.psd(f, effective=False)
        mve = real.scale**2 * filt.psd(f, effective=True)
    else:
        mv = mve = np.zeros_like(f)
    g1 = 2.0 * real.k_T * scenario.mean_speed
    return WindSpectra(
        f_hz=f,
        v=est[0][1][1:],
        v_e=est[1][1][1:],
        torque=est[2][1][1:],
        model_v=mv,
        model_v_e=mve,
        model_torque=g1**2 * mve,
    )
