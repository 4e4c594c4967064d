"""Exact stationary pointing error of the linear fine-tracking loop under the sampled wind.

Owns the augmented discrete system (closed loop + exactly discretised gust filter) and its
stationary mean and covariance. Must not plot, tune or change the loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from lct_opt.analysis.lyapunov import _output_variance
from lct_opt.model.params import PlantParams
from lct_opt.model.scenario import Scenario
from lct_opt.model.wind.sampled import SampledWind, sampled_wind

UNSTABLE_COST = 1.0e4
"""Objective value (arcsec) :func:`stationary_objective` gives an unstable loop; the same
value the simulation objective gives a diverged candidate (``lct_opt.tuning.objective``)."""


# --------------------------------------------------------------------------- the result


@dataclass(frozen=True)
class StationaryRMS:
    """Exact stationary pointing error of one loop under one wind.

    .. math::

        \\mathrm{RMS} = \\sqrt{b^2 + \\sigma^2}, \\quad b = G(1) \\bar T, \\quad
        \\sigma^2 = \\sigma_1^2 + \\sigma_2^2

    with ``G(1) = C_e (I - A)^{-1} B_d`` the DC gain, ``sigma_1`` the part from the linear
    torque term and ``sigma_2`` the part from the ``dv^2`` term (0 for the linear model); the
    two are uncorrelated (odd Gaussian moments vanish).

    Attributes
    ----------
    rms_arcsec : float
        Stationary RMS of e, arcsec (inf when unstable).
    bias_arcsec : float
        Mean error b, arcsec (NaN when unstable).
    std_arcsec : float
        Standard deviation sigma, arcsec (inf when unstable).
    stable : bool
        Spectral radius of A below 1.
    spectral_radius : float
        Largest |eig| of A, 1.
    slowest_time_constant_s : float
        ``-dt / ln(spectral radius)``, s: the loop reaches its stationary statistics only
        several of these after the step transient (inf when unstable).
    ringing_time_constant_s : float
        The same for the slowest oscillatory (complex) mode, s (0 without any): a lightly
        damped closed-loop mode rings after the switch for several of these.
    ringing_frequency_hz : float
        Frequency of that mode, Hz (NaN without any).
    std_linear_arcsec : float
        sigma_1, arcsec.
    std_quadratic_arcsec : float
        sigma_2, arcsec (0 for the linear torque model).
    dc_gain_arcsec_per_Nm : float
        G(1), arcsec/(N m) (NaN when unstable).
    mean_torque_Nm : float
        Mean torque, N m.
    gust_std_m_s : float
        Standard deviation of the scaled gust, m/s.
    gust_scale : float
        Scale s of the unscaled filter output, 1.
    torque : str
        Torque model used.
    reverse_probability : float
        P(v < 0) under the Gaussian gust, 1: where neither torque model is exact.
    """

    rms_arcsec: float
    bias_arcsec: float
    std_arcsec: float
    stable: bool
    spectral_radius: float
    slowest_time_constant_s: float
    ringing_time_constant_s: float
    ringing_frequency_hz: float
    std_linear_arcsec: float
    std_quadratic_arcsec: float
    dc_gain_arcsec_per_Nm: float
    mean_torque_Nm: float
    gust_std_m_s: float
    gust_scale: float
    torque: str
    reverse_probability: float

    @property
    def mean_square(self) -> float:
        """``bias^2 + std^2``, arcsec^2."""
        return self.rms_arcsec**2

    def as_dict(self) -> dict[str, float | bool | str]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


# ------------------------------------------------------------------------------ numerics


def _modes(A: np.ndarray, dt: float) -> tuple[float, float, float]:
    """(spectral radius, ringing time constant (s), ringing frequency (Hz)) of A."""
    if A.shape[0] == 0:
        return 0.0, 0.0, math.nan
    ev = np.linalg.eigvals(A)
    mag = np.abs(ev)
    rho = float(np.max(mag))
    osc = np.flatnonzero((np.abs(ev.imag) > 1e-12) & (mag > 0.0) & (mag < 1.0))
    if osc.size == 0:
        return rho, 0.0, math.nan
    k = osc[int(np.argmax(mag[osc]))]
    return rho, -dt / math.log(mag[k]), abs(float(np.angle(ev[k]))) / (2.0 * math.pi * dt)


def _isserlis_drive(Ad: np.ndarray, Qd: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Covariance of the drive of the lifted state ``q = x (x) x``, (n^2, n^2).

    ``nu = vec(a w^T + w a^T + w w^T - Q)`` with ``a = A_f x ~ N(0, S)``, ``S = A_f P A_f^T``,
    independent of ``w ~ N(0, Q)``; by Isserlis' theorem
    ``E[nu_ij nu_kl] = S_ik Q_jl + S_il Q_jk + S_jk Q_il + S_jl Q_ik + Q_ik Q_jl + Q_il Q_jk``,
    indexed ``(i n + j, k n + l)`` like ``np.kron``.
    """
    n = Ad.shape[0]
    S = Ad @ P @ Ad.T
    T = (
        np.einsum("ik,jl->ijkl", S, Qd)
        + np.einsum("il,jk->ijkl", S, Qd)
        + np.einsum("jk,il->ijkl", S, Qd)
        + np.einsum("jl,ik->ijkl", S, Qd)
        + np.einsum("ik,jl->ijkl", Qd, Qd)
        + np.einsum("il,jk->ijkl", Qd, Qd)
    )
    M = T.reshape(n * n, n * n)
    return 0.5 * (M + M.T)


def _augmented_variance(
    A: np.ndarray, Bd: np.ndarray, Ce: np.ndarray, Fw: np.ndarray, Ww: np.ndarray, g: np.ndarray
) -> float:
    """Error variance of the loop driven by ``T_k = g z_k``, ``z_{k+1} = Fw z_k + drive``."""
    n, m = A.shape[0], Fw.shape[0]
    F = np.zeros((n + m, n + m))
    F[:n, :n] = A
    F[:n, n:] = Bd @ g
    F[n:, n:] = Fw
    W = np.zeros((n + m, n + m))
    W[n:, n:] = Ww
    H = np.hstack([Ce, np.zeros((1, m))])
    return _output_variance(F, W, H)


class _WindAndModes(TypedDict):
    """The fields of :class:`StationaryRMS` that do not depend on the loop's stability."""

    mean_torque_Nm: float
    gust_std_m_s: float
    gust_scale: float
    torque: str
    reverse_probability: float
    spectral_radius: float
    ringing_time_constant_s: float
    ringing_frequency_hz: float


def stationary_error(
    A: np.ndarray, Bd: np.ndarray, Ce: np.ndarray, wind: SampledWind, dt: float
) -> StationaryRMS:
    """Exact stationary mean and spread of the error of a discrete loop under a sampled wind.

    Parameters
    ----------
    A : ndarray, (n, n)
        Closed-loop transition matrix, 1 per step.
    Bd : ndarray, (n, 1)
        Torque input, state per N m (the torque held over the step).
    Ce : ndarray, (1, n)
        State to pointing error, arcsec.
    wind : SampledWind
        The wind, sampled at ``dt``.
    dt : float
        Step, s.

    Returns
    -------
    StationaryRMS
        With ``rms = inf`` and ``stable = False`` when A has an eigenvalue on or outside the
        unit circle.
    """
    A = np.asarray(A, dtype=float)
    Bd = np.asarray(Bd, dtype=float).reshape(-1, 1)
    Ce = np.asarray(Ce, dtype=float).reshape(1, -1)
    rho, tau_ring, f_ring = _modes(A, dt)
    common: _WindAndModes = {
        "mean_torque_Nm": wind.mean_torque,
        "gust_std_m_s": wind.gust_std,
        "gust_scale": wind.scale,
        "torque": wind.torque,
        "reverse_probability": wind.reverse_probability,
        "spectral_radius": rho,
        "ringing_time_constant_s": tau_ring if rho < 1.0 else math.inf,
        "ringing_frequency_hz": f_ring,
    }
    if not rho < 1.0:
        inf, nan = float("inf"), float("nan")
        return StationaryRMS(
            rms_arcsec=inf,
            bias_arcsec=nan,
            std_arcsec=inf,
            stable=False,
            slowest_time_constant_s=inf,
            std_linear_arcsec=inf,
            std_quadratic_arcsec=inf if wind.g2 else 0.0,
            dc_gain_arcsec_per_Nm=nan,
            **common,
        )
    n = A.shape[0]
    dc = float((Ce @ np.linalg.solve(np.eye(n) - A, Bd)).item())
    bias = dc * wind.mean_torque
    var1 = var2 = 0.0
    if wind.n_filter and wind.g1 != 0.0:
        var1 = _augmented_variance(A, Bd, Ce, wind.Ad, wind.Qd, wind.g1 * wind.C)
    if wind.n_filter and wind.g2 != 0.0:
        Fq = np.kron(wind.Ad, wind.Ad)
        Wq = _isserlis_drive(wind.Ad, wind.Qd, wind.P)
        var2 = _augmented_variance(A, Bd, Ce, Fq, Wq, wind.g2 * np.kron(wind.C, wind.C))
    tau = -dt / math.log(rho) if rho > 0.0 else 0.0
    return StationaryRMS(
        rms_arcsec=math.sqrt(bias**2 + var1 + var2),
        bias_arcsec=bias,
        std_arcsec=math.sqrt(var1 + var2),
        stable=True,
        slowest_time_constant_s=tau,
        std_linear_arcsec=math.sqrt(var1),
        std_quadratic_arcsec=math.sqrt(var2),
        dc_gain_arcsec_per_Nm=dc,
        **common,
    )


# --------------------------------------------------------------------- controllers, API


def stationary_rms(
    setup,
    model,
    scenario: Scenario,
    *,
    true_plant: PlantParams | None = None,
    torque: str = "linear",
) -> StationaryRMS:
    """Exact stationary RMS of a named controller on a scenario (fine tracking, no saturation).

    Ideal sampling only (controller at the plant step): for a sampled-data loop
    :func:`lct_opt.loop.linearize.discrete_loop` raises ``ValueError``.

    Parameters
    ----------
    setup : lct_opt.loop.setup.ControllerSetup
        Controller, gains and H-inf feedback.
    model : lct_opt.model.params.ModelData
        Nominal model (controller constants) and wind constants.
    scenario : Scenario
        Wind, step ``dt`` and horizon (the horizon enters through the expected amplitude).
    true_plant : PlantParams, optional
        The plant the loop runs on when it differs from the nominal one.
    torque : {"linear", "quadratic"}
        Torque model.

    Returns
    -------
    StationaryRMS
    """
    from lct_opt.loop.linearize import discrete_loop

    inputs = setup.inputs(model, scenario, true_plant=true_plant)
    loop = discrete_loop(setup.structure, inputs, scenario.dt)
    return stationary_error(
        loop.A, loop.Bd, loop.Ce, sampled_wind(scenario, model.wind, torque), scenario.dt
    )


def stationary_objective(
    setup,
    model,
    scenarios: Sequence[Scenario],
    *,
    torque: str = "linear",
    unstable_cost: float = UNSTABLE_COST,
) -> float:
    """Mean exact stationary RMS over scenarios: a fast, smooth tuning objective.

    Smooth in the gains wherever the loop is stable (a rational function of the loop
    matrices); no seeds, no simulation.

    Parameters
    ----------
    setup : lct_opt.loop.setup.ControllerSetup
    model : lct_opt.model.params.ModelData
    scenarios : sequence of Scenario
    torque : {"linear", "quadratic"}
    unstable_cost : float
        Value returned when the loop is unstable on any scenario, arcsec.

    Returns
    -------
    float
        Mean over scenarios of the stationary RMS, arcsec.
    """
    if not scenarios:
        raise ValueError("stationary_objective needs at least one scenario")
    vals = []
    for sc in scenarios:
        res = stationary_rms(setup, model, sc, torque=torque)
        if not res.stable:
            return float(unstable_cost)
        vals.append(res.rms_arcsec)
    return float(np.mean(vals))
