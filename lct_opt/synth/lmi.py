"""The LMI route: bounded-real-lemma H-inf synthesis and LQR as SDPs, with cvxpy + Clarabel.

Owns the semidefinite programmes, their scaling and the controller reconstruction. Must not
call SLICOT; the figures of merit come from :mod:`lct_opt.synth.result`.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.linalg

from lct_opt.io.errors import ConfigError, SynthesisError
from lct_opt.synth.analysis import hinf_norm, is_stable, lft
from lct_opt.synth.plant import GeneralizedPlant, check_assumptions
from lct_opt.synth.result import HinfResult, make_result

STRUCTURES = ("auto", "general", "df")


def _cvxpy() -> Any:
    try:
        import cvxpy as cp
    except ImportError as exc:  # pragma: no cover - cvxpy is a dependency
        raise SynthesisError(
            "the LMI route needs cvxpy and clarabel: pip install cvxpy clarabel"
        ) from exc
    if "CLARABEL" not in cp.installed_solvers():  # pragma: no cover
        raise SynthesisError("the LMI route needs the Clarabel solver: pip install clarabel")
    return cp


@dataclass(frozen=True)
class LmiOptions:
    """Options of the LMI route.

    Attributes
    ----------
    structure : str
        ``"general"``: the full-order output-feedback LMI in Scherer's change of variables
        (X, Y, A^, B^, C^, D^); ``"df"``: the disturbance-feedforward reduction (valid when D21
        is square and invertible and A - B1 D21^-1 C2 is stable: the output-feedback optimum
        equals the full-information one, solved as a one-Lyapunov-matrix LMI and realised with
        an observer of w); ``"auto"`` picks ``"df"`` when valid, else ``"general"``.
    frequency_scale : float or None
        alpha of the exact frequency scaling s -> alpha s (norms are invariant), rad/s; None
        picks the largest |eigenvalue| of A, which keeps the SDP data of order one.
    bound : float
        Bound kappa on the Lyapunov variables in the current coordinates (Y <= kappa I) at the
        first pass, 1. Small bounds keep the first SDP well-posed.
    bound_max : float
        Largest bound; the ``df`` route multiplies the bound by ``bound_growth`` each pass up to
        this, 1.
    bound_growth : float
        Growth of the bound per pass, 1.
    rescale_iterations : int
        Coordinate re-balancing passes of the ``df`` route: after each solve the state is
        whitened with the Lyapunov matrix found, and the SDP is solved again.
    rescale_rtol : float
        Stop re-balancing when gamma improves by less than this (relative).
    coupling_margin : float
        ``general`` route: [[Y, I], [I, X]] >= margin I, which keeps I - XY well away from
        singular for the controller reconstruction, 1.
    strictness : float
        Margin eps of the strict LMIs (M <= -eps I), 1.
    backoff : float
        Final gamma = backoff * gamma_opt; the SDP is re-solved at that fixed gamma for the
        best-conditioned Lyapunov matrix (smallest bound), 1 to skip.
    verify_rtol : float
        A controller is accepted when its recomputed closed-loop norm <= gamma (1 + rtol).
    time_limit_s : float
        Clarabel's time limit per SDP, s.
    gamma_max : float or None
        Largest acceptable gamma, 1: the SDP is constrained to gamma <= gamma_max and an
        infeasible SDP raises SynthesisError naming it. None: no bound.
    require_verified : bool
        Raise SynthesisError when no controller passes the independent check; with False the
        best candidate certified at the full-information level is returned, with a note and
        its honest recomputed norm.
    """

    structure: str = "auto"
    frequency_scale: float | None = None
    bound: float = 1e3
    bound_max: float = 1e6
    bound_growth: float = 10.0
    rescale_iterations: int = 10
    rescale_rtol: float = 1e-4
    coupling_margin: float = 1e-6
    strictness: float = 1e-9
    backoff: float = 1.0
    verify_rtol: float = 1e-3
    time_limit_s: float = 30.0
    gamma_max: float | None = None
    require_verified: bool = True

    def __post_init__(self) -> None:
        if self.structure not in STRUCTURES:
            raise ConfigError(
                None,
                "structure",
                f"unknown {self.structure!r}",
                f"use one of {', '.join(STRUCTURES)}",
            )
        if self.frequency_scale is not None and not self.frequency_scale > 0:
            raise ConfigError(None, "frequency_scale", "must be > 0 or None", "give rad/s")
        if not (
            1 < self.bound <= self.bound_max
            and self.bound_growth >= 1
            and self.strictness > 0
            and self.coupling_margin >= 0
        ):
            raise ConfigError(
                None,
                "bound/strictness",
                "need 1 < bound <= bound_max, bound_growth >= 1, strictness > 0",
                "use bound = 1e3, bound_max = 1e6, strictness = 1e-9",
            )
        if self.backoff < 1 or self.verify_rtol < 0 or self.rescale_iterations < 1:
            raise ConfigError(
                None,
                "backoff",
                "need backoff >= 1, verify_rtol >= 0, rescale_iterations >= 1",
                "use the defaults",
            )
        if not self.time_limit_s > 0:
            raise ConfigError(None, "time_limit_s", "must be > 0", "give seconds")


def _solve(problem: Any, cp: Any, time_limit_s: float) -> str:
    """Solve with Clarabel; return the status (never raises on solver failure).

    cvxpy's "solution may be inaccurate" warning is silenced: every candidate is checked
    independently afterwards, and the status is kept in the result.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            problem.solve(solver=cp.CLARABEL, time_limit=time_limit_s, max_iter=400)
        except cp.error.SolverError:
            return "solver_error"
    return str(problem.status)


def _sym(M: Any) -> Any:
    return (M + M.T) / 2


def _whiten(Y: np.ndarray, floor: float = 1e-12) -> np.ndarray:
    """T with T T^T = Y (eigenvalues floored at floor * max)."""
    w, U = np.linalg.eigh((Y + Y.T) / 2)
    w = np.maximum(w, w.max() * floor)
    return U * np.sqrt(w)[None, :]


# --------------------------------------------------------------------------- general route


def _scherer(
    b: dict[str, np.ndarray], opts: LmiOptions, cp: Any, gamma_fixed: float | None = None
) -> dict[str, Any]:
    r"""Full-order output-feedback H-inf LMI (Scherer, Gahinet & Chilali 1997, D22 = 0).

    .. math::

        \begin{bmatrix}
        AY + YA^T + B_2\hat C + (\cdot)^T & \star & \star & \star \\
        \hat A + (A + B_2 \hat D C_2)^T & XA + A^TX + \hat B C_2 + (\cdot)^T & \star & \star \\
        (B_1 + B_2 \hat D D_{21})^T & (X B_1 + \hat B D_{21})^T & -\gamma I & \star \\
        C_1 Y + D_{12}\hat C & C_1 + D_{12}\hat D C_2 & D_{11} + D_{12}\hat D D_{21} & -\gamma I
        \end{bmatrix} \prec 0, \quad
        \begin{bmatrix} Y & I \\ I & X \end{bmatrix} \succ 0
    """
    A, B1, B2, C1, C2 = b["A"], b["B1"], b["B2"], b["C1"], b["C2"]
    D11, D12, D21 = b["D11"], b["D12"], b["D21"]
    n, nw, nu = A.shape[0], B1.shape[1], B2.shape[1]
    nz, ny = C1.shape[0], C2.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, n), symmetric=True)
    Ah = cp.Variable((n, n))
    Bh = cp.Variable((n, ny))
    Ch = cp.Variable((nu, n))
    Dh = cp.Variable((nu, ny))
    g = cp.Variable() if gamma_fixed is None else gamma_fixed
    t = cp.Variable()
    eye = np.eye(n)
    M = cp.bmat(
        [
            [
                A @ Y + Y @ A.T + B2 @ Ch + Ch.T @ B2.T,
                (Ah + (A + B2 @ Dh @ C2).T).T,
                B1 + B2 @ Dh @ D21,
                (C1 @ Y + D12 @ Ch).T,
            ],
            [
                Ah + (A + B2 @ Dh @ C2).T,
                X @ A + A.T @ X + Bh @ C2 + C2.T @ Bh.T,
                X @ B1 + Bh @ D21,
                (C1 + D12 @ Dh @ C2).T,
            ],
            [
                (B1 + B2 @ Dh @ D21).T,
                (X @ B1 + Bh @ D21).T,
                -g * np.eye(nw),
                (D11 + D12 @ Dh @ D21).T,
            ],
            [C1 @ Y + D12 @ Ch, C1 + D12 @ Dh @ C2, D11 + D12 @ Dh @ D21, -g * np.eye(nz)],
        ]
    )
    N = cp.bmat([[Y, eye], [eye, X]])
    k = 2 * n + nw + nz
    cons = [
        _sym(M) << -opts.strictness * np.eye(k),
        _sym(N) >> opts.coupling_margin * np.eye(2 * n),
        X << t * eye,
        Y << t * eye,
        t <= opts.bound,
    ]
    if gamma_fixed is None and opts.gamma_max is not None:
        cons.append(g <= opts.gamma_max)
    obj = cp.Minimize(g) if gamma_fixed is None else cp.Minimize(t)
    prob = cp.Problem(obj, cons)
    status = _solve(prob, cp, opts.time_limit_s)
    if status not in ("optimal", "optimal_inaccurate") or X.value is None:
        return {"status": status}
    Xv, Yv = X.value, Y.value
    Xv, Yv = (Xv + Xv.T) / 2, (Yv + Yv.T) / 2
    return {
        "status": status,
        "gamma": float(g.value if gamma_fixed is None else g),
        "X": Xv,
        "Y": Yv,
        "Ah": Ah.value,
        "Bh": Bh.value,
        "Ch": Ch.value,
        "Dh": Dh.value,
    }


def _reconstruct(b: dict[str, np.ndarray], s: dict[str, Any]) -> tuple[np.ndarray, ...]:
    """Controller from the change of variables, with N M^T = I - XY factored by an SVD."""
    A, B2, C2 = b["A"], b["B2"], b["C2"]
    X, Y = s["X"], s["Y"]
    n = A.shape[0]
    U, sv, Vt = np.linalg.svd(np.eye(n) - X @ Y)
    if sv[-1] <= 1e-14 * max(sv[0], 1.0):
        raise SynthesisError(
            "LMI controller reconstruction: I - XY is singular; raise "
            "coupling_margin or the back-off"
        )
    Nm = U * np.sqrt(sv)[None, :]
    Mt = np.sqrt(sv)[:, None] * Vt  # M^T
    Dk = s["Dh"]
    Ck = np.linalg.solve(Mt.T, (s["Ch"] - Dk @ C2 @ Y).T).T
    Bk = np.linalg.solve(Nm, s["Bh"] - X @ B2 @ Dk)
    inner = s["Ah"] - X @ (A + B2 @ Dk @ C2) @ Y - Nm @ Bk @ C2 @ Y - X @ B2 @ Ck @ Mt
    Ak = np.linalg.solve(Mt.T, np.linalg.solve(Nm, inner).T).T
    return Ak, Bk, Ck, Dk


# --------------------------------------------------------------------------- DF route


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
    g = cp.Variable() if gamma_fixed is None else gamma_fixed
    M = cp.bmat(
        [
            [A @ Y + Y @ A.T + B2 @ W + W.T @ B2.T, B1 + B2 @ L, (C1 @ Y + D12 @ W).T],
            [(B1 + B2 @ L).T, -g * np.eye(nw), (D11 + D12 @ L).T],
            [C1 @ Y + D12 @ W, D11 + D12 @ L, -g * np.eye(nz)],
        ]
    )
    cons = [
        _sym(M) << -opts.strictness * np.eye(n + nw + nz),
        Y >> opts.strictness * np.eye(n),
        Y << t * np.eye(n),
        t <= bound,
    ]
    if gamma_fixed is None and opts.gamma_max is not None:
        cons.append(g <= opts.gamma_max)
    # at a backed-off gamma: the best-conditioned Lyapunov matrix (smallest bound)
    obj = cp.Minimize(g) if gamma_fixed is None else cp.Minimize(t)
    prob = cp.Problem(obj, cons)
    status = _solve(prob, cp, opts.time_limit_s)
    if status not in ("optimal", "optimal_inaccurate") or Y.value is None:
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


def _df_route(
    b: dict[str, np.ndarray], opts: LmiOptions, cp: Any, notes: list[str], alpha: float = 1.0
) -> dict[str, Any]:
    """Full-information LMI passes with re-whitened coordinates; returns the best candidate.

    A candidate is *FI-verified* when the recomputed full-information loop norm is within
    verify_rtol of its gamma, and *OF-verified* when the observer-based output feedback built
    from it also is. The best OF-verified candidate is returned (``verified = True``); if there
    is none, the best FI-verified one (``verified = False``).
    """
    A, B1, B2, C1 = b["A"], b["B1"], b["B2"], b["C1"]
    D11, D12 = b["D11"], b["D12"]
    n = A.shape[0]
    # Initial coordinates: whiten the bounded-real Lyapunov matrix of an LQR loop.
    F0 = _lqr_start(A, B2, C1, D12)
    g0 = _fi_norm(b, F0, np.zeros((B2.shape[1], B1.shape[1])))
    if not math.isfinite(g0):
        T = np.eye(n)
        notes.append("LQR start not stabilizing; identity initial coordinates")
    else:
        P = _brl_lyap(A + B2 @ F0, B1, C1 + D12 @ F0, D11, 1.5 * g0)
        wp, Up = np.linalg.eigh(P)
        wp = np.maximum(wp, wp.max() * 1e-8)
        T = _whiten(1.5 * g0 * (Up / wp[None, :]) @ Up.T)
    best_fi: dict[str, Any] | None = None
    best_of: dict[str, Any] | None = None
    passes: list[dict[str, float]] = []
    bound = opts.bound
    stalls = 0
    tol = 1 + opts.verify_rtol
    for it in range(opts.rescale_iterations):
        Ti = np.linalg.inv(T)
        s = _fi_lmi(Ti @ A @ T, Ti @ B1, Ti @ B2, C1 @ T, D11, D12, opts, cp, bound)
        if "gamma" not in s:
            notes.append(f"rescale pass {it} (bound {bound:g}): Clarabel status {s['status']}")
            if best_fi is None and it == 0 and bound > 10.0:
                bound = max(bound / 10.0, 10.0)
                continue
            break
        F = s["F"] @ Ti
        g = s["gamma"]
        nfi = _fi_norm(b, F, s["L"])
        nof = _of_norm(b, F, s["L"], alpha) if nfi <= g * tol else math.inf
        passes.append({"gamma": g, "fi_norm": nfi, "of_norm": nof, "bound": bound})
        cand = {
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
        prev = math.inf if best_fi is None else best_fi["gamma"]
        if nfi <= g * tol and g < prev:
            best_fi = cand
        if nof <= g * tol and (best_of is None or g < best_of["gamma"]):
            best_of = cand
        if nfi <= g * tol:
            stalls = stalls + 1 if prev - g <= opts.rescale_rtol * g else 0
            if stalls >= 2:
                break
        T = T @ _whiten(s["Y"])
        bound = min(bound * opts.bound_growth, opts.bound_max)
    if best_fi is None:
        if opts.gamma_max is not None and passes == []:
            raise SynthesisError(
                f"LMI (df): the full-information LMIs are infeasible with gamma <= gamma_max = "
                f"{opts.gamma_max:g}: no stabilizing controller meets the weights at that level. "
                f"Relax the weights or raise gamma_max"
            )
        raise SynthesisError(
            "LMI (df): no full-information LMI solution passed the independent check; the SDP "
            "is too badly conditioned. Try another frequency_scale or state_scaling"
        )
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
    if opts.backoff > 1.0 and best["verified"]:
        Tb = best["T"]
        Ti = np.linalg.inv(Tb)
        gb = opts.backoff * best["gamma"]
        s = _fi_lmi(
            Ti @ A @ Tb,
            Ti @ B1,
            Ti @ B2,
            C1 @ Tb,
            D11,
            D12,
            opts,
            cp,
            best["bound"],
            gamma_fixed=gb,
        )
        if "gamma" in s:
            F = s["F"] @ Ti
            if _of_norm(b, F, s["L"], alpha) <= gb * tol:
                best.update(gamma_final=gb, F=F, L=s["L"])
            else:
                notes.append("back-off re-solve not confirmed; kept the optimum")
        else:
            notes.append(f"back-off re-solve failed ({s['status']}); kept the optimum")
    return best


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


# --------------------------------------------------------------------------- public


def solve_lmi(gp: GeneralizedPlant, options: LmiOptions | None = None) -> HinfResult:
    """H-inf synthesis by LMIs (cvxpy + Clarabel), minimising gamma.

    The plant is frequency-scaled (s -> alpha s) and, on the ``df`` route, re-expressed in
    coordinates that whiten the Lyapunov matrix of the previous pass; both are exact and undone
    in the controller. Each candidate controller is checked independently.

    Parameters
    ----------
    gp : GeneralizedPlant
    options : LmiOptions, optional

    Returns
    -------
    HinfResult
        ``method`` is ``"lmi-general"`` or ``"lmi-df"``; ``gamma_opt`` the SDP's minimum,
        ``gamma`` the level of the returned controller (after any back-off).

    Raises
    ------
    SynthesisError
        Naming the failed condition.
    """
    opts = LmiOptions() if options is None else options
    cp = _cvxpy()
    check_assumptions(gp)
    b0 = gp.blocks()
    ev = np.abs(np.linalg.eigvals(gp.A))
    if opts.frequency_scale is not None:
        alpha = float(opts.frequency_scale)
    else:
        alpha = float(max(ev.max(), 1e-12)) if ev.size else 1.0
    b = dict(b0)
    b["A"] = b0["A"] / alpha
    b["B1"] = b0["B1"] / alpha
    b["B2"] = b0["B2"] / alpha
    structure = opts.structure
    if structure == "auto":
        structure = "df" if df_applicable(b0) else "general"
    elif structure == "df" and not df_applicable(b0):
        raise SynthesisError(
            "LMI structure 'df' needs D21 square and invertible and "
            "A - B1 D21^-1 C2 stable; use structure = 'general'"
        )
    notes: list[str] = []
    t0 = time.perf_counter()
    cond: dict[str, float] = {"frequency_scale": alpha}
    if structure == "df":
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
        gamma_opt = best["gamma_fi_opt"]
        gamma = best.get("gamma_final", best["gamma"])
        Ak, Bk, Ck, Dk = _df_controller(b, best["F"], best["L"])
        cond.update(best["conditioning"])
        cond["lmi_passes"] = float(len(best["passes"]))
        notes.append(
            f"df route: candidate from rescale pass {best['pass']} ({best['status']}),"
            f" output-feedback verified = {best['verified']}"
        )
    else:
        s = _scherer(b, opts, cp)
        if "gamma" not in s:
            lim = "" if opts.gamma_max is None else f" with gamma <= gamma_max = {opts.gamma_max:g}"
            raise SynthesisError(
                f"LMI (general): Clarabel returned {s['status']}: the H-inf LMIs are "
                f"infeasible{lim} within bound {opts.bound:g}, or numerically ill-posed: no "
                f"stabilizing controller meets the weights at that level. Relax the weights, "
                f"raise gamma_max or the bound"
            )
        gamma_opt = gamma = s["gamma"]
        if opts.backoff > 1.0:
            sb = _scherer(b, opts, cp, gamma_fixed=opts.backoff * gamma_opt)
            if "gamma" in sb:
                s, gamma = sb, opts.backoff * gamma_opt
            else:
                notes.append(f"back-off re-solve failed ({sb['status']}); kept optimum")
        Ak, Bk, Ck, Dk = _reconstruct(b, s)
        XY = np.eye(gp.n) - s["X"] @ s["Y"]
        cond.update(
            {
                "lmi_X_cond": float(np.linalg.cond(s["X"])),
                "lmi_Y_cond": float(np.linalg.cond(s["Y"])),
                "lmi_I_minus_XY_cond": float(np.linalg.cond(XY)),
            }
        )
    solve_time = time.perf_counter() - t0
    # undo the frequency scaling: K(s) = K_alpha(s / alpha)
    Ak, Bk = alpha * np.atleast_2d(Ak), alpha * np.atleast_2d(Bk)
    res = make_result(
        gp,
        Ak,
        Bk,
        np.atleast_2d(Ck),
        np.atleast_2d(Dk),
        gamma=gamma,
        gamma_opt=gamma_opt,
        method=f"lmi-{structure}",
        solve_time_s=solve_time,
        conditioning=cond,
        options={"plant": asdict(gp.options) if gp.options else None, "solver": asdict(opts)},
        notes=tuple(notes),
    )
    if not (res.stable and res.hinf_norm <= gamma * (1 + opts.verify_rtol)):
        msg = (
            f"LMI ({structure}): the controller failed the independent check: closed loop "
            f"stable = {res.stable}, recomputed norm = {res.hinf_norm:.6g} > gamma = "
            f"{gamma:.6g} (1 + {opts.verify_rtol:g}); gamma_opt of the SDP = {gamma_opt:.6g}"
        )
        if opts.require_verified:
            raise SynthesisError(
                msg + ". The realisation is numerically fragile here; use the "
                "riccati route, a larger W2 or integrator shift, or "
                "require_verified = False to inspect it"
            )
        res = dataclasses.replace(res, notes=(*res.notes, msg))
    return res


# --------------------------------------------------------------------------- LQR as an SDP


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


def _lqr_coordinates(A: np.ndarray, B: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Diagonal state scaling x = T x~ from balancing [[A, B], [|Q|^(1/2), 0]]."""
    n, m = B.shape
    Mbal = np.zeros((n + m, n + m))
    Mbal[:n, :n] = A
    Mbal[:n, n:] = B
    Mbal[n:, :n] = np.sqrt(np.abs(Q)).max(axis=0)[None, :].repeat(m, axis=0)
    _, (sc, _) = scipy.linalg.matrix_balance(Mbal, permute=False, separate=True)
    return np.diag(np.asarray(sc[:n], float))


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

        \min_{Y, W, Z}\ \mathrm{tr}(Q^{1/2} Y Q^{1/2}) + \mathrm{tr} Z \quad 	ext{s.t.}\quad
        AY + YA^T - BW - W^TB^T + I \preceq 0,\quad
        egin{bmatrix} Z & R^{1/2} W \ W^T R^{1/2} & Y \end{bmatrix} \succeq 0,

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
    cp = _cvxpy()
    A = np.asarray(A, float)
    B = np.atleast_2d(np.asarray(B, float))
    if B.shape[0] != A.shape[0]:
        B = B.T
    Q = np.asarray(Q, float)
    Q = (Q + Q.T) / 2
    Rm = np.atleast_2d(np.asarray(R, float))
    n, m = B.shape
    if np.any(np.linalg.eigvalsh((Rm + Rm.T) / 2) <= 0):
        raise SynthesisError("LQR: R must be positive definite")
    T = _lqr_coordinates(A, B, Q)
    t_total = 0.0
    status = "not_run"
    K = np.zeros((m, n))
    for _ in range(max(passes, 1)):
        Ti = np.linalg.inv(T)
        At, Bt, Qt = Ti @ A @ T, Ti @ B, T.T @ Q @ T
        f = max(float(np.abs(At).max()), 1e-300)
        su = f / max(float(np.abs(Bt).max()), 1e-300)  # u = su u~
        Bt, Rt = Bt * su, Rm * su * su
        c = max(float(np.abs(Qt).max()), float(np.abs(Rt).max()), 1e-300)
        As, Bs, Qs, Rs = At / f, Bt / f, Qt / c, Rt / c
        Qh = _psd_sqrt(Qs)
        Rh = _psd_sqrt(Rs)
        Y = cp.Variable((n, n), symmetric=True)
        W = cp.Variable((m, n))
        Z = cp.Variable((m, m), symmetric=True)
        cons = [
            _sym(As @ Y + Y @ As.T - Bs @ W - W.T @ Bs.T) << -np.eye(n),
            _sym(cp.bmat([[Z, Rh @ W], [W.T @ Rh, Y]])) >> 0,
        ]
        prob = cp.Problem(cp.Minimize(cp.trace(Qh @ Y @ Qh) + cp.trace(Z)), cons)
        t0 = time.perf_counter()
        status = _solve(prob, cp, time_limit_s)
        t_total += time.perf_counter() - t0
        if status not in ("optimal", "optimal_inaccurate") or Y.value is None:
            raise SynthesisError(
                f"LQR SDP: Clarabel returned {status}; check that (A, B) is stabilizable and R > 0"
            )
        Yv = (Y.value + Y.value.T) / 2
        Kt = np.linalg.solve(Yv, W.value.T).T  # u~ = -Kt x~ (time scaling leaves K alone)
        K = su * Kt @ Ti
        T = T @ _whiten(Yv)
    Acl = A - B @ K
    if not is_stable(Acl):
        raise SynthesisError("LQR SDP: the gain does not stabilize A - BK (solver inaccuracy)")
    P = scipy.linalg.solve_continuous_lyapunov(Acl.T, -(Q + K.T @ Rm @ K))
    P = (P + P.T) / 2
    return LqrLmiResult(
        P=P,
        K=np.linalg.solve(Rm, B.T @ P),
        K_sdp=K,
        are_residual=are_residual(A, B, Q, Rm, P),
        solve_time_s=t_total,
        status=status,
        scaling={"passes": passes, "coordinates_cond": float(np.linalg.cond(T))},
    )


def _psd_sqrt(M: np.ndarray) -> np.ndarray:
    w, U = np.linalg.eigh((M + M.T) / 2)
    return (U * np.sqrt(np.clip(w, 0.0, None))[None, :]) @ U.T
