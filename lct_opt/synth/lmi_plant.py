"""The multi-objective plant of the LCT loop: mixed sensitivity, wind-torque H2, gain bound.

Owns :class:`LmiDesign` (what the LMI routes are asked for) and :func:`build_multi_plant`:
the unshifted 7-state plant (the free integrator kept), the weights (a weight pole outside
the pole region moved onto it), the wind-torque channel from
:func:`lct_opt.synth.disturbance.torque_disturbance_model` and the weighted measurement-noise
channel of a controller-gain bound. Must not solve an SDP or build a result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lct_opt.io.errors import ConfigError, SynthesisError
from lct_opt.model.plant import RAD2ARCSEC, PlantModel
from lct_opt.synth.disturbance import TorqueDisturbance
from lct_opt.synth.lmi_multi import Channel, MultiPlant
from lct_opt.synth.plant import GeneralizedPlant, PlantOptions, build_generalized_plant
from lct_opt.synth.region import PoleRegion, move_weight_pole
from lct_opt.synth.weights import HinfWeights

KEEP_INTEGRATOR = PlantOptions(integrator_shift=0.0, state_scaling="none")
"""The LMI routes design on the true plant: no integrator shift, no scaling (the passes
re-balance the coordinates themselves)."""


@dataclass(frozen=True)
class GainBound:
    r"""A bound on the controller gain above a frequency, as a weighted noise channel.

    Measurement noise n enters the measured error (e = r - y - n); the channel n -> W_n u with
    :math:`W_n(s) = s / (k (s + \omega_g))` is held to H-inf norm 1, so
    :math:`|K S (j\omega)| \le k |1 + \omega_g / (j \omega)|`: about k above omega_g
    (where S ~ 1, the controller gain itself). With omega_g = 0, W_n = 1/k: |K S| <= k at
    every frequency (no weight state). The counterpart of a tuner's noise constraint.

    Attributes
    ----------
    omega : float
        omega_g, rad/s (>= 0).
    k_max : float
        k, V/deg (> 0).
    """

    omega: float
    k_max: float

    def __post_init__(self) -> None:
        for name in ("omega", "k_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and (v > 0 or (name == "omega" and v == 0))):
                raise ConfigError(
                    None, f"gain_bound.{name}", f"must be finite and > 0, got {v}", "e.g. 300"
                )

    @property
    def static(self) -> bool:
        """omega = 0: W_n = 1/k, a bound on |K S| at every frequency (no weight state)."""
        return self.omega == 0.0

    @classmethod
    def parse(cls, text: str) -> GainBound:
        """Read ``K@W``: at most K V/deg above W rad/s, e.g. ``2000@300`` (``K@0``: static)."""
        k, sep, w = text.partition("@")
        try:
            if not sep:
                raise ValueError(text)
            return cls(float(w), float(k))
        except ValueError as exc:
            raise ConfigError(
                None, "gain_bound", f"cannot read {text!r}", "write K@W, e.g. 2000@300"
            ) from exc

    def as_dict(self) -> dict[str, float]:
        return {"omega_rad_s": self.omega, "k_max_V_per_deg": self.k_max}


@dataclass(frozen=True, eq=False)
class LmiDesign:
    """What an LMI design of the LCT loop is asked for, besides the weights.

    Attributes
    ----------
    region : PoleRegion
        Pole region of the closed loop (empty: only the stability margin of the options).
    disturbance : TorqueDisturbance or None
        With it, the H2 norm from its white noise to the pointing error (arcsec) is minimised
        and the mixed-sensitivity norm held at ``gamma_max``; without, the H-inf norm is
        minimised.
    gamma_max : float or None
        Bound on the mixed-sensitivity norm, 1 (required with a disturbance).
    gain_bound : GainBound or None
    """

    region: PoleRegion = field(default_factory=PoleRegion)
    disturbance: TorqueDisturbance | None = None
    gamma_max: float | None = None
    gain_bound: GainBound | None = None

    def __post_init__(self) -> None:
        if self.disturbance is not None and self.gamma_max is None:
            raise ConfigError(
                None, "gamma_max", "the H2/H-inf design needs gamma_max", "give gamma_max"
            )


def design_weights(weights: HinfWeights, region: PoleRegion) -> HinfWeights:
    """The weights with any pole outside ``region`` moved onto it (see move_weight_pole)."""
    return HinfWeights(
        move_weight_pole(weights.W1, region),
        weights.W2,
        move_weight_pole(weights.W3, region),
        weights.path,
    )


def _check_fixed(poles: np.ndarray, region: PoleRegion, what: str) -> None:
    """Raise when a pole no controller moves lies outside the region."""
    for p in np.atleast_1d(poles):
        if not region.contains(np.array([p])):
            raise SynthesisError(
                f"the {what} has a pole at {complex(p):.6g} rad/s, outside the pole region "
                f"{region.as_dict()}: it is a closed-loop pole no controller moves. Widen the "
                f"region (a smaller alpha, a larger radius) or leave out the {what}"
            )


def _grow(M: np.ndarray, rows: int, cols: int) -> np.ndarray:
    out = np.zeros((M.shape[0] + rows, M.shape[1] + cols))
    out[: M.shape[0], : M.shape[1]] = M
    return out


def _add_torque(b: dict[str, np.ndarray], pm: PlantModel, d: TorqueDisturbance) -> None:
    """Append the torque model's states, its noise input and the pointing-error output."""
    n, nf, k = b["A"].shape[0], d.order, d.B.shape[1]
    b["A"] = _grow(b["A"], nf, nf)
    b["A"][n:, n:] = d.A
    b["A"][:7, n:] = pm.Bd @ d.C
    for key in ("B2", "C1", "C2"):
        b[key] = _grow(b[key], nf if key == "B2" else 0, 0 if key == "B2" else nf)
    b["B1"] = _grow(b["B1"], nf, k)
    b["B1"][n:, -k:] = d.B
    b["D11"] = _grow(b["D11"], 1, k)
    b["D21"] = _grow(b["D21"], 0, k)
    b["C1"] = np.vstack([b["C1"], np.zeros((1, b["A"].shape[0]))])
    b["C1"][-1, :7] = -RAD2ARCSEC * pm.C
    b["D12"] = _grow(b["D12"], 1, 0)


def _add_gain_bound(b: dict[str, np.ndarray], g: GainBound) -> None:
    """Append the weighted control W_n u (and W_n's state unless static) as an output.

    Measurement noise n enters the measured error as the reference does (e = r - y - n), so
    the channel n -> W_n u is the channel r -> W_n u: it shares r's input column.
    """
    n = b["A"].shape[0]
    b["D11"] = _grow(b["D11"], 1, 0)
    b["D12"] = _grow(b["D12"], 1, 0)
    b["D12"][-1, 0] = 1.0 / g.k_max
    if g.static:
        b["C1"] = _grow(b["C1"], 1, 0)
        return
    b["A"] = _grow(b["A"], 1, 1)
    b["A"][n, n] = -g.omega
    b["B1"] = _grow(b["B1"], 1, 0)
    b["B2"] = _grow(b["B2"], 1, 0)
    b["B2"][n, 0] = 1.0
    b["C1"] = _grow(b["C1"], 1, 1)
    b["C1"][-1, n] = -g.omega / g.k_max
    b["C2"] = _grow(b["C2"], 0, 1)


def _balance_reference(b: dict[str, np.ndarray], rows: list[int], s: float) -> None:
    """Scale the reference r by s and the outputs it drives by 1/s: every channel's norm is
    unchanged, their Lyapunov matrix shrinks by s^2 (so it crowds the H2 certificate less)."""
    b["B1"][:, 0] *= s
    b["D21"][:, 0] *= s
    b["C1"][rows] /= s
    b["D12"][rows] /= s
    b["D11"][rows] /= s


def build_multi_plant(
    weights: HinfWeights,
    pm: PlantModel,
    design: LmiDesign,
    stability_margin: float,
    reference_scale: float = 1.0,
) -> tuple[MultiPlant, GeneralizedPlant, tuple[str, ...]]:
    """The multi-objective plant of one design, and the mixed-sensitivity plant to judge it by.

    Parameters
    ----------
    weights : HinfWeights
        The weights as given (the returned judge plant uses them unchanged).
    pm : PlantModel
        The 7-state plant, used unshifted.
    design : LmiDesign
    stability_margin : float
        Re s <= -stability_margin for every closed-loop pole, rad/s.
    reference_scale : float
        Scale of r (and 1/scale of z1..z3) in the H2/H-inf design, 1 (see
        :attr:`LmiOptions.h2_reference_scales`).

    Returns
    -------
    plant : MultiPlant
        Inputs [r, w_wind...]; outputs [z1, z2, z3, e_arcsec, W_n u]; states [x_p (7),
        weights, torque model, W_n] (the optional parts only when asked for).
    judge : GeneralizedPlant
        The mixed-sensitivity plant with the given weights and the unshifted plant.
    notes : tuple of str
        Weight poles moved for the region.
    """
    region = design.region.with_margin(stability_margin)
    w_design = design_weights(weights, region)
    notes = tuple(
        f"{name}: {new.source.rsplit('; ', 1)[-1]} (figures use the given weights)"
        for name, new, old in (("W1", w_design.W1, weights.W1), ("W3", w_design.W3, weights.W3))
        if new is not old
    )
    judge = build_generalized_plant(weights, KEEP_INTEGRATOR, pm)
    b = build_generalized_plant(w_design, KEEP_INTEGRATOR, pm).blocks()
    b.pop("D22")
    hinf_level = None
    channels = []
    r_rows = [0, 1, 2]
    if design.disturbance is not None:
        d = design.disturbance
        _check_fixed(np.linalg.eigvals(d.A), region, "wind-torque model")
        _add_torque(b, pm, d)
        k = d.B.shape[1]
        channels.append(Channel("h2", tuple(range(1, 1 + k)), (3,), None, "h2"))
        hinf_level = design.gamma_max
    channels.insert(0, Channel("hinf", (0,), (0, 1, 2), hinf_level, "hinf"))
    if design.gain_bound is not None:
        if not design.gain_bound.static:
            _check_fixed(np.array([-design.gain_bound.omega]), region, "gain-bound weight")
        _add_gain_bound(b, design.gain_bound)
        r_rows.append(b["C1"].shape[0] - 1)
        channels.append(Channel("hinf", (0,), (r_rows[-1],), 1.0, "gain"))
    if design.disturbance is not None:
        _balance_reference(b, r_rows, reference_scale)
    if design.gamma_max is not None and design.disturbance is None:
        notes = (*notes, f"gamma <= gamma_max = {design.gamma_max:g} imposed")
    plant = MultiPlant(
        b["A"],
        b["B1"],
        b["B2"],
        b["C1"],
        b["C2"],
        b["D11"],
        b["D12"],
        b["D21"],
        tuple(channels),
        region,
    )
    return plant, judge, notes
