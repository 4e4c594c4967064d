"""H-inf synthesis of the LCT pointing loop: weights, generalized plant, two routes, results.

Owns the public synthesis API. Must not print, and must not hold numerics of its own: each
backend stays in its module (slycot in :mod:`.riccati`, cvxpy in :mod:`.lmi`).

Typical use::

    from lct_opt.synth import synthesize
    res = synthesize("riccati")          # or "lmi"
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
from lct_opt.synth.lmi import LmiOptions, LqrLmiResult, are_residual, lqr_lmi, solve_lmi
from lct_opt.synth.plant import (
    GeneralizedPlant,
    PlantOptions,
    build_generalized_plant,
    check_assumptions,
    mixed_sensitivity,
    shift_integrator,
)
from lct_opt.synth.result import HinfResult, ReductionResult, make_result, reduce
from lct_opt.synth.riccati import RiccatiOptions, solve_riccati
from lct_opt.synth.weights import (
    DEFAULT_WEIGHTS_FILE,
    HinfWeights,
    WeightSpec,
    load_weights,
    plot_weights,
)

METHODS = ("riccati", "lmi")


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
        Options of the LMI route.
    """

    plant: PlantOptions = field(default_factory=PlantOptions)
    riccati: RiccatiOptions = field(default_factory=RiccatiOptions)
    lmi: LmiOptions = field(default_factory=LmiOptions)


def synthesize(
    method: str = "riccati",
    weights: HinfWeights | str | Path | None = None,
    options: SynthesisOptions | None = None,
    model: ModelData | None = None,
) -> HinfResult:
    """Design the mixed-sensitivity H-inf controller of the LCT azimuth loop.

    Parameters
    ----------
    method : {"riccati", "lmi"}
        SLICOT SB10AD/SB10FD, or the bounded-real-lemma LMIs with cvxpy + Clarabel.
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
    gp = build_generalized_plant(w, opts.plant, build_plant(m.plant))
    res = solve_riccati(gp, opts.riccati) if method == "riccati" else solve_lmi(gp, opts.lmi)
    designed_for = {
        "plant_hash": m.plant.hash,
        "model_hash": m.hash,
        "model_file": display_path(m.path),
    }
    return dataclasses.replace(res, designed_for=designed_for)


__all__ = [
    "DEFAULT_WEIGHTS_FILE",
    "METHODS",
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
]
