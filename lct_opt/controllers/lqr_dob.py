"""LQR-DOB (seed Eq. 25-31): the gains from the ARE and the feedforward block.

Owns the LQR gain computation on the internal actuator model and its discrete update.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import scipy.linalg

from lct_opt.model.params import PlantParams
from lct_opt.model.plant import actuator_matrices_symbolic, zoh


@dataclass(frozen=True)
class LqrDobGains:
    """LQR-DOB gains and the discrete internal actuator model.

    Attributes
    ----------
    K1 : ndarray, (1, 3)
        State feedback R^-1 B_g^T P over x_g = [I (A), omega_m (rad/s), theta_m (rad)], V per
        unit state.
    K_r : float
        Reference gain, V/(N m).
    P : ndarray, (3, 3)
        ARE solution (seed Eq. 31).
    A_g, B_g, C_g : ndarray
        Continuous actuator model (3x3, 3x1, 1x3).
    Agd, Bgd : ndarray
        Its zero-order-hold discretisation at ``dt``.
    dc_ratio : float
        Steady-state ratio of actuator torque to reference with these gains (1 for "dc").
    dt : float
        Step, s.
    """

    K1: np.ndarray
    K_r: float
    P: np.ndarray
    A_g: np.ndarray
    B_g: np.ndarray
    C_g: np.ndarray
    Agd: np.ndarray
    Bgd: np.ndarray
    dc_ratio: float
    dt: float

    @property
    def discrete_spectral_radius(self) -> float:
        """Largest |eig| of Agd - Bgd K1: the internal loop as implemented (< 1 is stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.Agd - self.Bgd @ self.K1))))


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@lru_cache(maxsize=64)
def actuator_model(plant: PlantParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Numeric A_g, B_g, C_g of the internal actuator model (cached per plant; read-only)."""
    A_g, B_g, C_g = (
        _frozen(np.array(ca.DM(M), dtype=float))
        for M in actuator_matrices_symbolic(plant.as_dict())
    )
    return A_g, B_g, C_g


CARE_RESIDUAL_MAX = 1e-8
"""Largest accepted relative residual of the ARE solution before falling back to SciPy."""


def care_residual(A: np.ndarray, B: np.ndarray, Qm: np.ndarray, R: float, P: np.ndarray) -> float:
    """Relative residual of ``A^T P + P A - P B R^-1 B^T P + Qm = 0`` (Frobenius norms).

    ``||res|| / (2 ||A^T P|| + ||P B R^-1 B^T P|| + ||Qm||)``: near machine precision for
    an accurate solution, whatever the scaling of Q and R.
    """
    T1 = A.T @ P
    T2 = (P @ B) @ (B.T @ P) / R
    res = T1 + T1.T - T2 + Qm
    scale = 2 * np.linalg.norm(T1) + np.linalg.norm(T2) + np.linalg.norm(Qm)
    return float(np.linalg.norm(res) / scale)


def solve_care(A: np.ndarray, B: np.ndarray, Qm: np.ndarray, R: float) -> np.ndarray:
    """Stabilising solution of the continuous ARE with a scalar input weight ``R``.

    SLICOT's SB02MD (Schur method on the scaled Hamiltonian). On this 3-state model it is,
    with the checks below, 5 times faster than :func:`scipy.linalg.solve_continuous_are` and
    at least as accurate (``python benchmarks/bench_riccati.py``: worst relative residual
    1.2e-10 against SciPy's 3.2e-9 over Q in {1, 15, 100}, R in [1e3, 1e11]);
    SciPy's solver takes over if the solution does not stabilise or its residual exceeds
    :data:`CARE_RESIDUAL_MAX`.
    """
    import slycot

    n = A.shape[0]
    try:
        P = slycot.sb02md(n, A.copy(), (B @ B.T) / R, Qm.copy(), "C", scal="G")[0]
        P = 0.5 * (P + P.T)
        stabilising = np.all(np.linalg.eigvals(A - B @ (B.T @ P) / R).real < 0)
        if stabilising and care_residual(A, B, Qm, R, P) <= CARE_RESIDUAL_MAX:
            return P
    except (ValueError, ArithmeticError, slycot.exceptions.SlycotError):
        pass
    return scipy.linalg.solve_continuous_are(A, B, Qm, np.array([[R]]))


@lru_cache(maxsize=256)
def lqr_dob_gains(
    plant: PlantParams, Q: float, R: float, dt: float, feedforward_gain: str = "dc"
) -> LqrDobGains:
    """Solve seed Eq. 31 and form the tracking gain.

    Parameters
    ----------
    plant : PlantParams
        The controller's nominal plant.
    Q : float
        Weight on (T~ - r)^2, 1/(N m)^2.
    R : float
        Weight on u_d^2, 1/V^2.
    dt : float
        Controller step, s.
    feedforward_gain : {"dc", "costate"}
        See :class:`lct_opt.controllers.gains.GainSet`.

    Results are cached (the tuner asks for the same gains for the exact evaluation, the
    gradient and the loop inputs); their arrays are read-only.
    """
    A_g, B_g, C_g = actuator_model(plant)
    P = solve_care(A_g, B_g, Q * C_g.T @ C_g, R)
    K1 = (B_g.T @ P) / R
    Acl = A_g - B_g @ K1
    G_cl0 = float(-(C_g @ np.linalg.solve(Acl, B_g))[0, 0])
    if feedforward_gain == "dc":
        K_r = 1.0 / G_cl0
    else:
        K_r = float(-(B_g.T @ np.linalg.solve(Acl.T, C_g.T))[0, 0] * Q / R)
    Agd, Bgd = zoh(A_g, B_g, dt)
    K1, P, Agd, Bgd = (_frozen(a) for a in (K1, P, Agd, Bgd))
    return LqrDobGains(K1, K_r, P, A_g, B_g, C_g, Agd, Bgd, G_cl0 * K_r, dt)


def lqr_dob_block(xg, r, K1, K_r, Agd, Bgd):
    """One step of the LQR-DOB feedforward with its internal actuator model.

    Parameters
    ----------
    xg : casadi.SX, (3, 1)
        Internal model state [I, omega_m, theta_m].
    r : casadi.SX
        Torque reference, N m (r = -T_do).
    K1, K_r, Agd, Bgd : casadi.SX
        Gains and the discrete model.

    Returns
    -------
    u_d, xg_next
        Feedforward command (V) and the next internal state.
    """
    u_d = -(K1 @ xg) + K_r * r
    return u_d, Agd @ xg + Bgd * u_d


def lqr_dob_sensitivity(
    plant: PlantParams, Q: float, R: float, dt: float, feedforward_gain: str = "dc"
) -> tuple[LqrDobGains, np.ndarray, np.ndarray]:
    """Gains and their exact derivatives with respect to (Q, R).

    By the implicit function theorem on the ARE
    A_g^T P + P A_g - P B_g R^-1 B_g^T P + Q C_g^T C_g = 0: with A_cl = A_g - B_g K1,
    A_cl^T dP + dP A_cl = -(dQ C_g^T C_g + dR K1^T K1), a Lyapunov solve per parameter;
    dK1 = R^-1 B_g^T dP - (dR/R) K1; and K_r follows by differentiating its formula.

    Returns
    -------
    gains : LqrDobGains
    dK1 : ndarray, (2, 3)
        Rows d K1/dQ and d K1/dR.
    dKr : ndarray, (2,)
        d K_r/dQ and d K_r/dR.
    """
    g = lqr_dob_gains(plant, Q, R, dt, feedforward_gain)
    A, B, C = g.A_g, g.B_g, g.C_g
    Acl = A - B @ g.K1
    CtC = C.T @ C
    KtK = g.K1.T @ g.K1
    dK1 = np.zeros((2, 3))
    dKr = np.zeros(2)
    Minv_B = np.linalg.solve(Acl, B)
    G = float(-(C @ Minv_B)[0, 0])
    for i, (dQ, dR) in enumerate(((1.0, 0.0), (0.0, 1.0))):
        rhs = -(dQ * CtC + dR * KtK)
        dP = scipy.linalg.solve_continuous_lyapunov(Acl.T, rhs)
        dK = (B.T @ dP) / R - (dR / R) * g.K1
        dK1[i] = dK.ravel()
        # d(Acl^-1) = Acl^-1 B dK Acl^-1, since dAcl = -B dK.
        dMinv_B = np.linalg.solve(Acl, B @ (dK @ Minv_B))
        dG = float(-(C @ dMinv_B)[0, 0])
        if feedforward_gain == "dc":
            dKr[i] = -dG / G**2
        else:
            # K_r = (Q/R) * (-B^T Acl^-T C^T) = (Q/R) * G_T with G_T the same scalar as G.
            dKr[i] = (dQ / R - dR * Q / R**2) * G + (Q / R) * dG
    return g, dK1, dKr
