"""A discrete state-space feedback block (the H-inf controller); no synthesis here."""

from __future__ import annotations


def ss_block(xk, e_deg, AK, BK, CK, DK):
    """One step of x+ = AK x + BK e, u = CK x + DK e.

    Parameters
    ----------
    xk : casadi.SX, (nk, 1)
        Controller state.
    e_deg : casadi.SX
        Error input, deg.
    AK, BK, CK, DK : casadi.SX
        Discrete matrices, (nk, nk), (nk, 1), (1, nk), (1, 1); u in V.

    Returns
    -------
    u_b, xk_next
        Output, V, and the next state.
    """
    return CK @ xk + DK * e_deg, AK @ xk + BK * e_deg
