"""The controller switching policy (seed Eq. 34), exact or smoothed; no other logic."""

from __future__ import annotations

import casadi as ca


def sigmoid(x):
    r"""Algebraic sigmoid :math:`\tfrac12 (1 + \tfrac{x/2}{\sqrt{1 + x^2/4}})`, from 0 to 1.

    Its slope at 0 is 1/4, the logistic function's, so a width epsilon means the same near
    the threshold; its tails fall as 1/x^2 (1 % at x = 10) rather than exponentially. It
    costs one square root and one division where the logistic costs a ``tanh`` (a library
    call), once per step in each of the gradient's forward and reverse sweeps. Finite for
    |x| < 1e150.
    """
    h = 0.5 * x
    return 0.5 * (1 + h / ca.sqrt(1 + h * h))


def csp_block(e_deg, mode, u_p, u_fine, delta_h, hysteresis, smooth_eps=None):
    r"""Blend the transient and fine-tracking commands.

    Exact (``smooth_eps is None``): fine tracking when |e| <= delta_h, or, once in fine
    tracking, while |e| <= delta_h + hysteresis; Eq. 34 when hysteresis = 0.
    Smoothed (``smooth_eps`` given): the indicator becomes
    :math:`\sigma((\Delta_h + b m - |e|_\epsilon)/\epsilon)` with
    :math:`|e|_\epsilon = \sqrt{e^2 + \epsilon^2}`, used only for gradients.

    Parameters
    ----------
    e_deg : casadi.SX
        Error, deg.
    mode : casadi.SX
        Fine-tracking indicator of the previous step (0 or 1; in [0, 1] when smoothed).
    u_p, u_fine : casadi.SX
        Transient (P) and fine (k_b u_b + k_f u_d) commands, V.
    delta_h, hysteresis : casadi.SX or float
        Threshold and band, deg.
    smooth_eps : casadi.SX or float, optional
        Sigmoid width, deg (> 0); None for the exact switch.

    Returns
    -------
    u, w
        Blended command (V) and the fine-tracking weight w (the next mode).
    """
    thr = delta_h + hysteresis * mode
    if smooth_eps is None:
        w = ca.if_else(ca.fabs(e_deg) <= thr, 1.0, 0.0)
    else:
        w = sigmoid((thr - ca.sqrt(e_deg * e_deg + smooth_eps * smooth_eps)) / smooth_eps)
    return w * u_fine + (1 - w) * u_p, w
