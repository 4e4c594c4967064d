"""The existing proportional controller (seed §4.1); a single expression, no state."""

from __future__ import annotations


def p_block(e_deg, K_p):
    """Proportional law u_p = K_p e.

    Parameters
    ----------
    e_deg : casadi.SX or float
        Pointing error r - theta_A, deg.
    K_p : casadi.SX or float
        Gain, V/deg.

    Returns
    -------
    u_p : casadi.SX or float
        Command before saturation, V.
    """
    return K_p * e_deg
