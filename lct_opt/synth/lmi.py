"""H-inf synthesis by LMIs on a GeneralizedPlant: the entry point and the choice of structure.

Owns :func:`solve_lmi` (frequency scaling, choice of structure, the independent acceptance
check) and the ``general`` structure as one H-inf channel of the multi-objective LMIs. Must
not call SLICOT, and must not hold the SDPs themselves (:mod:`lct_opt.synth.lmi_multi`, the
disturbance-feedforward route :mod:`lct_opt.synth.lmi_df`, LQR by SDP
:mod:`lct_opt.synth.lqr_sdp`); the figures of merit come from :mod:`lct_opt.synth.result`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from lct_opt.io.errors import SynthesisError
from lct_opt.synth._sdp import load_cvxpy
from lct_opt.synth.lmi_df import df_applicable, solve_df
from lct_opt.synth.lmi_multi import Channel, MultiPlant, solve_multi
from lct_opt.synth.lmi_options import STRUCTURES, LmiOptions, ScaledController
from lct_opt.synth.lqr_sdp import LqrLmiResult, are_residual, lqr_lmi
from lct_opt.synth.plant import GeneralizedPlant, check_assumptions
from lct_opt.synth.region import PoleRegion
from lct_opt.synth.result import HinfResult, make_result

# --------------------------------------------------------------------------- general route


def single_channel(gp: GeneralizedPlant, region: PoleRegion) -> MultiPlant:
    """The generalized plant as a multi-objective plant with one H-inf channel w -> z."""
    b = gp.blocks()
    ch = Channel("hinf", tuple(range(gp.nw)), tuple(range(gp.nz)), None, "hinf")
    return MultiPlant(
        b["A"], b["B1"], b["B2"], b["C1"], b["C2"], b["D11"], b["D12"], b["D21"], (ch,), region
    )


def general_scale(A: np.ndarray, opts: LmiOptions) -> float:
    """Frequency scale of the ``general`` route: the option, else max |eig A| / 10, rad/s."""
    if opts.frequency_scale is not None:
        return float(opts.frequency_scale)
    ev = np.abs(np.linalg.eigvals(A))
    return float(max(ev.max() / 10.0, 1e-12)) if ev.size else 1.0


def _solve_general(gp: GeneralizedPlant, opts: LmiOptions, cp: Any) -> ScaledController:
    """The ``general`` structure: Scherer's LMIs over re-balanced passes (physical frequency)."""
    plant = single_channel(gp, opts.region.with_margin(opts.stability_margin))
    sol = solve_multi(plant, opts, cp, np.eye(gp.n), general_scale(gp.A, opts))
    Ak, Bk, Ck, Dk = sol.K
    return ScaledController(
        Ak,
        Bk,
        Ck,
        Dk,
        gamma=sol.certificate,
        gamma_opt=sol.certificate,
        conditioning=sol.conditioning,
    )


# --------------------------------------------------------------------------- entry point


def _frequency_scale(gp: GeneralizedPlant, opts: LmiOptions) -> float:
    """alpha of s -> alpha s: the option, else the largest |eigenvalue| of A, rad/s."""
    if opts.frequency_scale is not None:
        return float(opts.frequency_scale)
    ev = np.abs(np.linalg.eigvals(gp.A))
    return float(max(ev.max(), 1e-12)) if ev.size else 1.0


def _structure(b0: dict[str, np.ndarray], opts: LmiOptions) -> str:
    """The structure to solve: ``auto`` is ``general``; ``df`` checked for applicability."""
    if opts.structure == "auto":
        return "general"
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
    b0 = gp.blocks()
    structure = _structure(b0, opts)
    notes: list[str] = []
    t0 = time.perf_counter()
    if structure == "df":
        check_assumptions(gp)
        alpha = _frequency_scale(gp, opts)
        b = dict(b0)
        for key in ("A", "B1", "B2"):
            b[key] = b0[key] / alpha
        sol = solve_df(b, opts, cp, notes, alpha)
        # undo the frequency scaling: K(s) = K_alpha(s / alpha)
        sol = dataclasses.replace(
            sol, Ak=alpha * np.atleast_2d(sol.Ak), Bk=alpha * np.atleast_2d(sol.Bk)
        )
    else:
        check_assumptions(gp, axis=False)
        alpha = general_scale(gp.A, opts)
        sol = _solve_general(gp, opts, cp)
    solve_time = time.perf_counter() - t0
    res = make_result(
        gp,
        np.atleast_2d(sol.Ak),
        np.atleast_2d(sol.Bk),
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
