"""The disturbance-feedforward LMI route (FI LMIs, observer realisation); builds no HinfResult.

Owns the applicability test, the full-information SDP and its re-whitened passes, their
independent check, the back-off and the observer-based controller. Must not call SLICOT, undo
the frequency scaling or build the result (that is :func:`lct_opt.synth.lmi.solve_lmi`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg

from lct_opt.io.errors import SynthesisError
from lct_opt.synth._sdp import SOLVED, solve_sdp, sym, whiten
from lct_opt.synth.analysis import hinf_norm, is_stable, lft
from lct_opt.synth.lmi_options import LmiOptions, ScaledController


def df_applicable(b: dict[str, np.ndarray], margin: float = 0.0) -> bool:
    """True when D21 is square and invertible and A - B1 D21^-1 C2 is stable."""
    D21 = b["D21"]
    if D21.shape[0] != D21.shape[1]:
        return False
    s = np.linalg.svd(D21, compute_uv=False)
    if s.size == 0 or s[-1] <= 1e-12 * s[0]:
        return False
    Ao = b["A"] - b["B1"] @ np.linalg.solve(D21, b["C2"])
    return is_stable(Ao, margin)


# --------------------------------------------------------------------------- the SDP


def _fi_lmi(
    A: np.ndarray,
    B1: np.ndarray,
    B2: np.ndarray,
    C1: np.ndarray,
    D11: np.ndarray,
    D12: np.ndarray,
    opts: LmiOptions,
    cp: Any,
    bound: float,
    gamma_fixed: float | None = None,
) -> dict[str, Any]:
    r"""Full-information H-inf LMI, u = F x + L w with F = W Y^{-1}.

    .. math::

        \begin{bmatrix} AY + YA^T + B_2 W + W^T B_2^T & B_1 + B_2 L & (C_1 Y + D_{12} W)^T \\
        \star & -\gamma I & (D_{11} + D_{12} L)^T \\ \star & \star & -\gamma I \end{bmatrix}
        \prec 0, \quad \epsilon I \preceq Y \preceq t I,\ t \le \kappa
    """
    n, nw, nu, nz = A.shape[0], B1.shape[1], B2.shape[1], C1.shape[0]
    Y = cp.Variable((n, n), symmetric=True)
    W = cp.Variable((nu, n))
    L = cp.Variable((nu, nw))
    t = cp.Variable()
    g: Any = cp.Variable() if gamma_fixed is None else gamma_fixed  # a cvxpy variable, or the level
    M = cp.bmat(
        [
            [A @ Y + Y @ A.T + B2 @ W + W.T @ B2.T, B1 + B2 @ L, (C1 @ Y + D12 @ W).T],
            [(B1 + B2 @ L).T, -g * np.eye(nw), (D11 + D12 @ L).T],
            [C1 @ Y + D12 @ W, D11 + D12 @ L, -g * np.eye(nz)],
        ]
    )
    cons = [
        sym(M) << -opts.strictness * np.eye(n + nw + nz),
        Y >> opts.strictness * np.eye(n),
        Y << t * np.eye(n),
        t <= bound,
    ]
    if gamma_fixed is None and opts.gamma_max is not None:
        cons.append(g <= opts.gamma_max)
    # at a backed-off gamma: the best-conditioned Lyapunov matrix (smallest bound)
    obj = cp.Minimize(g) if gamma_fixed is None else cp.Minimize(t)
    prob = cp.Problem(obj, cons)
    status = solve_sdp(prob, cp, opts.time_limit_s)
    if status not in SOLVED or Y.value is None:
        return {"status": status}
    Yv = (Y.value + Y.value.T) / 2
    F = np.linalg.solve(Yv, W.value.T).T
    return {
        "status": status,
        "gamma": float(g.value if gamma_fixed is None else g),
        "Y": Yv,
        "F": F,
        "L": np.atleast_2d(L.value),
        "t": float(t.value),
    }


def _fi_lmi_in(
    b: dict[str, np.ndarray],
    T: np.ndarray,
    Ti: np.ndarray,
    opts: LmiOptions,
    cp: Any,
    bound: float,
    gamma_fixed: float | None = None,
) -> dict[str, Any]:
    """:func:`_fi_lmi` of the plant ``b`` in the state coordinates x = T x~ (Ti = T^-1)."""
    return _fi_lmi(
        Ti @ b["A"] @ T,
        Ti @ b["B1"],
        Ti @ b["B2"],
        b["C1"] @ T,
        b["D11"],
        b["D12"],
        opts,
        cp,
        bound,
        gamma_fixed=gamma_fixed,
    )


# --------------------------------------------------------------------------- the loops


def _df_controller(b: dict[str, np.ndarray], F: np.ndarray, L: np.ndarray) -> tuple:
    """Observer-based output feedback that reproduces u = F x + L w exactly (DF structure)."""
    A, B1, B2, C2, D21 = b["A"], b["B1"], b["B2"], b["C2"], b["D21"]
    Di = np.linalg.inv(D21)
    G = (B1 + B2 @ L) @ Di
    Ak = A + B2 @ F - G @ C2
    Bk = G
    Ck = F - L @ Di @ C2
    Dk = L @ Di
    return Ak, Bk, Ck, Dk


def _fi_norm(b: dict[str, np.ndarray], F: np.ndarray, L: np.ndarray) -> float:
    """Norm of the full-information loop u = F x + L w (inf when unstable)."""
    A, B1, B2, C1, D11, D12 = b["A"], b["B1"], b["B2"], b["C1"], b["D11"], b["D12"]
    Acl = A + B2 @ F
    if not is_stable(Acl):
        return math.inf
    return hinf_norm(Acl, B1 + B2 @ L, C1 + D12 @ F, D11 + D12 @ L, rtol=1e-6).value


def _of_norm(b: dict[str, np.ndarray], F: np.ndarray, L: np.ndarray, alpha: float = 1.0) -> float:
    """Norm of the observer-based output-feedback loop built from (F, L) (inf if unstable).

    ``b`` is frequency-scaled by ``alpha``; the loop is evaluated unscaled, as returned.
    """
    Ak, Bk, Ck, Dk = _df_controller(b, F, L)
    b = dict(b)
    for key in ("A", "B1", "B2"):
        b[key] = b[key] * alpha
    Ak, Bk = Ak * alpha, Bk * alpha
    nw = b["B1"].shape[1]
    nz = b["C1"].shape[0]
    B = np.hstack([b["B1"], b["B2"]])
    C = np.vstack([b["C1"], b["C2"]])
    D = np.block([[b["D11"], b["D12"]], [b["D21"], b["D22"]]])
    cl = lft(b["A"], B, C, D, Ak, Bk, Ck, Dk, B.shape[1] - nw, C.shape[0] - nz)
    if not is_stable(cl.A):
        return math.inf
    return hinf_norm(cl.A, cl.B, cl.C, cl.D, rtol=1e-6).value


# --------------------------------------------------------------------------- coordinates


def _lqr_start(A: np.ndarray, B2: np.ndarray, C1: np.ndarray, D12: np.ndarray) -> np.ndarray:
    """A stabilizing state feedback from an LQR on (A, B2, C1, D12), for initial coordinates."""
    n = A.shape[0]
    Q = C1.T @ C1
    Q = Q + 1e-9 * max(1.0, float(np.abs(Q).max())) * np.eye(n)
    R = D12.T @ D12
    R = R + 1e-12 * max(1.0, float(np.abs(R).max())) * np.eye(R.shape[0])
    X = scipy.linalg.solve_continuous_are(A, B2, Q, R, s=C1.T @ D12)
    return -np.linalg.solve(R, B2.T @ X + D12.T @ C1)


def _brl_lyap(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, g: float) -> np.ndarray:
    """Stabilizing solution P of the bounded-real Riccati equation at level g (by Schur)."""
    m, p = B.shape[1], C.shape[0]
    Ri = np.linalg.inv(g * g * np.eye(m) - D.T @ D)
    Ah = A + B @ Ri @ D.T @ C
    H = np.block([[Ah, B @ Ri @ B.T], [-C.T @ (np.eye(p) + D @ Ri @ D.T) @ C, -Ah.T]])
    T, Z, k = scipy.linalg.schur(H, output="real", sort="lhp")
    n = A.shape[0]
    P = np.linalg.solve(Z[:n, :n].T, Z[n:, :n].T).T
    return (P + P.T) / 2


def _initial_coordinates(b: dict[str, np.ndarray], notes: list[str]) -> np.ndarray:
    """T of x = T x~ whitening the bounded-real Lyapunov matrix of an LQR loop (else I)."""
    A, B1, B2, C1 = b["A"], b["B1"], b["B2"], b["C1"]
    D11, D12 = b["D11"], b["D12"]
    F0 = _lqr_start(A, B2, C1, D12)
    g0 = _fi_norm(b, F0, np.zeros((B2.shape[1], B1.shape[1])))
    if not math.isfinite(g0):
        notes.append("LQR start not stabilizing; identity initial coordinates")
        return np.eye(A.shape[0])
    P = _brl_lyap(A + B2 @ F0, B1, C1 + D12 @ F0, D11, 1.5 * g0)
    wp, Up = np.linalg.eigh(P)
    wp = np.maximum(wp, wp.max() * 1e-8)
    return whiten(1.5 * g0 * (Up / wp[None, :]) @ Up.T)


# --------------------------------------------------------------------------- the passes


def _pass_candidate(
    b: dict[str, np.ndarray],
    s: dict[str, Any],
    T: np.ndarray,
    Ti: np.ndarray,
    it: int,
    bound: float,
    alpha: float,
    tol: float,
) -> dict[str, Any]:
    """The candidate of one pass, in the plant's coordinates, with its recomputed norms.

    The output-feedback norm is computed only for a candidate whose full-information norm is
    within ``tol`` of its gamma (inf otherwise).
    """
    F = s["F"] @ Ti
    g = s["gamma"]
    nfi = _fi_norm(b, F, s["L"])
    nof = _of_norm(b, F, s["L"], alpha) if nfi <= g * tol else math.inf
    return {
        "gamma": g,
        "F": F,
        "L": s["L"],
        "T": T,
        "Y": s["Y"],
        "pass": it,
        "status": s["status"],
        "bound": bound,
        "fi_norm": nfi,
        "of_norm": nof,
        "coordinates_cond": float(np.linalg.cond(T)),
    }


def _rescale_passes(
    b: dict[str, np.ndarray],
    T: np.ndarray,
    opts: LmiOptions,
    cp: Any,
    notes: list[str],
    alpha: float,
) -> tuple[dict[str, Any] | None, dict[str, Any] | None, list[dict[str, float]]]:
    """Solve the FI SDP, re-whitening x with each pass's Y and growing the bound.

    Returns the best FI-verified and the best OF-verified candidates (None when there is none)
    and a summary of every solved pass. Stops at ``rescale_iterations``, at the first failed
    solve (after one retry with a smaller first bound), or when gamma stalls twice.
    """
    best_fi: dict[str, Any] | None = None
    best_of: dict[str, Any] | None = None
    passes: list[dict[str, float]] = []
    bound = opts.bound
    stalls = 0
    tol = 1 + opts.verify_rtol
    for it in range(opts.rescale_iterations):
        Ti = np.linalg.inv(T)
        s = _fi_lmi_in(b, T, Ti, opts, cp, bound)
        if "gamma" not in s:
            notes.append(f"rescale pass {it} (bound {bound:g}): Clarabel status {s['status']}")
            if best_fi is None and it == 0 and bound > 10.0:
                bound = max(bound / 10.0, 10.0)
                continue
            break
        cand = _pass_candidate(b, s, T, Ti, it, bound, alpha, tol)
        passes.append({key: cand[key] for key in ("gamma", "fi_norm", "of_norm", "bound")})
        g = cand["gamma"]
        fi_verified = cand["fi_norm"] <= g * tol
        prev = math.inf if best_fi is None else best_fi["gamma"]
        if fi_verified and g < prev:
            best_fi = cand
        if cand["of_norm"] <= g * tol and (best_of is None or g < best_of["gamma"]):
            best_of = cand
        if fi_verified:
            stalls = stalls + 1 if prev - g <= opts.rescale_rtol * g else 0
            if stalls >= 2:
                break
        T = T @ whiten(s["Y"])
        bound = min(bound * opts.bound_growth, opts.bound_max)
    return best_fi, best_of, passes


def _no_fi_solution(opts: LmiOptions, passes: list[dict[str, float]]) -> SynthesisError:
    """The error when no pass gave an FI-verified candidate, naming why."""
    if opts.gamma_max is not None and passes == []:
        return SynthesisError(
            f"LMI (df): the full-information LMIs are infeasible with gamma <= gamma_max = "
            f"{opts.gamma_max:g}: no stabilizing controller meets the weights at that level. "
            f"Relax the weights or raise gamma_max"
        )
    return SynthesisError(
        "LMI (df): no full-information LMI solution passed the independent check; the SDP "
        "is too badly conditioned. Try another frequency_scale or state_scaling"
    )


def _chosen(
    best_fi: dict[str, Any], best_of: dict[str, Any] | None, passes: list[dict[str, float]]
) -> dict[str, Any]:
    """The OF-verified candidate if any, else the FI-verified one, with its conditioning."""
    best = dict(best_of if best_of is not None else best_fi)
    best["verified"] = best_of is not None
    best["gamma_fi_opt"] = best_fi["gamma"]
    best["passes"] = passes
    best["conditioning"] = {
        "lmi_Y_cond": float(np.linalg.cond(best["Y"])),
        "lmi_Y_max": float(np.linalg.eigvalsh(best["Y"])[-1]),
        "lmi_coordinates_cond": best["coordinates_cond"],
        "lmi_gain_max": float(np.abs(best["F"]).max()),
    }
    return best


def _back_off(
    b: dict[str, np.ndarray],
    best: dict[str, Any],
    opts: LmiOptions,
    cp: Any,
    notes: list[str],
    alpha: float,
) -> None:
    """Re-solve at gamma = backoff * gamma in the candidate's coordinates; keep it if verified.

    On success ``best`` gains ``gamma_final`` and the new ``F``, ``L``; otherwise a note says
    the optimum was kept.
    """
    Tb = best["T"]
    Ti = np.linalg.inv(Tb)
    gb = opts.backoff * best["gamma"]
    s = _fi_lmi_in(b, Tb, Ti, opts, cp, best["bound"], gamma_fixed=gb)
    if "gamma" not in s:
        notes.append(f"back-off re-solve failed ({s['status']}); kept the optimum")
        return
    F = s["F"] @ Ti
    if _of_norm(b, F, s["L"], alpha) <= gb * (1 + opts.verify_rtol):
        best.update(gamma_final=gb, F=F, L=s["L"])
    else:
        notes.append("back-off re-solve not confirmed; kept the optimum")


def _df_route(
    b: dict[str, np.ndarray], opts: LmiOptions, cp: Any, notes: list[str], alpha: float = 1.0
) -> dict[str, Any]:
    """Full-information LMI passes with re-whitened coordinates; returns the best candidate.

    A candidate is *FI-verified* when the recomputed full-information loop norm is within
    verify_rtol of its gamma, and *OF-verified* when the observer-based output feedback built
    from it also is. The best OF-verified candidate is returned (``verified = True``); if there
    is none, the best FI-verified one (``verified = False``).
    """
    T = _initial_coordinates(b, notes)
    best_fi, best_of, passes = _rescale_passes(b, T, opts, cp, notes, alpha)
    if best_fi is None:
        raise _no_fi_solution(opts, passes)
    best = _chosen(best_fi, best_of, passes)
    if opts.backoff > 1.0 and best["verified"]:
        _back_off(b, best, opts, cp, notes, alpha)
    return best


# --------------------------------------------------------------------------- the route


def solve_df(
    b: dict[str, np.ndarray], opts: LmiOptions, cp: Any, notes: list[str], alpha: float
) -> ScaledController:
    """The disturbance-feedforward route on the frequency-scaled blocks ``b``.

    Parameters
    ----------
    b : dict of ndarray
        Blocks of the generalized plant with A, B1, B2 divided by ``alpha``.
    opts : LmiOptions
    cp : module
        cvxpy.
    notes : list of str
        Appended with what the route did (failed passes, back-off, the chosen candidate).
    alpha : float
        The frequency scale, rad/s; the candidates are checked unscaled.

    Returns
    -------
    ScaledController
        ``gamma_opt`` is the certified full-information optimum.

    Raises
    ------
    SynthesisError
        When no candidate is FI-verified, or none is OF-verified and ``require_verified``.
    """
    best = _df_route(b, opts, cp, notes, alpha)
    if not best["verified"]:
        msg = (
            f"LMI (df): the full-information optimum gamma = {best['gamma_fi_opt']:.6g} "
            f"is certified (recomputed FI norm {best['fi_norm']:.6g}), but no observer-"
            f"based output-feedback realisation passed the independent check (best "
            f"recomputed closed-loop norm {best['of_norm']:.6g}): its exact cancellation "
            f"of the slow modes of A - B1 D21^-1 C2 (here the shifted integrator) is "
            f"destroyed by rounding at these controller gains"
        )
        if opts.require_verified:
            raise SynthesisError(
                msg + ". Use the riccati route, a larger integrator "
                "shift or a larger W2, or require_verified = False"
            )
        notes.append(msg)
    Ak, Bk, Ck, Dk = _df_controller(b, best["F"], best["L"])
    notes.append(
        f"df route: candidate from rescale pass {best['pass']} ({best['status']}),"
        f" output-feedback verified = {best['verified']}"
    )
    return ScaledController(
        Ak,
        Bk,
        Ck,
        Dk,
        gamma=best.get("gamma_final", best["gamma"]),
        gamma_opt=best["gamma_fi_opt"],
        conditioning={**best["conditioning"], "lmi_passes": float(len(best["passes"]))},
    )
