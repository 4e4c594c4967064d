"""H-inf synthesis by LMIs: the entry point and Scherer's general structure; no DF route here.

Owns :func:`solve_lmi` (frequency scaling, choice of structure, the independent acceptance
check) and the ``general`` structure: the full-order output-feedback SDP in Scherer's change of
variables and the controller reconstruction. Must not call SLICOT, and must not hold the
disturbance-feedforward route (:mod:`lct_opt.synth.lmi_df`) or LQR by SDP
(:mod:`lct_opt.synth.lqr_sdp`); the figures of merit come from :mod:`lct_opt.synth.result`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from lct_opt.io.errors import SynthesisError
from lct_opt.synth._sdp import SOLVED, load_cvxpy, solve_sdp, sym
from lct_opt.synth.lmi_df import df_applicable, solve_df
from lct_opt.synth.lmi_options import STRUCTURES, LmiOptions, ScaledController
from lct_opt.synth.lqr_sdp import LqrLmiResult, are_residual, lqr_lmi
from lct_opt.synth.plant import GeneralizedPlant, check_assumptions
from lct_opt.synth.result import HinfResult, make_result

# --------------------------------------------------------------------------- general route


def _scherer_matrix(b: dict[str, np.ndarray], v: tuple[Any, ...], g: Any, cp: Any) -> Any:
    r"""The bounded-real LMI of Scherer, Gahinet & Chilali (1997) for D22 = 0.

    .. math::

        \begin{bmatrix}
        AY + YA^T + B_2\hat C + (\cdot)^T & \star & \star & \star \\
        \hat A + (A + B_2 \hat D C_2)^T & XA + A^TX + \hat B C_2 + (\cdot)^T & \star & \star \\
        (B_1 + B_2 \hat D D_{21})^T & (X B_1 + \hat B D_{21})^T & -\gamma I & \star \\
        C_1 Y + D_{12}\hat C & C_1 + D_{12}\hat D C_2 & D_{11} + D_{12}\hat D D_{21} & -\gamma I
        \end{bmatrix} \prec 0

    ``v`` is (X, Y, A^, B^, C^, D^) and ``g`` the level (a variable or a number).
    """
    A, B1, B2, C1, C2 = b["A"], b["B1"], b["B2"], b["C1"], b["C2"]
    D11, D12, D21 = b["D11"], b["D12"], b["D21"]
    X, Y, Ah, Bh, Ch, Dh = v
    nw, nz = B1.shape[1], C1.shape[0]
    return cp.bmat(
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


def _scherer(
    b: dict[str, np.ndarray], opts: LmiOptions, cp: Any, gamma_fixed: float | None = None
) -> dict[str, Any]:
    r"""Full-order output-feedback H-inf SDP in Scherer's change of variables.

    :func:`_scherer_matrix` :math:`\prec 0`, :math:`[[Y, I], [I, X]] \succ 0` and
    :math:`X, Y \preceq t I,\ t \le \kappa`. Minimises gamma, or at ``gamma_fixed`` the bound
    t. Returns ``{"status"}`` alone when Clarabel gives no solution.
    """
    n, ny, nu = b["A"].shape[0], b["C2"].shape[0], b["B2"].shape[1]
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, n), symmetric=True)
    Ah = cp.Variable((n, n))
    Bh = cp.Variable((n, ny))
    Ch = cp.Variable((nu, n))
    Dh = cp.Variable((nu, ny))
    g: Any = cp.Variable() if gamma_fixed is None else gamma_fixed  # a cvxpy variable, or the level
    t = cp.Variable()
    eye = np.eye(n)
    M = _scherer_matrix(b, (X, Y, Ah, Bh, Ch, Dh), g, cp)
    N = cp.bmat([[Y, eye], [eye, X]])
    k = 2 * n + b["B1"].shape[1] + b["C1"].shape[0]
    cons = [
        sym(M) << -opts.strictness * np.eye(k),
        sym(N) >> opts.coupling_margin * np.eye(2 * n),
        X << t * eye,
        Y << t * eye,
        t <= opts.bound,
    ]
    if gamma_fixed is None and opts.gamma_max is not None:
        cons.append(g <= opts.gamma_max)
    obj = cp.Minimize(g) if gamma_fixed is None else cp.Minimize(t)
    status = solve_sdp(cp.Problem(obj, cons), cp, opts.time_limit_s)
    if status not in SOLVED or X.value is None:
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


def _solve_general(
    b: dict[str, np.ndarray], opts: LmiOptions, cp: Any, notes: list[str]
) -> ScaledController:
    """The ``general`` structure: minimise gamma, optionally re-solve backed off, reconstruct."""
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
    XY = np.eye(b["A"].shape[0]) - s["X"] @ s["Y"]
    cond = {
        "lmi_X_cond": float(np.linalg.cond(s["X"])),
        "lmi_Y_cond": float(np.linalg.cond(s["Y"])),
        "lmi_I_minus_XY_cond": float(np.linalg.cond(XY)),
    }
    return ScaledController(Ak, Bk, Ck, Dk, gamma=gamma, gamma_opt=gamma_opt, conditioning=cond)


# --------------------------------------------------------------------------- entry point


def _frequency_scale(gp: GeneralizedPlant, opts: LmiOptions) -> float:
    """alpha of s -> alpha s: the option, else the largest |eigenvalue| of A, rad/s."""
    if opts.frequency_scale is not None:
        return float(opts.frequency_scale)
    ev = np.abs(np.linalg.eigvals(gp.A))
    return float(max(ev.max(), 1e-12)) if ev.size else 1.0


def _structure(b0: dict[str, np.ndarray], opts: LmiOptions) -> str:
    """The structure to solve: ``auto`` resolved, ``df`` checked for applicability."""
    if opts.structure == "auto":
        return "df" if df_applicable(b0) else "general"
    if opts.structure == "df" and not df_applicable(b0):
        raise SynthesisError(
            "LMI structure 'df' needs D21 square and invertible and "
            "A - B1 D21^-1 C2 stable; use structure = 'general'"
        )
    return opts.structure


def _accepted(
    res: HinfResult, sol: ScaledController, structure: str, opts: LmiOptions
) -> HinfResult:
    """The result when its closed loop is stable within gamma (1 + verify_rtol), else raise.

    With ``require_verified = False`` the failed result is returned with a note instead.
    """
    if res.stable and res.hinf_norm <= sol.gamma * (1 + opts.verify_rtol):
        return res
    msg = (
        f"LMI ({structure}): the controller failed the independent check: closed loop "
        f"stable = {res.stable}, recomputed norm = {res.hinf_norm:.6g} > gamma = "
        f"{sol.gamma:.6g} (1 + {opts.verify_rtol:g}); gamma_opt of the SDP = {sol.gamma_opt:.6g}"
    )
    if opts.require_verified:
        raise SynthesisError(
            msg + ". The realisation is numerically fragile here; use the "
            "riccati route, a larger W2 or integrator shift, or "
            "require_verified = False to inspect it"
        )
    return dataclasses.replace(res, notes=(*res.notes, msg))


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
    cp = load_cvxpy()
    check_assumptions(gp)
    b0 = gp.blocks()
    alpha = _frequency_scale(gp, opts)
    b = dict(b0)
    for key in ("A", "B1", "B2"):
        b[key] = b0[key] / alpha
    structure = _structure(b0, opts)
    notes: list[str] = []
    t0 = time.perf_counter()
    if structure == "df":
        sol = solve_df(b, opts, cp, notes, alpha)
    else:
        sol = _solve_general(b, opts, cp, notes)
    solve_time = time.perf_counter() - t0
    # undo the frequency scaling: K(s) = K_alpha(s / alpha)
    res = make_result(
        gp,
        alpha * np.atleast_2d(sol.Ak),
        alpha * np.atleast_2d(sol.Bk),
        np.atleast_2d(sol.Ck),
        np.atleast_2d(sol.Dk),
        gamma=sol.gamma,
        gamma_opt=sol.gamma_opt,
        method=f"lmi-{structure}",
        solve_time_s=solve_time,
        conditioning={"frequency_scale": alpha, **sol.conditioning},
        options={"plant": asdict(gp.options) if gp.options else None, "solver": asdict(opts)},
        notes=tuple(notes),
    )
    return _accepted(res, sol, structure, opts)


__all__ = [
    "STRUCTURES",
    "LmiOptions",
    "LqrLmiResult",
    "are_residual",
    "df_applicable",
    "lqr_lmi",
    "solve_lmi",
]
