"""Exact stationary pointing error of the linear fine-tracking loop under the sampled wind.

Owns the augmented discrete system (closed loop + exactly discretised gust filter), its
stationary mean and covariance, and their validation against the simulator. Must not plot,
tune or change the loop: the loop comes from :func:`lct_opt.linearize.discrete_loop` and the
wind from :mod:`lct_opt.wind`.

Model
-----
In fine tracking without saturation the loop is the discrete LTI system

.. math::

    X_{k+1} = A X_k + B_d T_k, \\qquad e_k = C_e X_k \\ \\text{(arcsec)},

with the torque ``T_k`` held over ``[t_k, t_k + dt)`` (as in the simulator). The gust is the
sampled Davenport filter of :mod:`lct_opt.wind`, ``x_{k+1} = A_f x_k + w_k``,
``w_k ~ N(0, Q_f)``, ``dv_k = s C_f x_k``, stationary from ``k = 0`` (``x_0 ~ N(0, P_f)``),
scaled by ``s = A / E[amplitude]`` (the ``gust_scaling = "expected"`` factor). The torque
``k_T v|v|`` with ``v = vbar + dv`` is, while ``v > 0``,

.. math::

    T_k = k_T \\bar v^2 + 2 k_T \\bar v\\, dv_k + k_T\\, dv_k^2 .

``torque = "linear"`` keeps the first two terms (the linearisation about the mean);
``torque = "quadratic"`` keeps all three, which is exact whenever ``v > 0``: the square of the
Gaussian gust state is carried exactly to second order by the lifted state
``q_k = x_k \\otimes x_k``, ``q_{k+1} = (A_f \\otimes A_f) q_k + vec(Q_f) + \\nu_k`` with a
martingale-difference drive ``\\nu_k`` of known covariance (Isserlis' theorem).

The mean error is the DC gain times the mean torque, and the fluctuation variance is
``C_e \\Pi C_e^T`` with ``\\Pi`` the solution of the discrete Lyapunov equation of the augmented
system. Both are exact for the sampled process, so the stationary RMS
``sqrt(bias^2 + std^2)`` is the limit of the simulated RMS over a long window once the step
transient has died out.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from lct_opt.errors import ConfigError
from lct_opt.params import PlantParams, WindParams
from lct_opt.scenario import Scenario

__all__ = [
    "TORQUE_MODELS",
    "LYAPUNOV_METHODS",
    "UNSTABLE_COST",
    "SampledWind",
    "SimulatedMeanSquare",
    "StationaryRMS",
    "ComparisonCell",
    "compare_grid",
    "compare_with_simulation",
    "comparison_tables",
    "discrete_lyapunov",
    "sampled_wind",
    "simulated_mean_square",
    "stationary_error",
    "stationary_objective",
    "stationary_rms",
]

TORQUE_MODELS = ("linear", "quadratic")
"""Torque models: linearised about the mean wind, or the full square (exact for v > 0)."""

UNSTABLE_COST = 1.0e4
"""Objective value (arcsec) :func:`stationary_objective` gives an unstable loop; the same
value the simulation objective gives a diverged candidate (``lct_opt.objective``)."""


# --------------------------------------------------------------------------- the wind


@dataclass(frozen=True, eq=False)
class SampledWind:
    """The wind torque of a scenario as the simulator samples it, for the stationary analysis.

    .. math::

        T_k = \\bar T + g_1 C_f x_k + g_2 \\left((C_f x_k)^2 - C_f P_f C_f^T\\right),
        \\qquad g_1 = 2 k_T \\bar v s, \\quad g_2 = k_T s^2 \\ (0 \\text{ if linear})

    Attributes
    ----------
    mean_speed : float
        vbar, m/s.
    k_T : float
        Torque factor, N m s^2/m^2.
    scale : float
        Gust scale s, 1 (0 without a gust).
    torque : str
        One of :data:`TORQUE_MODELS`.
    Ad, Qd, P : ndarray, (n_f, n_f)
        Gust filter transition (1), process-noise and stationary covariances (1/s); empty
        (0, 0) without a gust.
    C : ndarray, (1, n_f)
        Gust filter output, m/s per unit state (unscaled).
    dt : float
        Step, s.
    """

    mean_speed: float
    k_T: float
    scale: float
    torque: str
    Ad: np.ndarray
    Qd: np.ndarray
    P: np.ndarray
    C: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        for name in ("Ad", "Qd", "P", "C"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)  # shared through the cache of sampled_wind
            object.__setattr__(self, name, a)

    @property
    def n_filter(self) -> int:
        """Gust filter order n_f (0 without a gust)."""
        return int(self.Ad.shape[0])

    @property
    def gust_std(self) -> float:
        """Standard deviation of the scaled gust dv, m/s."""
        if self.n_filter == 0:
            return 0.0
        return float(self.scale * math.sqrt(max((self.C @ self.P @ self.C.T).item(), 0.0)))

    @property
    def mean_torque(self) -> float:
        """Mean torque, N m: ``k_T vbar^2`` (linear) or ``k_T (vbar^2 + sigma^2)`` (quadratic)."""
        extra = self.gust_std**2 if self.torque == "quadratic" else 0.0
        return self.k_T * (self.mean_speed**2 + extra)

    @property
    def g1(self) -> float:
        """Torque per m/s of gust (linear term), N m s/m."""
        return 2.0 * self.k_T * self.mean_speed * self.scale

    @property
    def g2(self) -> float:
        """Torque per (unit filter output)^2 (quadratic term), N m; 0 for the linear model."""
        return self.k_T * self.scale**2 if self.torque == "quadratic" else 0.0

    @property
    def reverse_probability(self) -> float:
        """P(vbar + dv < 0) for the Gaussian gust, 1: where ``v|v|`` is not ``v^2``."""
        sigma = self.gust_std
        if sigma == 0.0:
            return 0.0 if self.mean_speed >= 0 else 1.0
        return 0.5 * math.erfc(self.mean_speed / (sigma * math.sqrt(2.0)))


@functools.lru_cache(maxsize=64)
def _sampled_wind_cached(
    mean_speed: float,
    amplitude: float,
    L_u: float,
    kappa: float,
    k_T: float,
    n_steps: int,
    dt: float,
    torque: str,
) -> SampledWind:
    from lct_opt import wind

    empty = np.zeros((0, 0))
    if amplitude == 0.0:
        return SampledWind(mean_speed, k_T, 0.0, torque, empty, empty, empty, np.zeros((1, 0)), dt)
    if mean_speed <= 0.0:
        raise ConfigError(
            None,
            "wind.mean_speed",
            "the Davenport spectrum needs a mean speed > 0 m/s for a gust",
            "set mean_speed > 0 or gust_amplitude = 0",
        )
    filt = wind.davenport_filter(mean_speed, L_u, kappa)
    disc = wind.discretize_filter(filt, dt)
    est = wind.expected_gust_amplitude(mean_speed, L_u, kappa, n_steps, dt)
    scale = amplitude / est.mean
    return SampledWind(
        mean_speed,
        k_T,
        float(scale),
        torque,
        np.array(disc.Ad),
        np.array(disc.Qd),
        np.array(disc.P),
        np.array(disc.C),
        dt,
    )


def sampled_wind(scenario: Scenario, wind: WindParams, torque: str = "linear") -> SampledWind:
    """The scenario's wind, sampled at its step, with the ``"expected"`` gust scale.

    The scale is ``gust_amplitude / expected_gust_amplitude(vbar, L_u, kappa, n_steps, dt).mean``:
    the factor :mod:`lct_opt.wind` applies for ``gust_scaling = "expected"``. A scenario with
    ``gust_scaling = "realization"`` gets the same scale (its per-realisation scale is random
    and not stationary); compare such a scenario with the simulator through
    ``dataclasses.replace(scenario, gust_scaling="expected")``.

    Parameters
    ----------
    scenario : Scenario
    wind : WindParams
        ``L_u``, ``kappa`` and ``k_T``.
    torque : {"linear", "quadratic"}
        Torque model (see the module docstring).

    Returns
    -------
    SampledWind

    Raises
    ------
    ConfigError
        A gust without a positive mean speed, or an unknown torque model.
    """
    if torque not in TORQUE_MODELS:
        raise ConfigError(
            None, "torque", f"unknown torque model {torque!r}", f"use one of {TORQUE_MODELS}"
        )
    return _sampled_wind_cached(
        float(scenario.mean_speed),
        float(scenario.gust_amplitude),
        float(wind.L_u),
        float(wind.kappa),
        float(wind.k_T),
        int(scenario.n_steps),
        float(scenario.dt),
        torque,
    )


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


LYAPUNOV_METHODS = ("doubling", "scipy")
"""Solvers of :func:`discrete_lyapunov`."""


def discrete_lyapunov(F: np.ndarray, W: np.ndarray, method: str = "doubling") -> np.ndarray:
    """Stationary covariance ``Pi = F Pi F^T + W`` of a stable discrete system.

    The state basis is first balanced (``scipy.linalg.matrix_balance``): the loop's states
    span many orders of magnitude (rad next to N m), and an unscaled solve loses the small
    pointing-error variance in round-off.

    ``method = "doubling"`` (default) sums the series ``Pi = sum_k F^k W F^kT`` by squaring,
    ``Pi_{j+1} = Pi_j + F_j Pi_j F_j^T``, ``F_{j+1} = F_j^2`` (Smith's method), until
    ``F_j`` vanishes: every term is positive semidefinite, so nothing cancels, and it stays
    accurate when eigenvalues crowd the unit circle (the H-inf loops have 1 - 1e-6, the gust
    filter 1 - 2e-6; about 27 squarings). ``method = "scipy"`` calls
    ``scipy.linalg.solve_discrete_lyapunov`` (bilinear transformation to a continuous
    equation), which loses about six digits there: on the H-inf loop the two differ by
    5e-6 relative, and the doubling agrees with a frequency-domain integral to 4e-11.

    Parameters
    ----------
    F : ndarray, (n, n)
        Transition matrix, spectral radius < 1.
    W : ndarray, (n, n)
        Drive covariance, symmetric positive semidefinite.
    method : {"doubling", "scipy"}

    Returns
    -------
    ndarray, (n, n)
        Pi, symmetric.

    Raises
    ------
    ValueError
        Unknown method, or the doubling did not converge in 64 squarings (F not stable).
    """
    if method not in LYAPUNOV_METHODS:
        raise ValueError(f"method must be one of {LYAPUNOV_METHODS}")
    _, (d, _) = scipy.linalg.matrix_balance(F, permute=False, separate=True)
    d = np.asarray(d, dtype=float)
    Fs = F * d[None, :] / d[:, None]
    Pi = W / np.outer(d, d)
    if method == "scipy":
        Pi = scipy.linalg.solve_discrete_lyapunov(Fs, Pi)
    else:
        M = Fs
        for _ in range(64):
            Pi = Pi + M @ Pi @ M.T
            M = M @ M
            if not np.all(np.isfinite(M)):
                break
            if float(np.max(np.abs(M))) < 1e-20:
                break
        else:
            raise ValueError("the doubling did not converge: is F stable (spectral radius < 1)?")
        if not np.all(np.isfinite(Pi)):
            raise ValueError("the doubling overflowed: is F stable (spectral radius < 1)?")
    Pi = 0.5 * (Pi + Pi.T)
    return Pi * np.outer(d, d)


def _output_variance(F: np.ndarray, W: np.ndarray, H: np.ndarray) -> float:
    """``H Pi H^T`` with ``Pi = F Pi F^T + W`` (:func:`discrete_lyapunov`), unit of H^2."""
    Pi = discrete_lyapunov(F, W)
    return max(float((H @ Pi @ H.T).item()), 0.0)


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
    common = {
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
    :func:`lct_opt.linearize.discrete_loop` raises ``ValueError``.

    Parameters
    ----------
    setup : lct_opt.experiment.ControllerSetup
        Controller, gains and H-inf feedback.
    model : lct_opt.params.ModelData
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
    from lct_opt.linearize import discrete_loop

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
    setup : lct_opt.experiment.ControllerSetup
    model : lct_opt.params.ModelData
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


# ------------------------------------------------------------------- against simulation


@dataclass(frozen=True)
class SimulatedMeanSquare:
    """Monte Carlo estimate of the mean square error over a window, with its standard error.

    The runs are independent (one seed each), so the standard error of the mean square uses
    the spread across runs of the per-run window mean squares: it accounts for the time
    correlation inside a run without modelling it.

    Attributes
    ----------
    mean_square : float
        Mean over runs of the window mean square, arcsec^2 (NaN if any run diverged).
    std_error : float
        Sample standard deviation of the per-run mean squares / sqrt(n_runs), arcsec^2.
    rms_arcsec : float
        ``sqrt(mean_square)``, arcsec.
    rms_std_error : float
        Delta-method standard error of ``rms_arcsec``, ``std_error / (2 rms)``, arcsec.
    mean_rms_arcsec : float
        Mean over runs of the per-run RMS (the paper's statistic), arcsec.
    n_runs : int
    n_diverged : int
    window : tuple of float
        Scoring window, s.
    """

    mean_square: float
    std_error: float
    rms_arcsec: float
    rms_std_error: float
    mean_rms_arcsec: float
    n_runs: int
    n_diverged: int
    window: tuple[float, float]

    def z_score(self, exact: StationaryRMS) -> float:
        """``(simulated - exact mean square) / std_error``, 1."""
        if self.std_error == 0.0:
            return 0.0 if self.mean_square == exact.mean_square else float("inf")
        return (self.mean_square - exact.mean_square) / self.std_error


def simulated_mean_square(
    rms_per_run: Sequence[float], window: tuple[float, float], diverged: Sequence[bool]
) -> SimulatedMeanSquare:
    """Summarise per-run window RMS values (arcsec) as a mean-square estimate."""
    rms = np.asarray(rms_per_run, dtype=float)
    n_div = int(np.sum(np.asarray(diverged, dtype=bool)))
    n = int(rms.size)
    if n_div or n == 0:
        nan = float("nan")
        return SimulatedMeanSquare(nan, nan, nan, nan, nan, n, n_div, window)
    ms = rms**2
    mean = float(np.mean(ms))
    se = float(np.std(ms, ddof=1) / math.sqrt(n)) if n > 1 else float("nan")
    r = math.sqrt(mean)
    return SimulatedMeanSquare(
        mean,
        se,
        r,
        se / (2.0 * r) if r > 0 else float("nan"),
        float(np.mean(rms)),
        n,
        0,
        window,
    )


def compare_with_simulation(
    setup,
    model,
    scenario: Scenario,
    seeds: Sequence[int],
    *,
    torque: str = "linear",
) -> tuple[StationaryRMS, SimulatedMeanSquare]:
    """Exact stationary RMS and the simulator's estimate on the same scenario.

    The scenario is simulated with ``gust_scaling = "expected"`` (the stationary scaling);
    every other field is kept. The simulation includes the step transient, saturation and the
    torque ``k_T v|v|``; agreement needs a window that starts several
    :attr:`StationaryRMS.slowest_time_constant_s` after the switch to fine tracking.

    Parameters
    ----------
    setup : lct_opt.experiment.ControllerSetup
    model : lct_opt.params.ModelData
    scenario : Scenario
    seeds : sequence of int
        Run seeds.
    torque : {"linear", "quadratic"}
        Torque model of the exact figure.

    Returns
    -------
    (StationaryRMS, SimulatedMeanSquare)
    """
    from lct_opt.experiment import simulate
    from lct_opt.simulate import SimOptions

    sc = replace(scenario, gust_scaling="expected")
    exact = stationary_rms(setup, model, sc, torque=torque)
    res = simulate(setup, sc, model, list(seeds), options=SimOptions(keep_traces=False))
    est = simulated_mean_square(
        [s.rms_arcsec for s in res.scores], sc.window, [s.diverged for s in res.scores]
    )
    return exact, est


# ------------------------------------------------------------ the controller x wind grid


@dataclass(frozen=True)
class ComparisonCell:
    """Exact stationary RMS against the simulator for one controller on one scenario.

    Attributes
    ----------
    scenario, controller : str
    label : str
        Gain-set label.
    exact : StationaryRMS
        Linear torque model.
    exact_quadratic : StationaryRMS
        Quadratic torque model (exact for v > 0).
    sim : SimulatedMeanSquare
        With ``gust_scaling = "expected"``.
    t_linear_s : float
        Median time fine tracking starts (0 for P, which has no switch), s.
    settled : bool
        The window starts at least 5 ringing time constants
        (:attr:`StationaryRMS.ringing_time_constant_s`) after ``t_linear_s``, so the
        oscillation the switch excites has decayed below 1 % in the window.
    """

    scenario: str
    controller: str
    label: str
    exact: StationaryRMS
    exact_quadratic: StationaryRMS
    sim: SimulatedMeanSquare
    t_linear_s: float
    settled: bool

    def row(self) -> dict[str, float | str | bool | int]:
        """Flat, JSON- and CSV-ready numbers."""
        s = self.sim
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "label": self.label,
            "exact_rms_arcsec": self.exact.rms_arcsec,
            "exact_bias_arcsec": self.exact.bias_arcsec,
            "exact_std_arcsec": self.exact.std_arcsec,
            "exact_quadratic_rms_arcsec": self.exact_quadratic.rms_arcsec,
            "exact_quadratic_bias_arcsec": self.exact_quadratic.bias_arcsec,
            "exact_quadratic_std_arcsec": self.exact_quadratic.std_arcsec,
            "sim_rms_arcsec": s.rms_arcsec,
            "sim_rms_std_error_arcsec": s.rms_std_error,
            "sim_mean_rms_arcsec": s.mean_rms_arcsec,
            "sim_mean_square": s.mean_square,
            "sim_mean_square_std_error": s.std_error,
            "n_runs": s.n_runs,
            "n_diverged": s.n_diverged,
            "z_linear": s.z_score(self.exact),
            "z_quadratic": s.z_score(self.exact_quadratic),
            "reverse_probability": self.exact.reverse_probability,
            "slowest_time_constant_s": self.exact.slowest_time_constant_s,
            "ringing_time_constant_s": self.exact.ringing_time_constant_s,
            "ringing_frequency_hz": self.exact.ringing_frequency_hz,
            "t_linear_s": self.t_linear_s,
            "settled": self.settled,
            "stable": self.exact.stable,
        }


@dataclass(frozen=True)
class _GridTask:
    setups: tuple
    labels: tuple[str, ...]
    model: object
    scenario: Scenario
    seeds: tuple[int, ...]


def _grid_task(task: _GridTask) -> list[ComparisonCell]:
    from lct_opt.experiment import wind_torque_batch
    from lct_opt.simulate import SimOptions, Simulator

    sc = replace(task.scenario, gust_scaling="expected")
    W = wind_torque_batch(sc, task.model, list(task.seeds))
    cells = []
    for setup, label in zip(task.setups, task.labels, strict=True):
        ex = stationary_rms(setup, task.model, sc, torque="linear")
        exq = stationary_rms(setup, task.model, sc, torque="quadratic")
        sim = Simulator(setup.structure, sc.dt, sc.n_steps, SimOptions(keep_traces=False))
        res = sim.run(setup.inputs(task.model, sc), W, sc.window)
        est = simulated_mean_square(
            [s.rms_arcsec for s in res.scores], sc.window, [s.diverged for s in res.scores]
        )
        ts = [s.t_switch for s in res.scores if s.t_switch is not None]
        t_lin = float(np.median(ts)) if ts else 0.0
        settled = bool(ex.stable and sc.window[0] - t_lin >= 5.0 * ex.ringing_time_constant_s)
        cells.append(ComparisonCell(sc.name, setup.name, label, ex, exq, est, t_lin, settled))
    return cells


def compare_grid(
    setups: Sequence,
    model,
    scenarios: Sequence[Scenario],
    seeds: Sequence[int],
    *,
    labels: Sequence[str] | None = None,
    executor=None,
) -> list[ComparisonCell]:
    """Exact stationary RMS against the simulator on a controller x scenario grid.

    Each scenario is one executor task (its wind is realised once for every controller).

    Parameters
    ----------
    setups : sequence of lct_opt.experiment.ControllerSetup
    model : lct_opt.params.ModelData
    scenarios : sequence of Scenario
        Simulated with ``gust_scaling = "expected"``.
    seeds : sequence of int
        Run seeds per cell.
    labels : sequence of str, optional
        One per setup; the controller names by default.
    executor : lct_opt.executors.ExecutorOptions or Executor, optional
        Serial by default.

    Returns
    -------
    list of ComparisonCell
        Scenario-major, in the order given.
    """
    from lct_opt.executors import Executor, ExecutorOptions, make_executor

    labs = tuple(labels) if labels is not None else tuple(s.name for s in setups)
    tasks = [_GridTask(tuple(setups), labs, model, sc, tuple(seeds)) for sc in scenarios]
    own = not isinstance(executor, Executor)
    ex = make_executor(executor or ExecutorOptions(kind="serial")) if own else executor
    try:
        parts = ex.map(_grid_task, tasks)
    finally:
        if own:
            ex.close()
    return [c for part in parts for c in part]


def comparison_tables(cells: Sequence[ComparisonCell]) -> tuple[str, str]:
    """The grid as (CSV, Markdown) text."""
    import csv
    import io

    rows = [c.row() for c in cells]
    buf = io.StringIO()
    if rows:
        wr = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        wr.writeheader()
        wr.writerows(rows)

    def f(v: float, nd: int = 4) -> str:
        if isinstance(v, float) and math.isnan(v):
            return "-"
        if isinstance(v, float) and math.isinf(v):
            return "unstable"
        return f"{v:.{nd}g}"

    head = [
        "scenario",
        "controller",
        "exact bias",
        "exact std",
        "exact RMS",
        "exact RMS (v^2)",
        "simulated RMS +- SE",
        "z (lin)",
        "z (v^2)",
        "tau slowest [s]",
        "tau ringing [s] at [Hz]",
        "settled",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r in rows:
        sim = (
            "diverged"
            if r["n_diverged"]
            else f"{f(r['sim_rms_arcsec'])} +- {f(r['sim_rms_std_error_arcsec'], 2)}"
        )
        lines.append(
            "| "
            + " | ".join(
                [
                    str(r["scenario"]),
                    str(r["label"]),
                    f(r["exact_bias_arcsec"]),
                    f(r["exact_std_arcsec"]),
                    f(r["exact_rms_arcsec"]),
                    f(r["exact_quadratic_rms_arcsec"]),
                    sim,
                    f(r["z_linear"], 3),
                    f(r["z_quadratic"], 3),
                    f(r["slowest_time_constant_s"], 3),
                    f"{f(r['ringing_time_constant_s'], 3)} at {f(r['ringing_frequency_hz'], 4)}",
                    "yes" if r["settled"] else "no",
                ]
            )
            + " |"
        )
    return buf.getvalue(), "\n".join(lines) + "\n"
