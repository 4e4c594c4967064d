"""Robustness specs: the typed parameter ranges of a plant Monte Carlo and their TOML loader.

Owns the spec file format (the shipped ``robust``) and its validation; errors name the file,
the field and the fix. Must not sample, simulate or know the loop: lct_opt.analysis.robust
does that.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.io import resources
from lct_opt.io.toml import Fields, load_toml
from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.model.params import PlantParams

__all__ = [
    "DEFAULT_ROBUST_FILE",
    "PLANT_FIELDS",
    "ExtraModeSpec",
    "ParamRange",
    "RobustSpec",
    "load_robust_spec",
]

DEFAULT_ROBUST_FILE = resources.data_file("tuning", "robust")
"""The shipped robustness spec."""

PLANT_FIELDS = tuple(f.name for f in dataclasses.fields(PlantParams))
"""Plant parameters a range may name, in the order their uniform draws are made."""

_NONNEG = ("D_m",)
"""Plant parameters allowed to be 0 (all others must stay > 0)."""


@dataclass(frozen=True)
class ParamRange:
    """Uniform range of one plant parameter.

    ``kind = "relative"``: ``value = nominal (1 + spread (2u - 1))``, u ~ U(0, 1), i.e.
    nominal +- spread (a fraction); ``kind = "absolute"``: ``value = low + (high - low) u``.
    A zero-width range returns the nominal (relative) or ``low`` (absolute) value exactly.

    Attributes
    ----------
    name : str
        A field of :class:`lct_opt.model.params.PlantParams`.
    kind : str
        ``"relative"`` or ``"absolute"``.
    spread : float
        Relative half-width, 1, in [0, 1) (relative ranges; 0 for absolute ones).
    low, high : float
        Bounds in the parameter's SI unit (absolute ranges; NaN for relative ones).
    source : str
        Where the range comes from.
    """

    name: str
    kind: str
    spread: float = 0.0
    low: float = math.nan
    high: float = math.nan
    source: str = ""

    def __post_init__(self) -> None:
        if self.name not in PLANT_FIELDS:
            raise ValueError(f"unknown plant parameter {self.name!r}")
        if self.kind not in ("relative", "absolute"):
            raise ValueError("kind must be 'relative' or 'absolute'")
        if self.kind == "relative" and not 0.0 <= self.spread < 1.0:
            raise ValueError(f"{self.name}: relative spread must be in [0, 1)")
        if self.kind == "absolute":
            if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
                raise ValueError(f"{self.name}: need finite low <= high")
            floor_ok = self.low >= 0 if self.name in _NONNEG else self.low > 0
            if not floor_ok:
                raise ValueError(f"{self.name}: low must be > 0 (>= 0 for D_m)")

    @property
    def degenerate(self) -> bool:
        """The range has zero width."""
        return self.spread == 0.0 if self.kind == "relative" else self.low == self.high

    def value(self, nominal: float, u: float) -> float:
        """The sampled value for a uniform draw ``u`` in [0, 1), parameter's SI unit."""
        if self.kind == "relative":
            if self.spread == 0.0:
                return nominal
            return nominal * (1.0 + self.spread * (2.0 * u - 1.0))
        if self.low == self.high:
            return self.low
        return self.low + (self.high - self.low) * u


@dataclass(frozen=True)
class ExtraModeSpec:
    """A second, unmodelled reflector mode of the true plant (the controller never sees it).

    The true plant gets two states [theta_3, omega_3] driven by the rigid body like the
    modelled mode, ``ddtheta_3 = omega_3^2 (theta_1 - theta_3) + 2 zeta_3 omega_3 (dtheta_1 -
    dtheta_3)``, and the pointing angle becomes ``theta_A = theta_2 + phi (theta_3 - theta_1)``
    (likewise omega_A): phi is the modal participation of the mode in the pointing, 0 leaves
    the plant unchanged and the DC behaviour never changes. Each is drawn uniformly.

    Attributes
    ----------
    enabled : bool
    f_hz : tuple of float
        (low, high) mode frequency, Hz.
    zeta : tuple of float
        (low, high) damping ratio, 1.
    participation : tuple of float
        (low, high) phi, 1.
    source : str
    """

    enabled: bool = False
    f_hz: tuple[float, float] = (20.0, 30.0)
    zeta: tuple[float, float] = (0.005, 0.02)
    participation: tuple[float, float] = (0.0, 0.1)
    source: str = ""

    def __post_init__(self) -> None:
        for name, (lo, hi), lo_ok in (
            ("f_hz", self.f_hz, lambda v: v > 0),
            ("zeta", self.zeta, lambda v: 0 < v < 1),
            ("participation", self.participation, lambda v: 0 <= v <= 1),
        ):
            if not (lo <= hi and lo_ok(lo) and lo_ok(hi)):
                raise ValueError(f"extra_mode.{name}: need low <= high within the valid range")


@dataclass(frozen=True)
class RobustSpec:
    """A plant Monte Carlo: what to sample, how many, and how to score each plant.

    Attributes
    ----------
    name : str
    samples : int
        Sampled plants.
    seed : int
        Base seed: plant i uses ``numpy.random.default_rng(SeedSequence([seed, i]))``.
    batch : int
        Plants per executor task.
    scenarios : tuple of str
        Scenario names or files each plant is scored on.
    seeds : tuple of int
        Wind run seeds per scenario.
    simulate : bool
        Run the compiled simulator (with saturation and switching) besides the exact
        stationary RMS.
    torque : str
        Torque model of the stationary RMS (``linear`` or ``quadratic``).
    requirement_arcsec : float
        Pass threshold on the RMS, arcsec.
    controllers : tuple of str
        Controllers evaluated for a TOML gain set (a JSON gain set names its own).
    ranges : tuple of ParamRange
    extra_mode : ExtraModeSpec
    path : Path or None
    """

    name: str
    samples: int
    seed: int
    batch: int
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    simulate: bool
    torque: str
    requirement_arcsec: float
    controllers: tuple[str, ...]
    ranges: tuple[ParamRange, ...]
    extra_mode: ExtraModeSpec = field(default_factory=ExtraModeSpec)
    path: Path | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.samples < 1 or self.batch < 1:
            raise ValueError("samples and batch must be >= 1")
        if not self.scenarios or not self.seeds:
            raise ValueError("need at least one scenario and one seed")
        names = [r.name for r in self.ranges]
        if len(set(names)) != len(names):
            raise ValueError("a parameter has two ranges")

    @property
    def hash(self) -> str:
        """SHA-256 of the spec's values (provenance)."""
        d = dataclasses.asdict(self)
        d.pop("path")
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()

    def range_of(self, name: str) -> ParamRange | None:
        for r in self.ranges:
            if r.name == name:
                return r
        return None

    def without_spread(self) -> RobustSpec:
        """Every range degenerate at the nominal value and no extra mode (a sanity check)."""
        return dataclasses.replace(
            self,
            ranges=tuple(
                ParamRange(r.name, "relative", 0.0, source="zero spread") for r in self.ranges
            ),
            extra_mode=dataclasses.replace(self.extra_mode, enabled=False),
        )

    def with_samples(self, n: int) -> RobustSpec:
        """Copy with another sample count (the first n plants are the same for every n)."""
        return dataclasses.replace(self, samples=int(n))


def _pair(tab: Fields, key: str, unit: str) -> tuple[float, float]:
    sub = tab.table(key)
    lo = sub.number("low", unit=unit)
    hi = sub.number("high", unit=unit)
    if hi < lo:
        raise sub.error("high", f"{hi} is below low = {lo}", "make low <= high")
    sub.reject_unknown()
    return lo, hi


def _raw(tab: Fields, key: str, default: list) -> object:
    """A raw value (Fields has no list accessor), its key marked used; ``default`` if absent."""
    tab._used.add(key)
    return tab.data.get(key, default)


def _read_meta(root: Fields) -> str:
    """``[meta]``: the spec's name (schema 1)."""
    meta = root.table("meta")
    name = meta.string("name")
    schema = meta.integer("schema")
    if schema != 1:
        raise meta.error("schema", f"unsupported schema {schema}", "use schema = 1")
    meta.string("description", default="")
    meta.reject_unknown()
    return name


@dataclass(frozen=True)
class _Sampling:
    """The ``[sampling]`` table (see :class:`RobustSpec`)."""

    samples: int
    seed: int
    batch: int


def _read_sampling(root: Fields) -> _Sampling:
    smp = root.table("sampling")
    samples = smp.integer("samples")
    if samples < 1:
        raise smp.error("samples", "must be >= 1", "sample at least one plant")
    seed = smp.integer("seed")
    batch = smp.integer("batch", default=8)
    if batch < 1:
        raise smp.error("batch", "must be >= 1", "put at least one plant in a task")
    smp.reject_unknown()
    return _Sampling(samples, seed, batch)


@dataclass(frozen=True)
class _Evaluation:
    """The ``[evaluation]`` table (see :class:`RobustSpec`)."""

    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    simulate: bool
    torque: str
    requirement_arcsec: float
    controllers: tuple[str, ...]


def _is_seed(s: object) -> bool:
    return isinstance(s, int) and not isinstance(s, bool) and s >= 0


def _read_evaluation(root: Fields) -> _Evaluation:
    ev = root.table("evaluation")
    scen = _raw(ev, "scenarios", ["v15-a6"])
    if not (isinstance(scen, list) and scen and all(isinstance(s, str) for s in scen)):
        raise ev.error(
            "scenarios",
            f"expected a non-empty list of names, got {scen!r}",
            'write e.g. scenarios = ["v15-a6"]',
        )
    seeds = _raw(ev, "seeds", [0])
    if not (isinstance(seeds, list) and seeds and all(_is_seed(s) for s in seeds)):
        raise ev.error(
            "seeds",
            f"expected a non-empty list of integers >= 0, got {seeds!r}",
            "write e.g. seeds = [0, 1]",
        )
    simulate = ev.boolean("simulate", True)
    torque = ev.string("torque", default="linear", choices=("linear", "quadratic"))
    req = ev.number("requirement_arcsec", default=REQUIREMENT_ARCSEC, positive=True, unit="arcsec")
    ctrls = _raw(ev, "controllers", list(CONTROLLER_NAMES))
    if not (isinstance(ctrls, list) and ctrls and all(c in CONTROLLER_NAMES for c in ctrls)):
        raise ev.error(
            "controllers",
            f"expected a list of controller names, got {ctrls!r}",
            f"use names from {', '.join(CONTROLLER_NAMES)}",
        )
    ev.reject_unknown()
    return _Evaluation(tuple(scen), tuple(seeds), simulate, torque, req, tuple(ctrls))


def _read_range(sub: Fields, key: str) -> ParamRange:
    """One ``[ranges.<parameter>]`` table: ``relative = fraction`` or ``low`` and ``high``."""
    for k in sub.data:
        if k not in ("relative", "low", "high", "source"):
            raise sub.error(
                k, "unknown field", "give relative = fraction, or low and high (and source)"
            )
    src = sub.string("source", default="")
    if "relative" in sub.data:
        spread = sub.number("relative", nonneg=True, unit="1 (fraction)")
        if spread >= 1.0:
            raise sub.error(
                "relative",
                f"{spread} would allow a non-positive value",
                "give a fraction below 1 (0.2 for +-20 %)",
            )
        if "low" in sub.data or "high" in sub.data:
            raise sub.error(
                "relative",
                "both relative and low/high given",
                "give either relative = fraction or low and high",
            )
        rng = ParamRange(key, "relative", spread, source=src)
    else:
        lo = sub.number("low")
        hi = sub.number("high")
        if hi < lo:
            raise sub.error("high", f"{hi} is below low = {lo}", "make low <= high")
        try:
            rng = ParamRange(key, "absolute", 0.0, lo, hi, src)
        except ValueError as exc:
            raise sub.error("low", str(exc), "give a positive range") from exc
    sub.reject_unknown()
    return rng


def _read_ranges(root: Fields) -> tuple[ParamRange, ...]:
    """``[ranges]``: one sub-table per plant parameter, in file order."""
    rt = root.table("ranges")
    ranges: list[ParamRange] = []
    for key in list(rt.data):
        if key not in PLANT_FIELDS:
            raise rt.error(key, "not a plant parameter", f"use one of {', '.join(PLANT_FIELDS)}")
        ranges.append(_read_range(rt.table(key), key))
    rt.reject_unknown()
    return tuple(ranges)


def _read_extra_mode(root: Fields) -> ExtraModeSpec:
    """``[extra_mode]`` (optional): the unmodelled mode's ranges; disabled when absent."""
    em = root.table("extra_mode", required=False)
    if not em.data:
        return ExtraModeSpec(enabled=False)
    enabled = em.boolean("enabled", True)
    f = _pair(em, "f_hz", "Hz")
    z = _pair(em, "zeta", "1")
    ph = _pair(em, "participation", "1")
    src = em.string("source", default="")
    em.reject_unknown()
    try:
        return ExtraModeSpec(enabled, f, z, ph, src)
    except ValueError as exc:
        field_name = str(exc).split(":", 1)[0]
        raise em.error(
            field_name.split(".")[-1],
            str(exc),
            "f_hz > 0, 0 < zeta < 1, 0 <= participation <= 1",
        ) from exc


def load_robust_spec(path: str | Path | None = None) -> RobustSpec:
    """Load a robustness spec (TOML); the shipped ``tuning/robust.toml`` by default.

    Raises
    ------
    ConfigError
        Naming the file and the field for any malformed entry.
    """
    p = DEFAULT_ROBUST_FILE if path is None else resources.resolve(path, "tuning", "robust spec")
    root = Fields(load_toml(p), p)
    name = _read_meta(root)
    smp = _read_sampling(root)
    ev = _read_evaluation(root)
    ranges = _read_ranges(root)
    extra = _read_extra_mode(root)
    root.reject_unknown()
    return RobustSpec(
        name=name,
        samples=smp.samples,
        seed=smp.seed,
        batch=smp.batch,
        scenarios=ev.scenarios,
        seeds=ev.seeds,
        simulate=ev.simulate,
        torque=ev.torque,
        requirement_arcsec=ev.requirement_arcsec,
        controllers=ev.controllers,
        ranges=ranges,
        extra_mode=extra,
        path=p,
    )
