"""The fine-tracking loop as discrete LTI systems, read off the same CasADi step.

Owns linearisation (exact: the fine-tracking step without saturation is linear) of the
controller and of the closed loop. Must not simulate or synthesise.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from lct_opt.loop.inputs import LoopInputs
from lct_opt.loop.step import _symbols, controller_step_expr
from lct_opt.loop.structure import C_NAMES, CI, MAT_NAMES, PLANT_CY, LoopStructure
from lct_opt.model.plant import RAD2ARCSEC


@dataclass(frozen=True)
class DiscreteLoop:
    """Discrete LTI views of one loop in fine tracking (switch held, saturation off).

    The controller is x_c+ = Ac x_c + Bc y, u_c = Cc x_c + Dc y with y = [theta_A (rad),
    omega_A (rad/s), theta_m (rad)]; the reference is zero (the loop is linear, so a constant
    reference only shifts the equilibrium). The plant is x+ = Ad x + Bu u_c + Bw T_d,
    y = Cy x, with n = ``structure.n_plant`` states (7 for the modelled plant).

    Attributes
    ----------
    Ad, Bu, Bw : ndarray
        Plant, (n, n), (n, 1) per V, (n, 1) per N m.
    Cy : ndarray, (3, n)
        Plant state to measurements.
    Ac, Bc, Cc, Dc : ndarray
        Controller on its active states.
    A : ndarray
        Closed loop [x; x_c], (n + n_c) square.
    Bd : ndarray
        Closed loop input matrix for T_d, per N m.
    Ce : ndarray, (1, n + n_c)
        Closed-loop state to the pointing error e = -Cy[0] x = -theta_A, arcsec.
    dt : float
        Step, s.
    """

    Ad: np.ndarray
    Bu: np.ndarray
    Bw: np.ndarray
    Cy: np.ndarray
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    A: np.ndarray
    Bd: np.ndarray
    Ce: np.ndarray
    dt: float

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0


@lru_cache(maxsize=32)
def _controller_jacobians(structure: LoopStructure, dt: float) -> ca.Function:
    n_c = structure.n_state - structure.n_plant
    cs = ca.SX.sym("cs", n_c)
    y = ca.SX.sym("y", 3)
    m = _symbols(structure)
    c = ca.SX.sym("c", len(C_NAMES))
    u, cs_next, _ = controller_step_expr(structure, cs, y, m, c, dt, "linear")
    outs = [
        ca.jacobian(cs_next, cs),
        ca.jacobian(cs_next, y),
        ca.jacobian(u, cs),
        ca.jacobian(u, y),
    ]
    return ca.Function("lct_ctrl_jac", [cs, y, *[m[n] for n in MAT_NAMES], c], outs)


CY = PLANT_CY
"""Measurement map of the 7-state plant (read-only; :data:`lct_opt.loop.structure.PLANT_CY`)."""


def discrete_loop(structure: LoopStructure, inputs: LoopInputs, dt: float) -> DiscreteLoop:
    """Linearise the fine-tracking loop of ``inputs`` (exact for the linear regime).

    Ideal sampling only (controller at the plant step, no delay); sampled-data loops are
    periodic, see :func:`lct_opt.loop.simulator.linear_spectral_radius`. The plant is the one in
    ``inputs`` (``structure.n_plant`` states, measured through ``inputs.mats["Cy"]``).

    Raises
    ------
    ValueError
        For a sampled-data structure, or inputs that do not fit the structure.
    """
    if not structure.sampling.ideal:
        raise ValueError("discrete_loop needs ideal sampling (controller at the plant step)")
    inputs.check(structure)
    n_p = structure.n_plant
    n_c = structure.n_state - n_p
    c0 = inputs.with_c(r=0.0)
    f = _controller_jacobians(structure, dt)
    Jcc, Jcy, Juc, Juy = (np.array(M) for M in f(np.zeros(n_c), np.zeros(3), *c0.args()))
    idx = [i - n_p for i in structure.active_states() if i >= n_p]
    Ac, Bc = Jcc[np.ix_(idx, idx)], Jcy[idx, :]
    Cc, Dc = Juc[:, idx], Juy
    Ad, Bu, Bw = inputs.mats["Ad"], inputs.mats["Bu"], inputs.mats["Bw"]
    Cy = np.array(inputs.mats["Cy"], dtype=float)
    n = n_p + len(idx)
    A = np.zeros((n, n))
    A[:n_p, :n_p] = Ad + Bu @ Dc @ Cy
    A[:n_p, n_p:] = Bu @ Cc
    A[n_p:, :n_p] = Bc @ Cy
    A[n_p:, n_p:] = Ac
    Bd = np.vstack([Bw, np.zeros((len(idx), 1))])
    Ce = np.zeros((1, n))
    Ce[0, :n_p] = 0.0 - RAD2ARCSEC * Cy[0]  # 0.0 - keeps unmeasured entries +0.0
    return DiscreteLoop(Ad, Bu, Bw, Cy, Ac, Bc, Cc, Dc, A, Bd, Ce, dt)


def reference_of(inputs: LoopInputs) -> float:
    """The loop's reference, rad."""
    return float(inputs.c[CI["r"]])
