"""Tuning specs (TOML): which parameters, bounds and scales, objective, optimiser, seeds.

Owns the typed spec and its validating loader; no optimisation here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from lct_opt.controllers.catalog import CONTROLLER_NAMES, Controller
from lct_opt.controllers.parameters import PLAUSIBLE, POSITIVE, TUNABLE, UNITS
from lct_opt.io import resources
from lct_opt.io.toml import Fields, file_sha256, load_toml
from lct_opt.tuning.constraint_spec import (
    ConstraintsSpec,
    ParetoSpec,
    read_constraints,
    read_pareto,
)
from lct_opt.tuning.hinf_cotune import (
    WEIGHT_NAMES,
    WEIGHT_UNITS,
    HinfSpec,
    check_weight_bounds,
    read_hinf,
)

DEFAULT_SPEC_FILE = resources.data_file("tuning", "dob_cpc")
OBJECTIVES = ("mean", "worst", "stationary", "robust-mean", "robust-p90")
"""Simulated mean over seeds, worst scenario, exact stationary RMS, and the mean or p90 over
sampled plants (lct_opt.analysis.robust, with the exact stationary RMS per plant)."""
MODEL_OBJECTIVES = ("stationary", "robust-mean", "robust-p90")
"""Objectives computed without simulation: the global stage only (no IPOPT polish)."""
OPTIMIZERS = ("two-stage", "ipopt", "cma", "de")
MAX_SEEDS = 10_000
"""Most seeds a seed list may hold (the memory limit may refuse fewer)."""
MAX_EVALS = 1_000_000
"""Largest evaluation or iteration budget of the optimiser."""


@dataclass(frozen=True)
class ParamSpec:
    """One tuned parameter.

    Attributes
    ----------
    name : str
        A :data:`lct_opt.controllers.parameters.TUNABLE` name, or an H-inf weight quantity of
        :data:`lct_opt.tuning.hinf_cotune.WEIGHT_NAMES`.
    lower, upper : float
        Bounds, in the parameter's unit (:data:`lct_opt.controllers.parameters.UNITS`).
    scale : str
        ``"log"`` or ``"linear"``: how the optimiser sees the parameter.
    """

    name: str
    lower: float
    upper: float
    scale: str = "linear"

    def to_unit(self, value: float) -> float:
        """Map a value into [0, 1] (the optimisers' coordinates)."""
        if self.scale == "log":
            return (math.log(value) - math.log(self.lower)) / (
                math.log(self.upper) - math.log(self.lower)
            )
        return (value - self.lower) / (self.upper - self.lower)

    def from_unit(self, u: float) -> float:
        u = min(max(u, 0.0), 1.0)
        if self.scale == "log":
            return math.exp(
                math.log(self.lower) + u * (math.log(self.upper) - math.log(self.lower))
            )
        return self.lower + u * (self.upper - self.lower)

    def dvalue_du(self, u: float) -> float:
        """Derivative of :meth:`from_unit`."""
        if self.scale == "log":
            return self.from_unit(u) * (math.log(self.upper) - math.log(self.lower))
        return self.upper - self.lower


@dataclass(frozen=True)
class OptimizerSpec:
    """Optimiser settings.

    Attributes
    ----------
    method : str
        ``"two-stage"`` (CMA-ES then IPOPT polish), ``"ipopt"``, ``"cma"`` or ``"de"``.
    global_evals : int
        Objective evaluations of the global stage.
    popsize : int
        CMA-ES population (0: its default).
    sigma0 : float
        CMA-ES initial step in the unit box.
    ipopt_iter : int
        IPOPT iteration limit.
    ipopt_evals : int
        Budget of objective-and-gradient evaluations of the IPOPT stage (deterministic, unlike
        a time limit); the best point seen is kept when it runs out.
    smooth_eps : float
        CSP sigmoid width for the gradient phase, deg.
    smooth_rel : float
        Cap of the sigmoid width relative to delta_h: eps = min(smooth_eps, smooth_rel delta_h).
    polish_switch : str
        ``"exact"``: the IPOPT stage keeps the exact switch and holds delta_h (which alone
        moves the switch time) at the global stage's value; ``"smooth"``: the sigmoid switch,
        with delta_h polished too. Blending the H-inf and P commands across the sigmoid can
        destabilise the loop for high-gain sets, so "exact" is the default.
    seed : int
        Seed of the global optimiser, >= 1 (CMA-ES reads 0 as "seed from the clock", so 0 is
        refused: every run of a spec gives the same gain set, and the provenance records
        this seed).
    polish_stationary : bool
        Let IPOPT polish the ``stationary`` objective with its exact gradient (adjoint
        Lyapunov equations). Always on for a spec with ``[constraints]``; off by default
        otherwise, where the global stage's best is kept.
    """

    method: str = "two-stage"
    global_evals: int = 240
    popsize: int = 0
    sigma0: float = 0.25
    ipopt_iter: int = 30
    ipopt_evals: int = 60
    smooth_eps: float = 0.02
    smooth_rel: float = 0.25
    polish_switch: str = "exact"
    seed: int = 1
    polish_stationary: bool = False


@dataclass(frozen=True)
class Penalties:
    """Optional penalty weights added to the objective (arcsec per unit).

    Attributes
    ----------
    peak_u : float
        Per V of peak |u_c| in the window.
    sat_time : float
        Per unit fraction of the window spent saturated.
    settling : float
        Per s of switch time after the step.
    """

    peak_u: float = 0.0
    sat_time: float = 0.0
    settling: float = 0.0

    @property
    def any(self) -> bool:
        return self.peak_u > 0 or self.sat_time > 0 or self.settling > 0


@dataclass(frozen=True)
class SamplingSpec:
    """Controller rate and sensors for tuning (see :class:`lct_opt.loop.structure.Sampling`).

    Attributes
    ----------
    rate_hz : float or None
        Controller rate, Hz (None: the plant step).
    delay : int
        Measurement delay, controller periods.
    bits_A, bits_m : int
        Encoder bits per revolution, antenna and motor (0: ideal).
    diff_velocity : bool
        Antenna rate from differenced encoder angles.
    """

    rate_hz: float | None = None
    delay: int = 0
    bits_A: int = 0
    bits_m: int = 0
    diff_velocity: bool = False

    def sampling(self, dt: float):
        from lct_opt.loop.structure import Sampling

        return Sampling.at_rate(
            self.rate_hz, dt, self.delay, self.bits_A, self.bits_m, self.diff_velocity
        )


@dataclass(frozen=True)
class TuningSpec:
    """A tuning problem.

    Attributes
    ----------
    controller : str
    params : tuple of ParamSpec
    objective : str
        ``"mean"``: mean RMS over training seeds (per scenario, or averaged over scenarios);
        ``"worst"``: the worst scenario's mean RMS (min-max, for ``--robust``);
        ``"stationary"``: the exact stationary RMS (no seeds); ``"robust-mean"`` and
        ``"robust-p90"``: its mean or p90 over the plants of ``robust_spec``. The last three
        run the global stage only; every reported number is still simulated.
    robust_spec : Path or None
        Robustness spec for the robust objectives (default: the shipped ``robust``).
    train_seeds, heldout_seeds : tuple of int
    optimizer : OptimizerSpec
    penalties : Penalties
    sampling : SamplingSpec
        Controller rate and sensors (``[sampling]`` table; ideal by default).
    path : Path or None
    hash : str
        SHA-256 of the spec file.
    constraints : ConstraintsSpec or None
        Hard robustness constraints (``[constraints]`` table), see
        :mod:`lct_opt.tuning.constraint_spec`.
    hinf : HinfSpec or None
        Synthesis of co-tuned H-inf weights (``[hinf]`` table; needed when weights are tuned).
    pareto : ParetoSpec or None
        The points of ``lct-opt tune --pareto`` (``[pareto]`` table).
    """

    controller: str
    params: tuple[ParamSpec, ...]
    objective: str = "mean"
    train_seeds: tuple[int, ...] = (0, 1, 2, 3)
    heldout_seeds: tuple[int, ...] = (100, 101, 102, 103)
    optimizer: OptimizerSpec = field(default_factory=OptimizerSpec)
    penalties: Penalties = field(default_factory=Penalties)
    sampling: SamplingSpec = field(default_factory=SamplingSpec)
    robust_spec: Path | None = None
    path: Path | None = None
    hash: str = ""
    constraints: ConstraintsSpec | None = None
    hinf: HinfSpec | None = None
    pareto: ParetoSpec | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @property
    def weight_names(self) -> tuple[str, ...]:
        """The tuned H-inf weight quantities (empty without co-tuning)."""
        return tuple(n for n in self.names if n in WEIGHT_NAMES)

    @property
    def polishes_stationary(self) -> bool:
        """IPOPT polishes the stationary objective (``[constraints]`` or the option)."""
        return self.constraints is not None or self.optimizer.polish_stationary


def _seeds(tab: Fields, key: str, default: tuple[int, ...]) -> tuple[int, ...]:
    tab._used.add(key)
    if key not in tab.data:
        return default
    val = tab.data[key]
    if (
        not isinstance(val, list)
        or not val
        or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in val)
    ):
        raise tab.error(
            key,
            f"expected a non-empty list of integers >= 0, got {val!r}",
            f"write e.g. {key} = [0, 1, 2, 3]",
        )
    if len(set(val)) != len(val):
        dup = sorted({s for s in val if val.count(s) > 1})
        raise tab.error(key, f"repeats seeds {dup}", "list each seed once")
    if len(val) > MAX_SEEDS:
        raise tab.error(key, f"has {len(val)} seeds, more than {MAX_SEEDS}", "use fewer seeds")
    return tuple(val)


def read_sampling(root: Fields, dt: float | None = None) -> SamplingSpec:
    """The optional ``[sampling]`` table of a spec file (tuning or sweep).

    Parameters
    ----------
    root : Fields
        The file's root table.
    dt : float, optional
        Plant step, s; when given, the rate must be a whole number of steps.
    """
    from lct_opt.io.limits import max_delay

    stab = root.table("sampling", required=False)
    rate = stab.number("rate_hz", positive=True, unit="Hz") if "rate_hz" in stab.data else None
    delay = stab.integer("delay", 0)
    if delay > max_delay():
        raise stab.error(
            "delay",
            f"{delay} controller periods is above the delay limit of {max_delay()}",
            f"give a delay <= {max_delay()} (or raise $LCT_OPT_MAX_DELAY)",
        )
    bits = {k: stab.integer(k, 0) for k in ("bits_A", "bits_m")}
    for k, b in bits.items():
        if b > 64:
            raise stab.error(k, f"{b} bits is above 64", "give 0 (ideal) to 64 bits")
    smp = SamplingSpec(
        rate, delay, bits["bits_A"], bits["bits_m"], stab.boolean("diff_velocity", False)
    )
    stab.reject_unknown()
    if dt is not None:
        check_sampling(smp, dt, root.path)
    return smp


def check_sampling(smp: SamplingSpec, dt: float, path: Path | None) -> None:
    """Refuse a ``[sampling]`` table whose rate is not a whole number of plant steps ``dt``
    (s), naming the file and the field."""
    from lct_opt.io.errors import ConfigError

    try:
        smp.sampling(dt)
    except ValueError as exc:
        raise ConfigError(
            path,
            "sampling.rate_hz",
            f"{exc} (plant step {dt:g} s)",
            f"choose a rate that divides the plant rate {1 / dt:g} Hz",
        ) from exc


def load_tuning_spec(path: str | Path | None = None) -> TuningSpec:
    """Load and validate a tuning spec; errors name the file, the field and the fix."""
    p = DEFAULT_SPEC_FILE if path is None else resources.resolve(path, "tuning", "tuning spec")
    root = Fields(load_toml(p), p)
    tune = _read_tune(root, p)
    params = _read_params(root)
    opt = _read_optimizer(root)
    penalties = _read_penalties(root)
    smp = read_sampling(root)
    constraints = read_constraints(root, p.parent)
    hinf = read_hinf(root, p.parent)
    pareto = read_pareto(root)
    root.reject_unknown()
    spec = TuningSpec(
        tune.controller,
        params,
        tune.objective,
        tune.train_seeds,
        tune.heldout_seeds,
        opt,
        penalties,
        smp,
        tune.robust_spec,
        p,
        file_sha256(p),
        constraints,
        hinf,
        pareto,
    )
    _check_combination(root, spec)
    return spec


def _check_combination(root: Fields, spec: TuningSpec) -> None:
    """What the tables allow only together: weights need an H-inf controller and ``[hinf]``;
    constraints and the encoder objective need ideal sampling and a linear-loop objective."""
    if spec.weight_names and not Controller(spec.controller).uses_hinf:
        raise root.error(
            "params",
            f"{spec.controller} has no H-inf controller to re-synthesise",
            "tune gains only",
        )
    if spec.weight_names and spec.hinf is None:
        raise root.error("hinf", "missing table: weights are tuned", "add an [hinf] table")
    c = spec.constraints
    if c is not None and spec.sampling != SamplingSpec():
        raise root.error(
            "constraints",
            "the constraints are evaluated on the linear loop at the plant step",
            "remove the [sampling] table or the [constraints] table",
        )
    if c is not None and c.encoder_in_objective and spec.objective != "stationary":
        raise root.error(
            "constraints.encoder.in_objective",
            f"the quantisation noise joins the stationary objective, not {spec.objective!r}",
            'use objective = "stationary"',
        )


@dataclass(frozen=True)
class _TuneTable:
    """The ``[tune]`` table of a spec file (fields as in :class:`TuningSpec`)."""

    controller: str
    objective: str
    train_seeds: tuple[int, ...]
    heldout_seeds: tuple[int, ...]
    robust_spec: Path | None


def _read_tune(root: Fields, p: Path) -> _TuneTable:
    """The ``[tune]`` table; a relative ``robust_spec`` is taken from the spec's folder ``p``."""
    tune = root.table("tune")
    controller = tune.string("controller", "hinf+lqrdob", CONTROLLER_NAMES)
    objective = tune.string("objective", "mean", OBJECTIVES)
    train = _seeds(tune, "train_seeds", (0, 1, 2, 3))
    held = _seeds(tune, "heldout_seeds", (100, 101, 102, 103))
    rspec = tune.string("robust_spec", "")
    robust_path = (
        (p.parent / rspec)
        if rspec and not Path(rspec).is_absolute()
        else (Path(rspec) if rspec else None)
    )
    if set(train) & set(held):
        raise tune.error(
            "heldout_seeds",
            f"shares seeds {sorted(set(train) & set(held))} with train_seeds",
            "use disjoint seed sets",
        )
    tune.reject_unknown()
    return _TuneTable(controller, objective, train, held, robust_path)


def _read_params(root: Fields) -> tuple[ParamSpec, ...]:
    """The ``[params.NAME]`` tables, in file order; at least one."""
    ptab = root.table("params")
    params = []
    for name in ptab.data:
        if name in WEIGHT_NAMES:
            params.append(_read_weight_param(ptab.table(name), name))
            continue
        if name not in TUNABLE:
            raise ptab.error(
                name, "unknown parameter", f"use one of {', '.join(TUNABLE + WEIGHT_NAMES)}"
            )
        params.append(_read_param(ptab.table(name), name))
    ptab.reject_unknown()
    if not params:
        raise ptab.error("<table>", "no parameters to tune", "add at least one [params.NAME]")
    return tuple(params)


def _read_param(t: Fields, name: str) -> ParamSpec:
    """One ``[params.NAME]`` table: bounds in the parameter's unit and the scale."""
    scale = t.string("scale", "log" if name in POSITIVE else "linear", ("log", "linear"))
    lo = t.number("lower", unit=UNITS[name])
    hi = t.number("upper", unit=UNITS[name])
    if hi <= lo:
        raise t.error(
            "upper",
            f"bounds reversed or empty: lower = {lo}, upper = {hi}",
            "make lower < upper",
        )
    if name in POSITIVE and lo <= 0:
        what = "a negative time constant" if name == "lam" else "a non-positive value"
        raise t.error(
            "lower", f"{lo} allows {what} for {name} ({UNITS[name]})", "give a lower bound > 0"
        )
    if name == "delta_h" and lo < 0:
        raise t.error("lower", f"{lo} deg is negative", "give a lower bound >= 0 deg")
    if scale == "log" and lo <= 0:
        raise t.error("scale", "log scale needs lower > 0", 'use scale = "linear"')
    plo, phi = PLAUSIBLE[name]
    for key, v in (("lower", lo), ("upper", hi)):
        if not plo <= v <= phi:
            raise t.error(
                key,
                f"{v:g} {UNITS[name]} is outside the plausible range [{plo:g}, {phi:g}] of "
                f"{name}, where the optimiser could not move",
                "give bounds inside that range",
            )
    t.reject_unknown()
    return ParamSpec(name, lo, hi, scale)


def _read_weight_param(t: Fields, name: str) -> ParamSpec:
    """One ``[params.W*]`` table: an H-inf weight quantity, bounds in its unit."""
    scale = t.string("scale", "log", ("log", "linear"))
    lo = t.number("lower", positive=True, unit=WEIGHT_UNITS[name])
    hi = t.number("upper", positive=True, unit=WEIGHT_UNITS[name])
    if hi <= lo:
        raise t.error("upper", f"bounds reversed or empty: {lo}, {hi}", "make lower < upper")
    why = check_weight_bounds(name, lo, hi)
    if why:
        raise t.error("lower", why, "narrow the bounds")
    t.reject_unknown()
    return ParamSpec(name, lo, hi, scale)


def _read_optimizer(root: Fields) -> OptimizerSpec:
    """The optional ``[optimizer]`` table (defaults of :class:`OptimizerSpec`)."""
    otab = root.table("optimizer", required=False)
    for key in ("global_evals", "ipopt_iter", "ipopt_evals", "popsize"):
        if otab.integer(key, 0) > MAX_EVALS:
            raise otab.error(key, f"above {MAX_EVALS}", f"give at most {MAX_EVALS}")
    if otab.integer("popsize", 0) == 1:
        raise otab.error(
            "popsize", "a population of 1 cannot rank candidates", "give 0 (default) or >= 2"
        )
    if otab.integer("seed", 1) == 0:
        raise otab.error(
            "seed",
            "0 makes CMA-ES seed itself from the clock, so runs would differ",
            "give a seed >= 1",
        )
    opt = OptimizerSpec(
        method=otab.string("method", "two-stage", OPTIMIZERS),
        global_evals=otab.integer("global_evals", 240),
        popsize=otab.integer("popsize", 0),
        sigma0=_sigma0(otab),
        ipopt_iter=otab.integer("ipopt_iter", 30),
        ipopt_evals=otab.integer("ipopt_evals", 60),
        smooth_eps=otab.number("smooth_eps", 0.02, positive=True, unit="deg"),
        smooth_rel=otab.number("smooth_rel", 0.25, positive=True),
        polish_switch=otab.string("polish_switch", "exact", ("exact", "smooth")),
        seed=otab.integer("seed", 1),
        polish_stationary=otab.boolean("polish_stationary", False),
    )
    otab.reject_unknown()
    return opt


def _sigma0(otab: Fields) -> float:
    """CMA-ES's initial step in the unit box: in (0, 1]."""
    v = otab.number("sigma0", 0.25, positive=True)
    if v > 1.0:
        raise otab.error("sigma0", f"{v:g} is wider than the unit box", "give 0 < sigma0 <= 1")
    return v


def _read_penalties(root: Fields) -> Penalties:
    """The optional ``[penalties]`` table, arcsec per unit of each penalised quantity."""
    pen = root.table("penalties", required=False)
    penalties = Penalties(
        peak_u=pen.number("peak_u", 0.0, nonneg=True, unit="arcsec/V"),
        sat_time=pen.number("sat_time", 0.0, nonneg=True, unit="arcsec"),
        settling=pen.number("settling", 0.0, nonneg=True, unit="arcsec/s"),
    )
    pen.reject_unknown()
    return penalties
