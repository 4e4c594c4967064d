"""The exact stationary RMS of the linear loop and its exact gradient with respect to the gains.

Owns differentiating :func:`lct_opt.analysis.stationary.stationary_error` (linear torque law):
the bias ``b = T_bar Ce (I - A)^-1 Bd`` and the variance of the loop driven by the sampled gust
filter, whose derivative is one forward Lyapunov equation per parameter
(:func:`lct_opt.tuning.loop_figures.variance_derivatives`); with it the quantisation-noise
variance the objective may add. Must not tune or simulate.
"""

from __future__ import annotations

import math

import numpy as np

from lct_opt.analysis.lyapunov import discrete_lyapunov
from lct_opt.loop.inputs import DiscretePlant
from lct_opt.model.wind.sampled import SampledWind
from lct_opt.tuning.loop_figures import decay_rates, noise_variance, variance_derivatives
from lct_opt.tuning.sensitivity import ControllerLinearization


def stationary_value_and_gradient(
    lin: ControllerLinearization,
    plant: DiscretePlant,
    wind: SampledWind,
    noise: list | None = None,
) -> tuple[float, np.ndarray]:
    """Stationary RMS pointing error (arcsec) and its gradient over ``lin.names``.

    .. math::

        \\mathrm{RMS} = \\sqrt{b^2 + \\sigma^2 + \\sigma_q^2}

    with b and sigma as :class:`lct_opt.analysis.stationary.StationaryRMS` has them (linear
    torque law) and sigma_q the quantisation-noise part (0 without ``noise``).

    Parameters
    ----------
    lin : ControllerLinearization
    plant : DiscretePlant
        The plant the loop runs on (nominal for tuning).
    wind : SampledWind
        ``torque = "linear"``.
    noise : list, optional
        Noise inputs ``(variance, b, db)`` of :func:`lct_opt.tuning.loop_figures.noise_variance`.

    Returns
    -------
    (float, ndarray)
        inf and NaN gradients when the loop is unstable.

    Raises
    ------
    ValueError
        For the quadratic torque law (no gradient is offered for it).
    """
    if wind.g2 != 0.0:
        raise ValueError("the stationary gradient covers the linear torque law only")
    d = len(lin.names)
    A, Bd, Ce = lin.closed_loop(plant)
    if not decay_rates(A, lin.dt, k=1)[0][0] > 0:
        return math.inf, np.full(d, np.nan)
    if not d:  # the value alone: as lct_opt.analysis.stationary.stationary_error has it
        return _value(A, Bd, Ce, wind, noise), np.zeros(0)
    dA = lin.closed_loop_derivative(plant)
    n = A.shape[0]
    I_A = np.eye(n) - A
    x = np.linalg.solve(I_A, Bd)  # (n, 1)
    y = np.linalg.solve(I_A.T, Ce.T)  # (n, 1)
    bias = float((Ce @ x).item()) * wind.mean_torque
    dbias = wind.mean_torque * np.einsum("i,kij,j->k", y[:, 0], dA, x[:, 0])
    var = 0.0
    dvar = np.zeros(d)
    if wind.n_filter and wind.g1 != 0.0:
        m = wind.n_filter
        F = np.zeros((n + m, n + m))
        F[:n, :n] = A
        F[:n, n:] = Bd @ (wind.g1 * wind.C)
        F[n:, n:] = wind.Ad
        W = np.zeros((n + m, n + m))
        W[n:, n:] = wind.Qd
        H = np.hstack([Ce, np.zeros((1, m))])
        P = discrete_lyapunov(F, W)
        var = max(float((H @ P @ H.T).item()), 0.0)
        dF = np.zeros((d, n + m, n + m))
        dF[:, :n, :n] = dA
        dvar = variance_derivatives(F, P, H, dF)
    vq, dvq = 0.0, np.zeros(d)
    if noise:
        vq, g = noise_variance(A, Ce, noise, dA)
        dvq = g if g is not None else dvq
    rms = math.sqrt(bias * bias + var + vq)
    return rms, (bias * dbias + 0.5 * dvar + 0.5 * dvq) / max(rms, 1e-300)


def _value(A: np.ndarray, Bd: np.ndarray, Ce: np.ndarray, wind: SampledWind, noise) -> float:
    """The stationary RMS alone, arcsec (the formulas of ``stationary_error``)."""
    from lct_opt.analysis.stationary import stationary_error

    rms = stationary_error(A, Bd, Ce, wind, lin_dt(wind)).rms_arcsec
    if not noise:
        return rms
    vq, _ = noise_variance(A, Ce, noise)
    return math.sqrt(rms * rms + vq)


def lin_dt(wind: SampledWind) -> float:
    """The step the wind was sampled at, s."""
    return float(wind.dt)
