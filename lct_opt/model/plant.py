"""The 7-state LCT azimuth plant: numeric LTI and CasADi symbolic dynamics from one builder.

Owns the plant equations and their discretisation. Must not know about controllers or wind.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import casadi as ca
import control
import numpy as np
import scipy.linalg

from lct_opt.model.params import PlantParams

STATE_NAMES = ("I", "omega_m", "theta_m", "theta_1", "omega_1", "theta_2", "omega_2")
"""States in the paper's order: A, rad/s, rad (motor side); rad, rad/s, rad, rad/s (antenna)."""

PARAM_NAMES = tuple(f.name for f in fields(PlantParams))
RAD2DEG = 180.0 / math.pi
RAD2ARCSEC = RAD2DEG * 3600.0

SXLike = Any
"""A float or a CasADi expression (SX or MX), as the symbolic builders take and return them.

CasADi's type stubs keep SX and MX apart (no operator accepts a union of the two), while the
builders run on either kind, so such values are typed as ``Any``."""


def plant_matrices_symbolic(
    p: Mapping[str, SXLike],
) -> tuple[SXLike, SXLike, SXLike, SXLike]:
    r"""Continuous-time matrices of the azimuth plant, for numeric or symbolic parameters.

    .. math::

        L_a \dot I = -R_a I - K_b \omega_m + K_{amp} u_c \\
        J_m \dot\omega_m = K_{DCM} I - D_m \omega_m - T_s/N, \quad
        T_s = K_{RDC}(\theta_m/N - \theta_1) \\
        J_A \ddot\theta_1 = -D_1 \dot\theta_1 + T_s + T_d \\
        \ddot\theta_2 = \omega_2^2(\theta_1-\theta_2) + 2\zeta_2\omega_2(\dot\theta_1-\dot\theta_2)

    Parameters
    ----------
    p : dict
        Every name of :class:`PlantParams`, as a float or a CasADi expression.

    Returns
    -------
    A, B, Bd, C : casadi.SX or MX
        7x7, 7x1 (input u_c in V), 7x1 (input T_d in N m), 1x7 (output theta_A in rad).
    """
    sym = ca.MX if any(isinstance(v, ca.MX) for v in p.values()) else ca.SX
    w2 = 2 * math.pi * p["f2"]
    ks = p["K_RDC"]
    N = p["N"]
    A = sym.zeros(7, 7)
    A[0, 0] = -p["R_a"] / p["L_a"]
    A[0, 1] = -p["K_b"] / p["L_a"]
    A[1, 0] = p["K_DCM"] / p["J_m"]
    A[1, 1] = -p["D_m"] / p["J_m"]
    A[1, 2] = -ks / (N * N * p["J_m"])
    A[1, 3] = ks / (N * p["J_m"])
    A[2, 1] = 1
    A[3, 4] = 1
    A[4, 2] = ks / (N * p["J_A"])
    A[4, 3] = -ks / p["J_A"]
    A[4, 4] = -p["D1"] / p["J_A"]
    A[5, 6] = 1
    A[6, 3] = w2 * w2
    A[6, 4] = 2 * p["zeta2"] * w2
    A[6, 5] = -(w2 * w2)
    A[6, 6] = -2 * p["zeta2"] * w2
    B = sym.zeros(7, 1)
    B[0, 0] = p["K_amp"] / p["L_a"]
    Bd = sym.zeros(7, 1)
    Bd[4, 0] = 1 / p["J_A"]
    C = sym.zeros(1, 7)
    C[0, 5] = 1
    return A, B, Bd, C


def actuator_matrices_symbolic(p: Mapping[str, SXLike]) -> tuple[SXLike, SXLike, SXLike]:
    """Actuator model of LQR-DOB (seed Eq. 25-26): motor rows with the antenna held still.

    Returns
    -------
    A_g, B_g, C_g
        3x3, 3x1 (input u_d in V), 1x3 (output reducer torque (K_RDC/N) theta_m in N m),
        over x_g = [I, omega_m, theta_m].
    """
    A, B, _, _ = plant_matrices_symbolic(p)
    A_g = A[0:3, 0:3]
    B_g = B[0:3, 0]
    C_g = ca.horzcat(0, 0, p["K_RDC"] / p["N"])
    return A_g, B_g, C_g


@dataclass(frozen=True)
class Mode:
    """One eigenmode of the open-loop plant.

    Attributes
    ----------
    freq_hz : float
        Natural frequency |s|/2pi, Hz (0 for the free integrator).
    damping : float
        Damping ratio -Re(s)/|s| (1 for real poles).
    pole : complex
        The pole, rad/s.
    """

    freq_hz: float
    damping: float
    pole: complex


@dataclass(frozen=True)
class PlantModel:
    """The numeric plant, built from :class:`PlantParams`.

    Attributes
    ----------
    params : PlantParams
    A, B, Bd, C : ndarray
        Continuous-time matrices: (7, 7); (7, 1) per V of u_c; (7, 1) per N m of T_d;
        (1, 7) to theta_A in rad.
    """

    params: PlantParams
    A: np.ndarray
    B: np.ndarray
    Bd: np.ndarray
    C: np.ndarray

    @property
    def ss(self) -> control.StateSpace:
        """``control.StateSpace`` with inputs (u_c [V], T_d [N m]) and output theta_A [rad]."""
        return control.ss(
            self.A,
            np.hstack([self.B, self.Bd]),
            self.C,
            np.zeros((1, 2)),
            inputs=["u_c", "T_d"],
            outputs=["theta_A"],
            states=list(STATE_NAMES),
            name="lct_azimuth",
        )

    def modes(self) -> list[Mode]:
        """Open-loop poles grouped as modes, sorted by frequency."""
        out = []
        for s in np.linalg.eigvals(self.A):
            if s.imag < -1e-9:
                continue
            mag = abs(s)
            out.append(
                Mode(mag / (2 * math.pi), (-s.real / mag) if mag > 1e-9 else 1.0, complex(s))
            )
        return sorted(out, key=lambda m: m.freq_hz)

    def slew_limit_rad_s(self) -> float:
        """Steady antenna rate with u_c held at U_COM, rad/s.

        Solves the plant's rate equilibrium with both viscous dampings included; the simple
        estimate K_amp U_COM / (K_b N) ignores the current needed to overcome damping.
        """
        p = self.params
        # Steady slewing: omega_m = N omega_A, T_s = D1 omega_A, K_DCM I = D_m omega_m + T_s/N.
        per_omega_m_current = (p.D_m + p.D1 / p.N**2) / p.K_DCM
        omega_m = p.K_amp * p.U_COM / (p.R_a * per_omega_m_current + p.K_b)
        return omega_m / p.N

    def steady_current_per_torque(self) -> float:
        """Armature current that holds the antenna still against a constant torque, A/(N m).

        At rest the reducer carries -T_d, so K_DCM I = -T_d / N.
        """
        p = self.params
        return -1.0 / (p.N * p.K_DCM)

    def steady_voltage_per_torque(self) -> float:
        """Command voltage that holds the antenna still against a constant torque, V/(N m)."""
        p = self.params
        return self.steady_current_per_torque() * p.R_a / p.K_amp

    def p_offset_deg_per_torque(self, K_p: float) -> float:
        """Steady pointing error e = r - theta_A under P control per N m of torque, deg/(N m).

        Parameters
        ----------
        K_p : float
            Proportional gain, V/deg.
        """
        return self.steady_voltage_per_torque() / K_p

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact zero-order-hold discretisation.

        Parameters
        ----------
        dt : float
            Step, s.

        Returns
        -------
        Ad, Bud, Bdd : ndarray
            (7, 7), (7, 1), (7, 1).
        """
        Ad, Bud, Bdd = zoh(self.A, np.hstack([self.B, self.Bd]), dt, split=(1, 1))
        return Ad, Bud, Bdd


def zoh(
    A: np.ndarray, B: np.ndarray, dt: float, split: tuple[int, ...] | None = None
) -> tuple[np.ndarray, ...]:
    """Exact zero-order-hold discretisation by one matrix exponential.

    Parameters
    ----------
    A : ndarray, (n, n)
    B : ndarray, (n, m)
    dt : float
        Step, s.
    split : tuple of int, optional
        Split the discrete input matrix into column blocks of these widths.

    Returns
    -------
    tuple
        ``(Ad, Bd)`` or ``(Ad, *blocks)``.
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = scipy.linalg.expm(M)
    Ad, Bd = E[:n, :n], E[:n, n:]
    if split is None:
        return Ad, Bd
    blocks, start = [], 0
    for w in split:
        blocks.append(Bd[:, start : start + w])
        start += w
    return (Ad, *blocks)


def build_plant(params: PlantParams) -> PlantModel:
    """Numeric plant from parameters, through the same builder as the symbolic one."""
    A, B, Bd, C = plant_matrices_symbolic(params.as_dict())
    conv = [np.array(ca.DM(M), dtype=float) for M in (A, B, Bd, C)]
    return PlantModel(params, *conv)


def symbolic_plant(
    params: PlantParams, symbols: tuple[str, ...] = ()
) -> tuple[ca.SX, tuple[ca.Function, SXLike, SXLike, SXLike, SXLike]]:
    """CasADi dynamics with chosen parameters left symbolic.

    Parameters
    ----------
    params : PlantParams
        Values for the parameters not made symbolic.
    symbols : tuple of str
        Names of parameters to make symbolic, e.g. ``("J_A", "K_RDC")``.

    Returns
    -------
    p_sym : casadi.SX
        Column of the symbols, in the order given.
    (f, A, B, Bd, C)
        ``f`` is a ``casadi.Function`` ``(x[7], u_c, T_d, p_sym) -> xdot``; A, B, Bd, C are the
        symbolic matrices.
    """
    unknown = [s for s in symbols if s not in PARAM_NAMES]
    if unknown:
        raise KeyError(f"unknown plant parameter(s) {unknown}; known: {', '.join(PARAM_NAMES)}")
    p_sym = ca.SX.sym("p", len(symbols))
    values: dict[str, SXLike] = dict(params.as_dict())
    for i, name in enumerate(symbols):
        values[name] = p_sym[i]
    A, B, Bd, C = plant_matrices_symbolic(values)
    x = ca.SX.sym("x", 7)
    u = ca.SX.sym("u_c")
    d = ca.SX.sym("T_d")
    f = ca.Function(
        "lct_plant", [x, u, d, p_sym], [A @ x + B * u + Bd * d], ["x", "u_c", "T_d", "p"], ["xdot"]
    )
    return p_sym, (f, A, B, Bd, C)
