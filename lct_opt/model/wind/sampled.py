"""The wind as the stationary analysis sees it: the exactly sampled gust filter and torque law.

Owns the discrete gust model and the linearised or quadratic torque statistics. Must not
know the loop.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.model.params import WindParams
from lct_opt.model.scenario import Scenario

TORQUE_MODELS = ("linear", "quadratic")
"""Torque models: linearised about the mean wind, or the full square (exact for v > 0)."""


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
        Wind-load filter transition (1), process-noise and stationary covariances (1/s):
        the Davenport gust filter, then the aerodynamic admittance; empty (0, 0) without a
        gust.
    C : ndarray, (1, n_f)
        The effective gust (admittance-filtered), m/s per unit state (unscaled): the speed
        the torque law sees.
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
    wind_params: WindParams,
) -> SampledWind:
    from lct_opt.model import wind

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
    filt = wind.gust_filter(mean_speed, wind_params)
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
        np.array(disc.C_e),
        dt,
    )


def sampled_wind(scenario: Scenario, wind: WindParams, torque: str = "linear") -> SampledWind:
    """The scenario's wind, sampled at its step, with the ``"expected"`` gust scale.

    The scale is ``gust_amplitude / expected_gust_amplitude(vbar, L_u, kappa, n_steps, dt).mean``:
    the factor :mod:`lct_opt.model.wind` applies for ``gust_scaling = "expected"``. A scenario with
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
        wind,
    )
