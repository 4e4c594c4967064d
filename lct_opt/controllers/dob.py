"""The time-domain disturbance observer with its output filter (seed Eq. 19-24).

Owns the observer's discrete update; the nominal rigid model is A_n = [[0, 1], [0, -D1/J_A]],
B_n = [0, 1/J_A]^T (spec). Knows nothing of the plant simulation.
"""

from __future__ import annotations

import casadi as ca


def dob_block(z, T_do, theta_A, omega_A, theta_m, L1, L2, lam, J_A, D1, K_RDC, N, dt):
    r"""One exact zero-order-hold step of the TD-DOB and its low-pass filter.

    .. math::

        \hat T_d = z + L x_n, \qquad
        \dot z = -L B_n (z + L x_n) - L (A_n x_n + B_n T_s), \qquad
        T_s = K_{RDC}(\theta_m/N - \theta_A) \\
        \lambda \dot T_{do} = \hat T_d - T_{do}

    so that d(d_hat)/dt = a (T_d - d_hat) with a = L B_n = L2/J_A on the nominal model.
    The measurements and d_hat are held over the step.

    Parameters
    ----------
    z : casadi.SX
        Observer state, N m.
    T_do : casadi.SX
        Filtered estimate (filter state), N m.
    theta_A, omega_A : casadi.SX
        Measured antenna angle (rad) and rate (rad/s).
    theta_m : casadi.SX
        Measured motor angle, rad.
    L1, L2 : casadi.SX or float
        Observer gain, N m/rad and N m s/rad; L2 > 0.
    lam : casadi.SX or float
        Filter time constant, s.
    J_A, D1, K_RDC, N : float
        Nominal inertia (kg m^2), damping (N m s/rad), reducer stiffness (N m/rad), ratio.
    dt : float
        Step, s.

    Returns
    -------
    d_hat, T_do, z_next, T_do_next
        Raw estimate (N m), filtered estimate used now (N m), next states.
    """
    a = L2 / J_A
    T_s = K_RDC * (theta_m / N - theta_A)
    d_hat = z + L1 * theta_A + L2 * omega_A
    # dz/dt = -a z + v, with v held over the step.
    v = -a * (L1 * theta_A + L2 * omega_A) - (L1 - L2 * D1 / J_A) * omega_A - a * T_s
    ez = ca.exp(-a * dt)
    z_next = ez * z + (1 - ez) / a * v
    ef = ca.exp(-dt / lam)
    T_do_next = ef * T_do + (1 - ef) * d_hat
    return d_hat, T_do, z_next, T_do_next
