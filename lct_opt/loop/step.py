"""One step of the closed loop as CasADi expressions: controller blocks, sampling, plant.

Owns the symbolic step and its unrolled blocks. Must not compile, run or read files.
"""

from __future__ import annotations

import math

import casadi as ca

from lct_opt.controllers import (
    csp_block,
    dob_block,
    lqr_dob_block,
    p_block,
    ss_block,
)
from lct_opt.loop.structure import (
    C_NAMES,
    CI,
    MAT_NAMES,
    VARIANTS,
    LoopStructure,
)
from lct_opt.model.plant import RAD2DEG


def _symbols(structure: LoopStructure) -> dict[str, ca.SX]:
    nk = structure.nk
    n_p = structure.n_plant
    shapes = {
        "Ad": (n_p, n_p),
        "Bu": (n_p, 1),
        "Bw": (n_p, 1),
        "Cy": (3, n_p),
        "AK": (nk, nk),
        "BK": (nk, 1),
        "CK": (1, nk),
        "DK": (1, 1),
        "CKpinv": (nk, 1),
        "Agd": (3, 3),
        "Bgd": (3, 1),
        "K1": (1, 3),
    }
    return {n: ca.SX.sym(n, *shapes[n]) for n in MAT_NAMES}


def controller_step_expr(
    structure: LoopStructure, cs, meas, m: dict, c, dt: float, variant: str = "exact"
):
    """Symbolic one step of the DOB-CPC controller alone.

    Parameters
    ----------
    structure : LoopStructure
    cs : casadi.SX
        Controller state [xK(nk), z, T_do, xg(3), mode], length ``structure.n_ctrl``.
    meas : casadi.SX
        Measurements named in :data:`MEAS_NAMES`.
    m : dict
        Symbolic matrices (see :data:`MAT_NAMES`; the plant's are not used here).
    c : casadi.SX
        Scalar parameters (see :data:`C_NAMES`); the reference is ``c[CI["r"]]``.
    dt : float
        Controller step, s.
    variant : str
        One of :data:`VARIANTS`.

    Returns
    -------
    u_c, cs_next, y
        Command (V), next controller state, and the outputs named in :data:`Y_NAMES`.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}")
    nk = structure.nk
    xk = cs[0:nk]
    z, T_do, xg, mode = cs[nk], cs[nk + 1], cs[nk + 2 : nk + 5], cs[nk + 5]
    theta_A, omega_A, theta_m = meas[0], meas[1], meas[2]
    C = {n: c[CI[n]] for n in C_NAMES}
    e_deg = (C["r"] - theta_A) * RAD2DEG
    u_p = p_block(e_deg, C["K_p"])

    zero = ca.SX(0)
    if structure.feedback == "ss":
        u_b, xk_run = ss_block(xk, e_deg, m["AK"], m["BK"], m["CK"], m["DK"])
        xk_reset = C["bumpless"] * (m["CKpinv"] @ (u_p - m["DK"] * e_deg))
    else:
        u_b, xk_run, xk_reset = u_p, xk, xk
    if structure.feedforward:
        d_hat, T_do_now, z_next, T_do_next = dob_block(
            z,
            T_do,
            theta_A,
            omega_A,
            theta_m,
            C["L1"],
            C["L2"],
            C["lam"],
            C["J_A"],
            C["D1"],
            C["K_RDC"],
            C["N"],
            dt,
        )
        u_d, xg_next = lqr_dob_block(xg, -T_do_now, m["K1"], C["K_r"], m["Agd"], m["Bgd"])
    else:
        d_hat, T_do_now, z_next, T_do_next, u_d, xg_next = zero, zero, z, T_do, zero, xg

    if structure.csp:
        u_fine = C["k_b"] * u_b + C["k_f"] * u_d
        if variant == "linear":
            u_raw, w = u_fine, ca.SX(1)
        else:
            eps = C["smooth_eps"] if variant == "smooth" else None
            u_raw, w = csp_block(e_deg, mode, u_p, u_fine, C["delta_h"], C["hysteresis"], eps)
    else:
        u_raw, w = u_p, ca.SX(1)
    U = C["U_COM"]
    u_c = u_raw if variant == "linear" else ca.fmin(ca.fmax(u_raw, -U), U)
    sat = ca.if_else(ca.fabs(u_raw) > U, 1.0, 0.0)
    xk_next = w * xk_run + (1 - w) * xk_reset if structure.feedback == "ss" else xk
    cs_next = ca.vertcat(xk_next, z_next, T_do_next, xg_next, w)
    y = ca.vertcat(theta_A, u_c, w, sat, d_hat, T_do_now, u_d, u_b)
    return u_c, cs_next, y


def _quantize(angle, bits: int):
    """Encoder reading of an angle (rad) with ``bits`` per revolution (round to nearest)."""
    if bits <= 0:
        return angle
    q = 2 * math.pi / 2**bits
    return q * ca.floor(angle / q + 0.5)


def step_expr(
    structure: LoopStructure,
    s,
    Td,
    m: dict,
    c,
    dt: float,
    variant: str = "exact",
    tick: bool = True,
    y_plant=None,
):
    """Symbolic one-step update of the closed loop: controller, then the plant's ZOH step.

    Parameters
    ----------
    structure : LoopStructure
    s : casadi.SX
        Stacked state [x(n_plant), controller state (see :func:`controller_step_expr`),
        sampling states: held outputs, delay line (oldest first), previous encoder angle].
    Td : casadi.SX
        Wind torque held over the step, N m.
    m, c, variant
        As for :func:`controller_step_expr`; ``m`` also holds the plant's Ad, Bu, Bw and its
        measurement map Cy (x to [theta_A, omega_A, theta_m]).
    dt : float
        Plant step, s; the controller step is ``dt * structure.sampling.every``.
    tick : bool
        Whether the controller updates at this plant step (always with ideal sampling).
    y_plant : casadi.SX, optional
        The plant's outputs ``Cy x`` the controller measures at this tick, (3, 1); computed
        from ``x`` when not given. A separate symbol here lets a linearisation keep the
        measurement map as its own factor (:func:`lct_opt.loop.simulator.linear_spectral_radius`).

    Returns
    -------
    s_next, y
        Next state and the outputs named in :data:`Y_NAMES`; ``theta_A`` is the measured
        angle ``Cy[0] x`` before the encoder.
    """
    smp = structure.sampling
    n_p = structure.n_plant
    x = s[0:n_p]
    i = n_p + structure.n_ctrl
    cs = s[n_p:i]
    hold = s[i : i + smp.n_hold]
    i += smp.n_hold
    line = s[i : i + 3 * smp.delay]
    i += 3 * smp.delay
    prev = s[i] if smp.diff_velocity else None
    if not tick:
        u_c = hold[0]
        y = ca.vertcat(m["Cy"][0, :] @ x, hold)
        s_next = ca.vertcat(m["Ad"] @ x + m["Bu"] * u_c + m["Bw"] * Td, s[n_p:])
        return s_next, y
    dt_c = dt * smp.every
    lin = variant == "linear"  # encoders are linearised as ideal
    y_true = m["Cy"] @ x if y_plant is None else y_plant  # [theta_A, omega_A, theta_m]
    theta_A = y_true[0] if lin else _quantize(y_true[0], smp.bits_A)
    theta_m = y_true[2] if lin else _quantize(y_true[2], smp.bits_m)
    omega_A = (theta_A - prev) / dt_c if smp.diff_velocity else y_true[1]
    fresh = ca.vertcat(theta_A, omega_A, theta_m)
    if smp.delay:
        meas = line[0:3]
        line_next = ca.vertcat(line[3:], fresh)
    else:
        meas, line_next = fresh, ca.SX(0, 1)
    u_c, cs_next, y = controller_step_expr(structure, cs, meas, m, c, dt_c, variant)
    y = ca.vertcat(y_true[0], y[1:])
    hold_next = y[1:] if smp.n_hold else ca.SX(0, 1)
    prev_next = theta_A if smp.diff_velocity else ca.SX(0, 1)
    x_next = m["Ad"] @ x + m["Bu"] * u_c + m["Bw"] * Td
    return ca.vertcat(x_next, cs_next, hold_next, line_next, prev_next), y


def step_function(structure: LoopStructure, dt: float, variant: str = "exact") -> ca.Function:
    """``step(s, Td, *mats, c) -> (s_next, y)`` as an SX Function."""
    s = ca.SX.sym("s", structure.n_state)
    Td = ca.SX.sym("Td")
    m = _symbols(structure)
    c = ca.SX.sym("c", len(C_NAMES))
    s_next, y = step_expr(structure, s, Td, m, c, dt, variant)
    return ca.Function("lct_step", [s, Td, *[m[n] for n in MAT_NAMES], c], [s_next, y])


def block_function(structure: LoopStructure, dt: float, M: int) -> ca.Function:
    """M exact steps unrolled: ``block(s, W[1xM], *mats, c) -> (s_next, Y[ny x M])``.

    Unrolling a short block in SX and accumulating blocks keeps the parameters from being
    copied once per step.
    """
    s = ca.SX.sym("s", structure.n_state)
    W = ca.SX.sym("W", 1, M)
    m = _symbols(structure)
    c = ca.SX.sym("c", len(C_NAMES))
    ys = []
    sk = s
    every = structure.sampling.every
    for k in range(M):
        sk, yk = step_expr(structure, sk, W[k], m, c, dt, "exact", tick=k % every == 0)
        ys.append(yk)
    return ca.Function("lct_block", [s, W, *[m[n] for n in MAT_NAMES], c], [sk, ca.horzcat(*ys)])


def block_length(n_steps: int, target: int = 20, every: int = 1) -> int:
    """Block length: a multiple of ``every`` dividing n_steps, the largest <= max(target,
    every)."""
    if n_steps % every:
        raise ValueError(
            f"the horizon ({n_steps} steps) is not a whole number of controller "
            f"periods ({every} steps)"
        )
    for M in range(max(target, every), 0, -1):
        if M % every == 0 and n_steps % M == 0:
            return M
    return every
