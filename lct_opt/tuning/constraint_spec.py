"""The ``[constraints]`` table of a tuning spec: typed hard robustness constraints and their reader.

Owns which constraints exist (modulus, gain and phase margins, closed-loop decay rate,
controller gain above a frequency, quantisation-noise RMS), their units, bounds on the nominal
plant and on the ensemble, and the validation of the table. Must not evaluate a loop:
lct_opt.tuning.constraints does that.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lct_opt.io.toml import Fields

CONSTRAINTS: dict[str, tuple[str, str, str]] = {
    "modulus_margin": ("min", "1", "min over frequency of |1 + L|, 1/max|S| (disk margin)"),
    "gain_margin": ("min", "dB", "gain margin at the first phase crossover above the bandwidth"),
    "phase_margin": ("min", "deg", "phase margin at the first gain crossover"),
    "stability": ("min", "1/s", "slowest closed-loop decay rate, -ln(spectral radius)/dt"),
    "controller_gain": ("max", "V/deg", "|u_c / theta_A| of the controller above a frequency"),
    "encoder": ("max", "arcsec", "stationary RMS pointing error from encoder quantisation"),
}
"""Every constraint: (bound kind, unit, what it bounds), in the order reports list them."""

DEFAULT_MODULUS_MARGIN = 0.5
"""Modulus margin bound when a spec has ``[constraints]`` but no ``[constraints.modulus_margin]``:
|1 + L| >= 0.5 everywhere guarantees a gain margin of 6 dB and a phase margin of 29 deg."""

SCALE_FLOOR = {"stability": 0.05}
"""Normalising scale of a constraint whose bound may be 0 (its unit): the violation of the
decay rate is counted in units of 0.05 1/s (a 20 s time constant)."""


@dataclass(frozen=True)
class ConstraintBound:
    """One hard constraint: a bound on a loop figure on the nominal plant and on the ensemble.

    Attributes
    ----------
    name : str
        A key of :data:`CONSTRAINTS`.
    nominal : float
        Bound on the nominal plant, in the constraint's unit.
    ensemble : float or None
        Bound on every ensemble plant (None: the nominal plant only).
    """

    name: str
    nominal: float
    ensemble: float | None

    def __post_init__(self) -> None:
        if self.name not in CONSTRAINTS:
            raise ValueError(
                f"unknown constraint {self.name!r}; use one of {', '.join(CONSTRAINTS)}"
            )

    @property
    def kind(self) -> str:
        """``"min"`` (the figure must be at least the bound) or ``"max"``."""
        return CONSTRAINTS[self.name][0]

    @property
    def unit(self) -> str:
        return CONSTRAINTS[self.name][1]

    def bound(self, on_ensemble: bool) -> float | None:
        """The bound for the nominal plant or an ensemble plant (None: not bounded there)."""
        return self.ensemble if on_ensemble else self.nominal

    def scale(self, bound: float) -> float:
        """Positive normalising scale of a slack against ``bound``, in the constraint's unit."""
        floor = SCALE_FLOOR.get(self.name, 0.0)
        return max(abs(bound), floor) or 1.0

    def slack(self, value: float, bound: float) -> float:
        """How much the figure holds (> 0) or fails (< 0) against ``bound``, unit as the bound."""
        if math.isnan(value):
            return -math.inf
        return value - bound if self.kind == "min" else bound - value

    def violation(self, value: float, bound: float) -> float:
        """Normalised shortfall >= 0 (0 when the constraint holds; inf for a NaN figure)."""
        s = self.slack(value, bound)
        return 0.0 if s >= 0 else -s / self.scale(bound)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "unit": self.unit,
            "nominal": self.nominal,
            "ensemble": self.ensemble,
        }


@dataclass(frozen=True)
class ConstraintsSpec:
    """The hard constraints of a tuning run.

    Attributes
    ----------
    bounds : tuple of ConstraintBound
        The active constraints (stability always among them).
    controller_gain_above_hz : float
        Lower edge of the band where the controller gain is bounded, Hz.
    encoder_bits : int
        Antenna encoder resolution, bits per revolution: quantisation step q = 2 pi / 2^B rad,
        modelled as white noise of variance q^2/12 on the measured antenna angle (0: none).
    motor_bits : int
        Motor encoder resolution, bits per motor revolution (0: ideal), alike on theta_m.
    encoder_in_objective : bool
        Add the quantisation-noise variance to the objective (the root of the summed squares
        is minimised), whether or not it is also bounded.
    plants : int
        Size of the plant ensemble drawn once per run from ``robust_spec`` (0: nominal only).
    robust_spec : Path or None
        The robustness spec the ensemble is drawn from (None: the shipped ``robust``).
    seed : int
        Base seed of the ensemble: plant i from ``SeedSequence([seed, i])``. It must differ from
        the robustness spec's own seed, so the Monte Carlo that judges a set never sees the
        plants it was tuned on.
    corner_modes : int
        Plants added to the ensemble with the robustness spec's unmodelled mode at its worst
        corner (lowest damping, largest participation) at this many frequencies spread evenly
        over its range, the rest of the plant nominal. Random draws rarely reach that corner,
        where a lightly damped mode goes unstable first.
    grid_points : int
        Log-spaced frequencies from 0.01 rad/s to Nyquist, before refinement near each plant's
        resonances.
    active_tol : float
        A constraint is reported active when its slack is below this fraction of its scale.
    """

    bounds: tuple[ConstraintBound, ...]
    controller_gain_above_hz: float = 50.0
    encoder_bits: int = 0
    motor_bits: int = 0
    encoder_in_objective: bool = False
    plants: int = 32
    robust_spec: Path | None = None
    seed: int = 1
    corner_modes: int = 0
    grid_points: int = 400
    active_tol: float = 0.01

    def __post_init__(self) -> None:
        names = [b.name for b in self.bounds]
        if len(set(names)) != len(names):
            raise ValueError(f"a constraint is listed twice: {names}")
        if self.encoder_in_objective and not self.encoder_bits and not self.motor_bits:
            raise ValueError("encoder_in_objective needs encoder bits")

    def bound(self, name: str) -> ConstraintBound | None:
        """The named constraint, or None when the spec does not bound it."""
        return next((b for b in self.bounds if b.name == name), None)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.bounds)

    @property
    def needs_noise(self) -> bool:
        """The quantisation-noise RMS is needed (bounded, or in the objective)."""
        return self.bound("encoder") is not None or self.encoder_in_objective

    def with_bound(self, name: str, nominal: float, ensemble: float | None) -> ConstraintsSpec:
        """A copy with one constraint's bounds set (added when absent)."""
        new = ConstraintBound(name, float(nominal), None if ensemble is None else float(ensemble))
        rest = tuple(b for b in self.bounds if b.name != name)
        order = list(CONSTRAINTS)
        return dataclasses.replace(
            self, bounds=tuple(sorted((*rest, new), key=lambda b: order.index(b.name)))
        )

    def without(self, name: str) -> ConstraintsSpec:
        """A copy without the named constraint."""
        return dataclasses.replace(self, bounds=tuple(b for b in self.bounds if b.name != name))

    def to_dict(self) -> dict[str, Any]:
        return {
            "bounds": {b.name: b.to_dict() for b in self.bounds},
            "controller_gain_above_hz": self.controller_gain_above_hz,
            "encoder_bits": self.encoder_bits,
            "motor_bits": self.motor_bits,
            "encoder_in_objective": self.encoder_in_objective,
            "plants": self.plants,
            "seed": self.seed,
            "corner_modes": self.corner_modes,
            "grid_points": self.grid_points,
            "active_tol": self.active_tol,
        }


# ----------------------------------------------------------------------------- reading


def _ensemble_bound(t: Fields, nominal: float) -> float | None:
    """``ensemble``: absent (the nominal bound), ``false`` (nominal plant only) or a number."""
    t._used.add("ensemble")
    if "ensemble" not in t.data:
        return nominal
    val = t.data["ensemble"]
    if val is False:
        return None
    if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
        raise t.error(
            "ensemble",
            f"expected a number or false, got {val!r}",
            "give the bound on the ensemble plants, or false to bound the nominal plant only",
        )
    return float(val)


def _bound(root: Fields, name: str, default: float | None) -> ConstraintBound | None:
    """One ``[constraints.NAME]`` table (None when absent and without a default)."""
    kind, unit, _ = CONSTRAINTS[name]
    if name not in root.data:
        root._used.add(name)
        return None if default is None else ConstraintBound(name, default, default)
    t = root.table(name)
    value = t.number(kind, default, unit=unit)
    ens = _ensemble_bound(t, value)
    _check_bound(t, name, kind, value)
    if ens is not None:
        _check_bound(t, name, kind, ens, key="ensemble")
    t.reject_unknown()
    return ConstraintBound(name, value, ens)


def _check_bound(t: Fields, name: str, kind: str, value: float, key: str | None = None) -> None:
    key = key or kind
    if name == "modulus_margin" and not 0.0 <= value <= 1.0:
        raise t.error(
            key,
            f"{value} is outside [0, 1]: |1 + L| tends to 1 where the loop gain vanishes",
            "give a modulus margin such as 0.5 (0 switches the constraint off)",
        )
    if name in ("controller_gain", "encoder") and not value > 0:
        raise t.error(
            key, f"must be > 0, got {value}", f"give a positive bound ({CONSTRAINTS[name][1]})"
        )
    if name == "stability" and value < 0:
        raise t.error(key, f"must be >= 0 1/s, got {value}", "give a decay rate >= 0 (0: stable)")


def _read_controller_gain(root: Fields) -> tuple[ConstraintBound | None, float]:
    if "controller_gain" not in root.data:
        root._used.add("controller_gain")
        return None, 50.0
    t = root.table("controller_gain")
    value = t.number("max", unit="V/deg", positive=True)
    ens = _ensemble_bound(t, value)
    hz = t.number("above_hz", 50.0, positive=True, unit="Hz")
    t.reject_unknown()
    return ConstraintBound("controller_gain", value, ens), hz


@dataclass(frozen=True)
class _Encoder:
    bound: ConstraintBound | None
    bits: int
    motor_bits: int
    in_objective: bool


def _read_encoder(root: Fields) -> _Encoder:
    if "encoder" not in root.data:
        root._used.add("encoder")
        return _Encoder(None, 0, 0, False)
    t = root.table("encoder")
    bits = t.integer("bits")
    motor = t.integer("motor_bits", 0)
    if not 8 <= bits <= 40 or (motor and not 8 <= motor <= 40):
        raise t.error("bits", f"{bits} (motor {motor}) bits per revolution", "give 8 to 40 bits")
    in_obj = t.boolean("in_objective", False)
    bound = None
    if "max" in t.data:
        value = t.number("max", positive=True, unit="arcsec")
        bound = ConstraintBound("encoder", value, _ensemble_bound(t, value))
    elif not in_obj:
        raise t.error(
            "max", "missing", "bound the RMS with max = <arcsec>, or set in_objective = true"
        )
    else:
        t._used.add("ensemble")
    t.reject_unknown()
    return _Encoder(bound, bits, motor, in_obj)


def read_constraints(root: Fields, spec_dir: Path) -> ConstraintsSpec | None:
    """The optional ``[constraints]`` table of a tuning spec (None when absent).

    Parameters
    ----------
    root : Fields
        The spec file's root table.
    spec_dir : Path
        The spec's folder: a relative ``robust_spec`` is taken from it.
    """
    if "constraints" not in root.data:
        root._used.add("constraints")
        return None
    t = root.table("constraints")
    plants = t.integer("plants", 32)
    if plants > 256:
        raise t.error("plants", f"{plants} plants", "use 0 to 256 (the issue suggests 16-64)")
    rs = t.string("robust_spec", "")
    robust = None if not rs else (Path(rs) if Path(rs).is_absolute() else spec_dir / rs)
    seed = t.integer("seed", 1)
    corners = t.integer("corner_modes", 0)
    if corners > 32:
        raise t.error("corner_modes", f"{corners} plants", "use 0 to 32")
    grid = t.integer("grid_points", 400)
    if grid < 50:
        raise t.error("grid_points", f"{grid} points", "use 50 or more (400 by default)")
    tol = t.number("active_tol", 0.01, positive=True)
    bounds = [
        _bound(t, "modulus_margin", DEFAULT_MODULUS_MARGIN),
        _bound(t, "gain_margin", None),
        _bound(t, "phase_margin", None),
        _bound(t, "stability", 0.0),
    ]
    cg, hz = _read_controller_gain(t)
    enc = _read_encoder(t)
    t.reject_unknown()
    kept = [b for b in (*bounds, cg, enc.bound) if b is not None and not _off(b)]
    return ConstraintsSpec(
        bounds=tuple(kept),
        controller_gain_above_hz=hz,
        encoder_bits=enc.bits,
        motor_bits=enc.motor_bits,
        encoder_in_objective=enc.in_objective,
        plants=plants,
        robust_spec=robust,
        seed=seed,
        corner_modes=corners,
        grid_points=grid,
        active_tol=tol,
    )


def _off(b: ConstraintBound) -> bool:
    """A margin bounded at 0 is switched off (stability stays: it is never off)."""
    return (
        b.name in ("modulus_margin", "gain_margin", "phase_margin")
        and b.nominal == 0.0
        and not b.ensemble
    )


def constraints_from_dict(d: Mapping[str, Any]) -> ConstraintsSpec:
    """The inverse of :meth:`ConstraintsSpec.to_dict` (without the robust spec's path)."""
    bounds = tuple(
        ConstraintBound(
            name, float(b["nominal"]), None if b["ensemble"] is None else float(b["ensemble"])
        )
        for name, b in d["bounds"].items()
    )
    keep = {k: d[k] for k in d if k != "bounds"}
    return ConstraintsSpec(bounds=bounds, **keep)


# ------------------------------------------------------------------------ Pareto fronts


@dataclass(frozen=True)
class ParetoSpec:
    """The ``[pareto]`` table: the points ``lct-opt tune --pareto`` traces.

    Attributes
    ----------
    modulus_margins : tuple of float
        Modulus-margin bounds, 1: one tuning per value (nominal and ensemble bound alike).
    encoder_bits : tuple of int
        Antenna encoder resolutions, bits per revolution: one tuning per value, with the
        quantisation noise in the objective.
    global_evals : int
        Evaluations of each point's global stage (0: the spec's own).
    """

    modulus_margins: tuple[float, ...] = (0.3, 0.4, 0.5, 0.6, 0.7)
    encoder_bits: tuple[int, ...] = (16, 18, 20, 22, 24)
    global_evals: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "modulus_margins": list(self.modulus_margins),
            "encoder_bits": list(self.encoder_bits),
            "global_evals": self.global_evals,
        }


def _number_list(t: Fields, key: str, default: tuple, integer: bool) -> tuple:
    t._used.add(key)
    if key not in t.data:
        return default
    val = t.data[key]
    ok_type = int if integer else (int, float)
    if (
        not isinstance(val, list)
        or not val
        or not all(isinstance(x, ok_type) and not isinstance(x, bool) for x in val)
    ):
        kind = "integers" if integer else "numbers"
        raise t.error(
            key,
            f"expected a non-empty list of {kind}, got {val!r}",
            f"write e.g. {key} = {list(default)}",
        )
    return tuple(int(x) if integer else float(x) for x in val)


def read_pareto(root: Fields) -> ParetoSpec | None:
    """The optional ``[pareto]`` table (None when absent: ``--pareto`` uses the defaults)."""
    if "pareto" not in root.data:
        root._used.add("pareto")
        return None
    t = root.table("pareto")
    mm = _number_list(t, "modulus_margins", ParetoSpec.modulus_margins, False)
    if not all(0.0 < m <= 1.0 for m in mm):
        raise t.error("modulus_margins", f"{list(mm)}", "give margins in (0, 1]")
    bits = _number_list(t, "encoder_bits", ParetoSpec.encoder_bits, True)
    if not all(8 <= b <= 40 for b in bits):
        raise t.error("encoder_bits", f"{list(bits)}", "give 8 to 40 bits per revolution")
    evals = t.integer("global_evals", 0)
    t.reject_unknown()
    return ParetoSpec(tuple(sorted(mm)), tuple(sorted(bits)), evals)
