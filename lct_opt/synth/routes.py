"""The LMI routes of the LCT loop (``lmi``, ``h2hinf``): build, solve, verify, package.

Owns :func:`lmi_route` (mixed-sensitivity H-inf, optionally with a pole region, a gamma bound
and a controller-gain bound) and :func:`h2hinf_route` (minimum H2 norm from the wind torque to
the pointing error under an H-inf bound). Both design on the unshifted plant and return an
:class:`HinfResult` judged on the given weights. Must not hold an SDP (that is
:mod:`lct_opt.synth.lmi_multi`) or a plant construction (:mod:`lct_opt.synth.lmi_plant`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict
from typing import Any

import numpy as np
import scipy.linalg

from lct_opt.io.errors import SynthesisError
from lct_opt.model.plant import PlantModel
from lct_opt.synth._sdp import load_cvxpy, whiten
from lct_opt.synth.lmi import general_scale
from lct_opt.synth.lmi_multi import MultiPlant, MultiSolution, solve_from_starts, solve_multi
from lct_opt.synth.lmi_options import LmiOptions
from lct_opt.synth.lmi_plant import KEEP_INTEGRATOR, LmiDesign, build_multi_plant
from lct_opt.synth.plant import build_generalized_plant, check_assumptions, system_scaling
from lct_opt.synth.region import PoleRegion
from lct_opt.synth.result import HinfResult, make_result
from lct_opt.synth.weights import HinfWeights

H2HINF_GAMMA_FACTOR = 1.2
"""Default gamma_max of the H2/H-inf route, as a multiple of the Riccati route's optimum."""


def _balanced_start(plant: MultiPlant) -> np.ndarray:
    """Diagonal state scales of the whole plant (LAPACK balancing of [A B; C D])."""
    B = np.hstack([plant.B1, plant.B2])
    C = np.vstack([plant.C1, plant.C2])
    D = np.zeros((C.shape[0], B.shape[1]))
    return np.diag(system_scaling(plant.A, B, C, D, "system"))


def _extra_start(plant: MultiPlant, n0: int, design: LmiDesign, scale: float) -> np.ndarray:
    """Start coordinates of the states a constrained design adds to the mixed-sensitivity ones.

    The torque model's states are whitened with their stationary covariance in scaled time
    (where the H2 LMIs need Y of about that size); any other state keeps its diagonal scale.
    """
    T = _balanced_start(plant)[n0:, n0:].copy()
    d = design.disturbance
    if d is not None:
        P = scipy.linalg.solve_continuous_lyapunov(d.A, -d.B @ d.B.T) / scale
        T[: d.order, : d.order] = whiten(P)
    g = design.gain_bound
    if g is not None and not g.static:
        # X of the weight's state is about C^2 / (2 omega / scale), C = omega / k (scaled time),
        # and Y its inverse (coupling XY >= I): equal in coordinates scaled by 1/sqrt(X).
        T[-1, -1] = g.k_max * math.sqrt(2.0 / (scale * g.omega))
    return T


def _solve(
    weights: HinfWeights,
    pm: PlantModel,
    design: LmiDesign,
    opts: LmiOptions,
    reference_scale: float = 1.0,
) -> tuple[MultiSolution, Any, tuple[str, ...], float, float]:
    """Build, balance, solve: (solution, judge plant, notes, frequency scale, wall time s).

    The unconstrained H-inf passes on the mixed-sensitivity states come first; states a design
    adds (torque model, gain weight) get start coordinates of their own; the constrained
    design (pole region, gamma bound, H2 objective, gain bound) then starts from the
    coordinates of the latest verified unconstrained passes in turn.
    """
    cp = load_cvxpy()
    check_assumptions(build_generalized_plant(weights, KEEP_INTEGRATOR, pm), axis=False)
    plant, judge, notes = build_multi_plant(
        weights, pm, design, opts.stability_margin, reference_scale
    )
    base, _, _ = build_multi_plant(weights, pm, LmiDesign(design.region), opts.stability_margin)
    margin = PoleRegion().with_margin(opts.stability_margin)
    free = (dataclasses.replace(base.channels[0], level=None),)
    plain = dataclasses.replace(base, channels=free, region=margin)
    scale = general_scale(plant.A, opts)
    t0 = time.perf_counter()
    unbounded = dataclasses.replace(opts, gamma_max=None)
    sol = solve_multi(plain, unbounded, cp, _balanced_start(plain), scale)
    if plant.channels != free or plant.region != margin or opts.gamma_max or plant.n > base.n:
        extra = _extra_start(plant, base.n, design, scale)
        sol = solve_from_starts(
            plant, opts, cp, sol, scale, extend=lambda T: scipy.linalg.block_diag(T, extra)
        )
    return sol, judge, notes, scale, time.perf_counter() - t0


def _package(
    sol: MultiSolution,
    judge: Any,
    notes: tuple[str, ...],
    scale: float,
    wall: float,
    *,
    method: str,
    gamma: float,
    opts: LmiOptions,
    design: LmiDesign,
) -> HinfResult:
    res = make_result(
        judge,
        *sol.K,
        gamma=gamma,
        gamma_opt=gamma,
        method=method,
        solve_time_s=wall,
        conditioning={"frequency_scale": scale, **sol.conditioning},
        options={"plant": asdict(judge.options) if judge.options else None, "solver": asdict(opts)},
        notes=notes,
    )
    extra = {
        "pole_region": design.region.as_dict(),
        "stability_margin_rad_s": opts.stability_margin,
        "gain_bound": None if design.gain_bound is None else design.gain_bound.as_dict(),
        "channel_norms": dict(sol.norms),
        "scenario": None if design.disturbance is None else design.disturbance.scenario,
    }
    return dataclasses.replace(
        res,
        gamma_max=math.nan if design.gamma_max is None else float(design.gamma_max),
        design=extra,
    )


def lmi_route(
    weights: HinfWeights, pm: PlantModel, design: LmiDesign, opts: LmiOptions
) -> HinfResult:
    """Minimum mixed-sensitivity H-inf norm by LMIs, on the unshifted plant.

    Parameters
    ----------
    weights : HinfWeights
    pm : PlantModel
    design : LmiDesign
        Its ``disturbance`` must be None; ``gamma_max``, ``region`` and ``gain_bound`` apply.
    opts : LmiOptions

    Returns
    -------
    HinfResult
        ``method = "lmi-general"``; ``gamma`` the certified level on the design weights (the
        given ones unless a weight pole was moved for the region, see the notes);
        ``hinf_norm`` recomputed on the given weights.

    Raises
    ------
    SynthesisError
        When no pass gives a controller that passes the independent check.
    """
    design = dataclasses.replace(design, disturbance=None)
    opts = dataclasses.replace(opts, gamma_max=design.gamma_max)
    sol, judge, notes, scale, wall = _solve(weights, pm, design, opts)
    return _package(
        sol,
        judge,
        notes,
        scale,
        wall,
        method="lmi-general",
        gamma=sol.certificate,
        opts=opts,
        design=design,
    )


def h2hinf_route(
    weights: HinfWeights, pm: PlantModel, design: LmiDesign, opts: LmiOptions
) -> HinfResult:
    """Minimum H2 norm from the wind torque to the pointing error, with ||T_zw||_inf bounded.

    Parameters
    ----------
    weights : HinfWeights
    pm : PlantModel
    design : LmiDesign
        With ``disturbance`` (the torque model) and ``gamma_max``.
    opts : LmiOptions

    Returns
    -------
    HinfResult
        ``method = "h2hinf"``; ``gamma = gamma_max``; ``h2_bound`` the SDP's certificate and
        ``h2_norm_continuous`` the recomputed continuous H2 norm, arcsec. ``h2_norm`` (the
        stationary analysis's figure) is set by :func:`lct_opt.studies.lmi.h2hinf_design`.
    """
    opts = dataclasses.replace(opts, gamma_max=None)
    err: SynthesisError | None = None
    for s_r in opts.h2_reference_scales:
        try:
            sol, judge, notes, scale, wall = _solve(weights, pm, design, opts, s_r)
            break
        except SynthesisError as exc:
            err = exc
    else:
        raise err or SynthesisError("h2hinf: no reference scale given")
    notes = (*notes, f"h2hinf: reference scale {s_r:g}")
    res = _package(
        sol,
        judge,
        notes,
        scale,
        wall,
        method="h2hinf",
        gamma=float(design.gamma_max or 0.0),
        opts=opts,
        design=design,
    )
    return dataclasses.replace(
        res, h2_bound=sol.certificate, h2_norm_continuous=float(sol.norms["h2"])
    )
