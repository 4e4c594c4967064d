"""The wind-torque disturbance as a continuous state-space model, read off the stationary wind.

Owns :func:`torque_disturbance_model`, the one place the H2 design gets its wind shaping from.
It builds nothing of its own: it takes the stationary analysis's sampled wind
(:func:`lct_opt.model.wind.sampled.sampled_wind`: gust filter, gust scale, linearised
torque 2 k_T vbar dv) and recovers the continuous model that was sampled, exactly, so that the
design and the stationary RMS always see the same wind (a filter added in series there, such
as an aerodynamic admittance, reaches the design unchanged). Must not know the loop or solve
a synthesis problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from lct_opt.io.errors import ConfigError


@dataclass(frozen=True, eq=False)
class TorqueDisturbance:
    r"""Fluctuating wind torque driven by unit-intensity white noise w.

    .. math::

        \dot x_f = A x_f + B w, \qquad T_d - \bar T = C x_f

    Attributes
    ----------
    A : ndarray, (n_f, n_f)
        State matrix, 1/s.
    B : ndarray, (n_f, k)
        Noise input, per unit of w (w in s^-1/2; k <= n_f columns, B B^T from the stationary
        covariance).
    C : ndarray, (1, n_f)
        State to torque fluctuation, N m per unit state (the linear term g_1 C_f).
    mean_torque : float
        Mean torque k_T vbar^2, N m (enters the bias, not the H2 norm).
    scenario : str
        Name of the scenario it was built for.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    mean_torque: float
    scenario: str

    @property
    def order(self) -> int:
        return int(self.A.shape[0])

    @property
    def torque_std(self) -> float:
        """Stationary standard deviation of the torque fluctuation, N m."""
        P = scipy.linalg.solve_continuous_lyapunov(self.A, -self.B @ self.B.T)
        return math.sqrt(max(float((self.C @ P @ self.C.T).item()), 0.0))


def torque_disturbance_model(scenario, model) -> TorqueDisturbance:
    """The scenario's wind torque fluctuation as a continuous state-space model.

    From the sampled wind ``(A_d, P, C_f, g_1)`` of the stationary analysis at the scenario's
    step dt: ``A = logm(A_d) / dt`` (exact for |Im eig(A)| dt < pi), ``B B^T = -(A P + P A^T)``
    (the continuous Lyapunov equation P solves), ``C = g_1 C_f``.

    Parameters
    ----------
    scenario : lct_opt.model.scenario.Scenario
        Mean speed, gust amplitude and step.
    model : lct_opt.model.params.ModelData
        Wind constants ``L_u``, ``kappa``, ``k_T``.

    Returns
    -------
    TorqueDisturbance

    Raises
    ------
    ConfigError
        When the scenario has no gust (nothing to shape the design with).
    """
    from lct_opt.model.wind.sampled import sampled_wind

    sw = sampled_wind(scenario, model.wind, "linear")
    name = getattr(scenario, "name", "")
    if sw.n_filter == 0 or sw.g1 == 0.0:
        raise ConfigError(
            None,
            "wind.gust_amplitude",
            f"scenario {name!r} has no gust: the H2 design has no wind to shape it",
            "give a scenario with a gust (gust_amplitude > 0 and mean_speed > 0)",
        )
    Ad, P = np.array(sw.Ad), np.array(sw.P)
    A = np.real(scipy.linalg.logm(Ad)) / sw.dt
    BBt = -(A @ P + P @ A.T)
    w, V = np.linalg.eigh(0.5 * (BBt + BBt.T))
    keep = w > 1e-12 * max(float(w.max()), 0.0)
    B = V[:, keep] * np.sqrt(w[keep])[None, :]
    C = sw.g1 * np.array(sw.C)
    return TorqueDisturbance(A, B, C, float(sw.mean_torque), str(name))
