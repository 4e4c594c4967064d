"""LQR as a semidefinite programme (cvxpy + Clarabel) with its ARE check; no H-inf, no SLICOT.

Owns :func:`lqr_lmi`, its scaled H2-form SDP and the ARE residual. Must not do H-inf synthesis
(that is :mod:`lct_opt.synth.lmi`) and must not call SLICOT; SciPy is used only for the exact
balancing and the closed-loop Lyapunov equation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from lct_opt.io.errors import SynthesisError
from lct_opt.synth._sdp import SOLVED, load_cvxpy, psd_sqrt, solve_sdp, sym, whiten
from lct_opt.synth.analysis import is_stable


@dataclass(frozen=True, eq=False)
class LqrLmiResult:
    """LQR solved as an SDP (see :func:`lqr_lmi`).

    Attributes
    ----------
    P : ndarray, (n, n)
        The cost matrix of the SDP's gain, (A - BK)^T P + P (A - BK) + Q + K^T R K = 0; at the
        optimum it is the stabilizing ARE solution (J = x0^T P x0).
    K : ndarray, (m, n)
        Gain R^-1 B^T P, u = -K x (the ARE's relation between P and K).
    K_sdp : ndarray, (m, n)
        The SDP's own gain W Y^-1. P is stationary in K, so P (and hence K) is accurate to
        about the square of the SDP's relative error in K_sdp.
    are_residual : float
        ||A^T P + P A - P B R^-1 B^T P + Q||_F / ||Q||_F, 1.
    solve_time_s : float
        Total Clarabel time, s.
    status : str
        Clarabel's status at the last pass.
    scaling : dict
        Passes and the condition number of the final coordinates.
    """

    P: np.ndarray
    K: np.ndarray
    K_sdp: np.ndarray
    are_residual: float
    solve_time_s: float
    status: str
    scaling: dict[str, Any]


def are_residual(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, P: np.ndarray
) -> float:
    """Relative Frobenius residual ||A'P + PA - PBR^-1B'P + Q||_F / ||Q||_F of the ARE at P."""
    Rm = np.atleast_2d(R)
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(Rm, B.T @ P) + Q
    return float(np.linalg.norm(res) / max(float(np.linalg.norm(Q)), 1e-300))


def _lqr_data(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A, B (n, m), symmetrised Q and R as float arrays; raise unless R > 0."""
    A = np.asarray(A, float)
    B = np.atleast_2d(np.asarray(B, float))
    if B.shape[0] != A.shape[0]:
        B = B.T
    Q = np.asarray(Q, float)
    Q = (Q + Q.T) / 2
    Rm = np.atleast_2d(np.asarray(R, float))
    if np.any(np.linalg.eigvalsh((Rm + Rm.T) / 2) <= 0):
        raise SynthesisError("LQR: R must be positive definite")
    return A, B, Q, Rm


def _lqr_coordinates(A: np.ndarray, B: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Diagonal state scaling x = T x~ from balancing [[A, B], [|Q|^(1/2), 0]]."""
    n, m = B.shape
    Mbal = np.zeros((n + m, n + m))
    Mbal[:n, :n] = A
    Mbal[:n, n:] = B
    Mbal[n:, :n] = np.sqrt(np.abs(Q)).max(axis=0)[None, :].repeat(m, axis=0)
    _, (sc, _) = scipy.linalg.matrix_balance(Mbal, permute=False, separate=True)
    return np.diag(np.asarray(sc[:n], float))


def _scaled_problem(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, Rm: np.ndarray, T: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """The problem in x = T x~, u = s_u u~, cost / c and time / f, all of order one.

    Returns T^-1, the scaled A, B, Q, R and s_u.
    """
    Ti = np.linalg.inv(T)
    At, Bt, Qt = Ti @ A @ T, Ti @ B, T.T @ Q @ T
    f = max(float(np.abs(At).max()), 1e-300)
    su = f / max(float(np.abs(Bt).max()), 1e-300)  # u = su u~
    Bt, Rt = Bt * su, Rm * su * su
    c = max(float(np.abs(Qt).max()), float(np.abs(Rt).max()), 1e-300)
    return Ti, At / f, Bt / f, Qt / c, Rt / c, su


def _lqr_sdp(
    A: np.ndarray, B: np.ndarray, Qh: np.ndarray, Rh: np.ndarray, cp: Any, time_limit_s: float
) -> tuple[np.ndarray, np.ndarray, str, float]:
    """Solve the H2-form SDP of :func:`lqr_lmi` given Q^(1/2), R^(1/2); return Y, W, status, s.

    Raises SynthesisError when Clarabel gives no solution.
    """
    n, m = B.shape
    Y = cp.Variable((n, n), symmetric=True)
    W = cp.Variable((m, n))
    Z = cp.Variable((m, m), symmetric=True)
    cons = [
        sym(A @ Y + Y @ A.T - B @ W - W.T @ B.T) << -np.eye(n),
        sym(cp.bmat([[Z, Rh @ W], [W.T @ Rh, Y]])) >> 0,
    ]
    prob = cp.Problem(cp.Minimize(cp.trace(Qh @ Y @ Qh) + cp.trace(Z)), cons)
    t0 = time.perf_counter()
    status = solve_sdp(prob, cp, time_limit_s)
    dt = time.perf_counter() - t0
    if status not in SOLVED or Y.value is None:
        raise SynthesisError(
            f"LQR SDP: Clarabel returned {status}; check that (A, B) is stabilizable and R > 0"
        )
    return (Y.value + Y.value.T) / 2, W.value, status, dt


def _cost_matrix(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, Rm: np.ndarray, K: np.ndarray
) -> np.ndarray:
    """P of (A - BK)^T P + P (A - BK) + Q + K^T R K = 0; raise when A - BK is not stable."""
    Acl = A - B @ K
    if not is_stable(Acl):
        raise SynthesisError("LQR SDP: the gain does not stabilize A - BK (solver inaccuracy)")
    P = scipy.linalg.solve_continuous_lyapunov(Acl.T, -(Q + K.T @ Rm @ K))
    return (P + P.T) / 2


def lqr_lmi(
    A: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray | float,
    time_limit_s: float = 30.0,
    passes: int = 2,
) -> LqrLmiResult:
    r"""Solve the LQR problem of the ARE A^T P + P A - P B R^-1 B^T P + Q = 0 as an SDP.

    The equivalent H2 form (the LQR gain is optimal for every initial state, so for the
    initial-state covariance I):

    .. math::

        \min_{Y, W, Z}\ \mathrm{tr}(Q^{1/2} Y Q^{1/2}) + \mathrm{tr} Z \quad \text{s.t.}\quad
        AY + YA^T - BW - W^TB^T + I \preceq 0,\quad
        \begin{bmatrix} Z & R^{1/2} W \\ W^T R^{1/2} & Y \end{bmatrix} \succeq 0,

    with K_sdp = W Y^-1; its value is tr P. Unlike "maximise tr P subject to
    [[A^T P + P A + Q, P B], [B^T P, R]] >= 0", whose optimum makes that matrix rank-deficient
    by n, this form has a strictly feasible optimum. Scaling: x = T x~ (T diagonal from
    balancing, then at later passes T whitening the previous Y), u = s_u u~ with B~ of the size
    of A~, cost divided by c, time by f; all exact. P is then the cost matrix of K_sdp (the
    Lyapunov solution of the closed loop) and K = R^-1 B^T P.

    Parameters
    ----------
    A : ndarray, (n, n)
    B : ndarray, (n, m)
    Q : ndarray, (n, n)
        State weight, symmetric >= 0.
    R : ndarray (m, m) or float
        Input weight, > 0.
    time_limit_s : float
        Clarabel's time limit per SDP, s.
    passes : int
        SDP passes, re-whitening the coordinates with each solution's Y (>= 1).

    Returns
    -------
    LqrLmiResult

    Raises
    ------
    SynthesisError
        When R is not positive definite, or the SDP is infeasible or the solver fails.
    """
    cp = load_cvxpy()
    A, B, Q, Rm = _lqr_data(A, B, Q, R)
    n, m = B.shape
    T = _lqr_coordinates(A, B, Q)
    t_total = 0.0
    status = "not_run"
    K = np.zeros((m, n))
    for _ in range(max(passes, 1)):
        Ti, As, Bs, Qs, Rs, su = _scaled_problem(A, B, Q, Rm, T)
        Yv, Wv, status, dt = _lqr_sdp(As, Bs, psd_sqrt(Qs), psd_sqrt(Rs), cp, time_limit_s)
        t_total += dt
        Kt = np.linalg.solve(Yv, Wv.T).T  # u~ = -Kt x~ (time scaling leaves K alone)
        K = su * Kt @ Ti
        T = T @ whiten(Yv)
    P = _cost_matrix(A, B, Q, Rm, K)
    return LqrLmiResult(
        P=P,
        K=np.linalg.solve(Rm, B.T @ P),
        K_sdp=K,
        are_residual=are_residual(A, B, Q, Rm, P),
        solve_time_s=t_total,
        status=status,
        scaling={"passes": passes, "coordinates_cond": float(np.linalg.cond(T))},
    )
