"""H-inf synthesis of the LCT pointing loop: weights, generalized plant, two routes, results.

Owns the public synthesis API. Must not print, and must not hold numerics of its own: each
backend stays in its module (slycot in :mod:`.riccati`, cvxpy in :mod:`.lmi`).

Typical use::

    from lct_opt.synth import synthesize
    res = synthesize("riccati")          # or "lmi", or "h2hinf"
    res.save("hinf.json")                # A, B, C, D: e [deg] -> u_c [V]
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from lct_opt.controllers.feedback import StateSpaceController, load_controller
from lct_opt.io.errors import ConfigError
from lct_opt.io.resources import display_path
from lct_opt.model.params import ModelData, load_model
from lct_opt.model.plant import build_plant
from lct_opt.synth.analysis import Margins, NormResult, hinf_norm, lft, loop_margins
from lct_opt.synth.disturbance import TorqueDisturbance, torque_disturbance_model
from lct_opt.synth.lmi import LmiOptions, LqrLmiResult, are_residual, lqr_lmi, solve_lmi
from lct_opt.synth.lmi_plant import GainBound, LmiDesign
from lct_opt.synth.plant import (
    GeneralizedPlant,
    PlantOptions,
    build_generalized_plant,
    check_assumptions,
    mixed_sensitivity,
    shift_integrator,
)
from lct_opt.synth.region import PoleRegion
from lct_opt.synth.result import HinfResult, ReductionResult, make_result, reduce
from lct_opt.synth.riccati import RiccatiOptions, solve_riccati
from lct_opt.synth.routes import H2HINF_GAMMA_FACTOR, h2hinf_route, lmi_route
from lct_opt.synth.weights import (
    DEFAULT_WEIGHTS_FILE,
    HinfWeights,
    WeightSpec,
    load_weights,
    plot_weights,
)

METHODS = ("riccati", "lmi", "h2hinf")
DEFAULT_H2_SCENARIO = "v15-a6"
"""The wind the H2/H-inf route shapes its design with by default (the paper's middle case)."""


@dataclass(frozen=True)
class SynthesisOptions:
    """Everything :func:`synthesize` needs besides the weights.

    Attributes
    ----------
    plant : PlantOptions
        Integrator shift and scalings of the generalized plant.
    riccati : RiccatiOptions
        Options of the SLICOT route.
    lmi : LmiOptions
        Options of the LMI routes (``lmi``, ``h2hinf``), which design on the unshifted plant
        (``plant.integrator_shift`` is the Riccati route's alone).
    region : PoleRegion
        LMI routes: the pole region of the closed loop (empty: only the stability margin).
    gamma_max : float or None
        ``lmi``: an upper bound on gamma; ``h2hinf``: the bound on the mixed-sensitivity norm
        (None: :data:`lct_opt.synth.routes.H2HINF_GAMMA_FACTOR` times the Riccati optimum).
    gain_bound : GainBound or None
        LMI routes: a controller-gain bound above a frequency.
    scenario : str
        ``h2hinf``: the scenario (name or file) whose wind shapes the design.
    """

    plant: PlantOptions = field(default_factory=PlantOptions)
    riccati: RiccatiOptions = field(default_factory=RiccatiOptions)
    lmi: LmiOptions = field(default_factory=LmiOptions)
    region: PoleRegion = field(default_factory=PoleRegion)
    gamma_max: float | None = None
    gain_bound: GainBound | None = None
    scenario: str = DEFAULT_H2_SCENARIO


def synthesize(
    method: str = "riccati",
    weights: HinfWeights | str | Path | None = None,
    options: SynthesisOptions | None = None,
    model: ModelData | None = None,
) -> HinfResult:
    """Design the mixed-sensitivity H-inf controller of the LCT azimuth loop.

    Parameters
    ----------
    method : {"riccati", "lmi", "h2hinf"}
        SLICOT SB10AD/SB10FD on the shifted plant; the multi-objective LMIs (cvxpy + Clarabel)
        on the unshifted plant, minimising the mixed-sensitivity H-inf norm (``lmi``) or the
        H2 norm from the wind torque to the pointing error under an H-inf bound (``h2hinf``).
    weights : HinfWeights or path, optional
        The weights, or a weight file; the shipped ``tuning/hinf_weights.toml`` (seed §4.1)
        when omitted.
    options : SynthesisOptions, optional
    model : ModelData, optional
        The model whose plant the controller is designed for; the shipped model when
        omitted. The result records the plant's hash in ``designed_for``.

    Returns
    -------
    HinfResult
        Controller e [deg] -> u_c [V] and its independently recomputed figures.

    Raises
    ------
    ConfigError
        For an unknown method or a malformed weight file.
    SynthesisError
        Naming the failed condition (ill-posed weights, no admissible controller, time limit).
    """
    if method not in METHODS:
        raise ConfigError(
            None, "method", f"unknown method {method!r}", f"use one of {', '.join(METHODS)}"
        )
    opts = SynthesisOptions() if options is None else options
    w = weights if isinstance(weights, HinfWeights) else load_weights(weights)
    m = load_model() if model is None else model
    pm = build_plant(m.plant)
    if method == "riccati":
        res = solve_riccati(build_generalized_plant(w, opts.plant, pm), opts.riccati)
    elif method == "lmi":
        design = LmiDesign(opts.region, None, opts.gamma_max, opts.gain_bound)
        res = lmi_route(w, pm, design, opts.lmi)
    else:
        res = _h2hinf(w, m, pm, opts)
    designed_for = {
        "plant_hash": m.plant.hash,
        "model_hash": m.hash,
        "model_file": display_path(m.path),
    }
    return dataclasses.replace(res, designed_for=designed_for)


def _h2hinf(w: HinfWeights, m: ModelData, pm, opts: SynthesisOptions) -> HinfResult:
    """The H2/H-inf route. ``h2_norm`` (the sampled loop's figure) is left to
    :func:`lct_opt.studies.lmi.h2hinf_design`, which runs the stationary analysis."""
    from lct_opt.model.scenario import load_scenario

    scenario = load_scenario(opts.scenario)
    gmax = opts.gamma_max
    if gmax is None:
        ric = solve_riccati(build_generalized_plant(w, opts.plant, pm), opts.riccati)
        gmax = H2HINF_GAMMA_FACTOR * ric.gamma_opt
    dist = torque_disturbance_model(scenario, m)
    return h2hinf_route(w, pm, LmiDesign(opts.region, dist, gmax, opts.gain_bound), opts.lmi)


__all__ = [
    "DEFAULT_H2_SCENARIO",
    "DEFAULT_WEIGHTS_FILE",
    "H2HINF_GAMMA_FACTOR",
    "METHODS",
    "GainBound",
    "LmiDesign",
    "PoleRegion",
    "TorqueDisturbance",
    "StateSpaceController",
    "GeneralizedPlant",
    "HinfResult",
    "HinfWeights",
    "LmiOptions",
    "LqrLmiResult",
    "Margins",
    "NormResult",
    "PlantOptions",
    "ReductionResult",
    "RiccatiOptions",
    "SynthesisOptions",
    "WeightSpec",
    "are_residual",
    "build_generalized_plant",
    "check_assumptions",
    "hinf_norm",
    "lft",
    "load_controller",
    "load_weights",
    "loop_margins",
    "lqr_lmi",
    "make_result",
    "mixed_sensitivity",
    "plot_weights",
    "reduce",
    "shift_integrator",
    "solve_lmi",
    "solve_riccati",
    "synthesize",
    "torque_disturbance_model",
    "h2hinf_route",
    "lmi_route",
]
