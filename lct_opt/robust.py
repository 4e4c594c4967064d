"""Robustness Monte Carlo: sampled true plants against controllers built on the nominal model.

Owns sampling plants from a :class:`~lct_opt.robust_spec.RobustSpec`, the true plant with an
unmodelled second reflector mode (9 states), scoring each plant (linear stability, exact
stationary RMS, simulated RMS), the statistics, a robust tuning objective and the report.
Must not tune; the spec format belongs to lct_opt.robust_spec.

What runs on which plant
------------------------
The controllers always keep the nominal model: ``setup.inputs(model, scenario,
true_plant=sampled, plant_mats=...)`` changes only the simulated plant. When the spec samples
the unmodelled mode (``[extra_mode]``), the 9-state true plant built here
(:func:`plant_with_extra_mode`) is the plant of

* the linear stability check and the exact stationary RMS (:func:`close_loop`), and
* the simulated RMS: the compiled simulator runs the loop structure with ``n_plant = 9``
  (``SampleResult.sim_has_extra_mode`` is True for those runs).

The 7-state figures (``stable_7``, ``stationary_rms_7``) stay on the sampled plant without
the mode. Without an extra mode (or with the zero-spread spec) every path runs the 7-state
structure, the same compiled code as the nominal result.

Determinism: plant i draws its uniforms from ``default_rng(SeedSequence([spec.seed, i]))``,
one per :data:`~lct_opt.robust_spec.PLANT_FIELDS` entry then three for the extra mode,
whatever ranges are active; so the first n plants are the same for every sample count,
executor and batch size, and a run gives the same numbers to the last bit.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from lct_opt.atomic import atomic_write_text
from lct_opt.closed_loop import N_PLANT, DiscretePlant
from lct_opt.executors import Executor, ExecutorOptions, make_executor
from lct_opt.model import RAD2ARCSEC, build_plant, zoh
from lct_opt.params import PlantParams
from lct_opt.robust_spec import PLANT_FIELDS, RobustSpec
from lct_opt.scenario import Scenario
from lct_opt.stationary import UNSTABLE_COST, sampled_wind, stationary_error

__all__ = [
    "STATISTICS",
    "DiscretePlant",
    "ExtraMode",
    "PlantSample",
    "RobustResult",
    "RobustStats",
    "SampleResult",
    "close_loop",
    "plant_with_extra_mode",
    "robust_objective",
    "run_robust",
    "sample_plants",
    "write_robust_report",
]

STATISTICS = ("mean", "p90", "worst")
"""Aggregates :func:`robust_objective` offers over the sampled plants."""

METRICS = ("stationary", "simulated")
"""Per-plant RMS figures: exact stationary (linear loop) or simulated (compiled simulator)."""


# ----------------------------------------------------------------------------- sampling


@dataclass(frozen=True)
class ExtraMode:
    """One unmodelled reflector mode of a sampled true plant.

    Attributes
    ----------
    f_hz : float
        Frequency, Hz.
    zeta : float
        Damping ratio, 1.
    participation : float
        phi in ``theta_A = theta_2 + phi (theta_3 - theta_1)``, 1.
    """

    f_hz: float
    zeta: float
    participation: float


@dataclass(frozen=True)
class PlantSample:
    """One sampled true plant.

    Attributes
    ----------
    index : int
        Sample number i (its seed is ``[spec.seed, i]``); -1 for the nominal plant.
    plant : PlantParams
        The 7-state parameters.
    extra_mode : ExtraMode or None
    """

    index: int
    plant: PlantParams
    extra_mode: ExtraMode | None = None

    def values(self, names: Sequence[str]) -> dict[str, float]:
        """Sampled values of the named parameters (SI units), plus the extra mode's."""
        out = {n: float(getattr(self.plant, n)) for n in names}
        if self.extra_mode is not None:
            out.update(
                {
                    "mode3_f_hz": self.extra_mode.f_hz,
                    "mode3_zeta": self.extra_mode.zeta,
                    "mode3_participation": self.extra_mode.participation,
                }
            )
        return out


def _uniform_pair(lo: float, hi: float, u: float) -> float:
    return lo if lo == hi else lo + (hi - lo) * u


def sample_plants(
    spec: RobustSpec, nominal: PlantParams, n: int | None = None
) -> list[PlantSample]:
    """Draw the spec's plants around a nominal plant.

    Parameters
    ----------
    spec : RobustSpec
    nominal : PlantParams
        The centre of relative ranges (the model file's plant).
    n : int, optional
        Number of plants; ``spec.samples`` by default.

    Returns
    -------
    list of PlantSample
        Plant i from ``default_rng(SeedSequence([spec.seed, i]))``.
    """
    count = spec.samples if n is None else int(n)
    n_u = len(PLANT_FIELDS) + 3
    out = []
    for i in range(count):
        u = np.random.default_rng(np.random.SeedSequence([spec.seed, i])).random(n_u)
        changes = {}
        for r in spec.ranges:
            j = PLANT_FIELDS.index(r.name)
            changes[r.name] = r.value(float(getattr(nominal, r.name)), float(u[j]))
        plant = nominal.replace(**changes) if changes else nominal
        mode = None
        em = spec.extra_mode
        if em.enabled:
            k = len(PLANT_FIELDS)
            mode = ExtraMode(
                _uniform_pair(*em.f_hz, float(u[k])),
                _uniform_pair(*em.zeta, float(u[k + 1])),
                _uniform_pair(*em.participation, float(u[k + 2])),
            )
        out.append(PlantSample(i, plant, mode))
    return out


# ------------------------------------------------------------------- the 9-state plant


def plant_with_extra_mode(params: PlantParams, mode: ExtraMode, dt: float) -> DiscretePlant:
    """The 9-state true plant: the 7-state plant plus an unmodelled reflector mode.

    .. math::

        \\ddot\\theta_3 = \\omega_3^2 (\\theta_1 - \\theta_3)
            + 2 \\zeta_3 \\omega_3 (\\dot\\theta_1 - \\dot\\theta_3), \\qquad
        \\theta_A = \\theta_2 + \\phi (\\theta_3 - \\theta_1)

    (and ``omega_A`` alike), states ``[7 plant states, theta_3, omega_3]``, discretised by
    exact zero-order hold. The mode is driven by the rigid body and does not react on it,
    like the modelled one (spec); ``phi = 0`` leaves every input-output map unchanged. The
    result is the simulated plant of a 9-state loop structure
    (``setup.with_plant_states(9).inputs(..., plant_mats=plant)``) as well as of
    :func:`close_loop`.

    Parameters
    ----------
    params : PlantParams
    mode : ExtraMode
    dt : float
        Step, s.

    Returns
    -------
    DiscretePlant
        :class:`lct_opt.closed_loop.DiscretePlant` with 9 states.
    """
    pm = build_plant(params)
    w3 = 2.0 * math.pi * mode.f_hz
    A = np.zeros((9, 9))
    A[:7, :7] = pm.A
    A[7, 8] = 1.0
    A[8, 3] = w3 * w3
    A[8, 4] = 2.0 * mode.zeta * w3
    A[8, 7] = -(w3 * w3)
    A[8, 8] = -2.0 * mode.zeta * w3
    B = np.vstack([np.hstack([pm.B, pm.Bd]), np.zeros((2, 2))])
    Ad, Bu, Bw = zoh(A, B, dt, split=(1, 1))
    phi = mode.participation
    Cy = np.zeros((3, 9))
    Cy[0, 5], Cy[0, 3], Cy[0, 7] = 1.0, -phi, phi
    Cy[1, 6], Cy[1, 4], Cy[1, 8] = 1.0, -phi, phi
    Cy[2, 2] = 1.0
    return DiscretePlant(Ad, Bu, Bw, Cy, dt)


def close_loop(loop, plant: DiscretePlant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Close a linearised controller around another plant (as linearize.discrete_loop does).

    Parameters
    ----------
    loop : lct_opt.linearize.DiscreteLoop
        Supplies the controller ``Ac, Bc, Cc, Dc`` (nominal-model constants).
    plant : DiscretePlant

    Returns
    -------
    A : ndarray, (n + n_c, n + n_c)
        Closed loop [x; x_c].
    Bd : ndarray, (n + n_c, 1)
        Torque input, per N m.
    Ce : ndarray, (1, n + n_c)
        State to pointing error, arcsec.
    """
    n, n_c = plant.Ad.shape[0], loop.Ac.shape[0]
    A = np.zeros((n + n_c, n + n_c))
    A[:n, :n] = plant.Ad + plant.Bu @ loop.Dc @ plant.Cy
    A[:n, n:] = plant.Bu @ loop.Cc
    A[n:, :n] = loop.Bc @ plant.Cy
    A[n:, n:] = loop.Ac
    Bd = np.vstack([plant.Bw, np.zeros((n_c, 1))])
    Ce = np.hstack([-RAD2ARCSEC * plant.Cy[:1], np.zeros((1, n_c))])
    return A, Bd, Ce


# ------------------------------------------------------------------------ evaluation


@dataclass(frozen=True)
class SampleResult:
    """Scores of one controller on one sampled plant.

    Attributes
    ----------
    index : int
        Sample number (-1: the nominal plant).
    values : dict
        Sampled parameter values, SI units (and ``mode3_*`` for the extra mode).
    stable_7 : bool
        Linear fine-tracking loop on the 7-state sampled plant stable.
    spectral_radius_7 : float
        Of that loop, 1.
    stable : bool
        Linear loop on the true plant (with the extra mode when sampled) stable.
    spectral_radius : float
        Of that loop, 1.
    stationary_rms : float
        Exact stationary RMS on the true plant, mean over scenarios, arcsec (inf if unstable).
    stationary_rms_7 : float
        The same on the 7-state plant, arcsec.
    sim_rms : tuple of float
        Simulated window RMS per (scenario, seed), scenario-major, arcsec (NaN where
        diverged; empty when the spec does not simulate).
    sim_diverged : tuple of bool
        Per (scenario, seed).
    sim_has_extra_mode : bool
        The simulated runs had the sampled extra mode in their plant (9 states); False
        when the plant has none or nothing was simulated.
    """

    index: int
    values: dict[str, float]
    stable_7: bool
    spectral_radius_7: float
    stable: bool
    spectral_radius: float
    stationary_rms: float
    stationary_rms_7: float
    sim_rms: tuple[float, ...] = ()
    sim_diverged: tuple[bool, ...] = ()
    sim_has_extra_mode: bool = False

    @property
    def simulated(self) -> bool:
        return bool(self.sim_rms)

    @property
    def sim_mean(self) -> float:
        """Mean simulated RMS over (scenario, seed), arcsec; inf if any run diverged."""
        if not self.sim_rms:
            return math.nan
        if any(self.sim_diverged):
            return math.inf
        return float(np.mean(self.sim_rms))

    def metric(self, name: str) -> float:
        """Per-plant RMS for ``"stationary"`` or ``"simulated"``, arcsec (inf: failed)."""
        if name == "stationary":
            return self.stationary_rms if self.stable else math.inf
        if name == "simulated":
            return self.sim_mean
        raise ValueError(f"metric must be one of {METRICS}")


@dataclass(frozen=True)
class _Task:
    setup: object
    model: object
    scenarios: tuple[Scenario, ...]
    seeds: tuple[int, ...]
    torque: str
    simulate: bool
    samples: tuple[PlantSample, ...]
    names: tuple[str, ...]


TRUE_PLANT_STATES = 9
"""States of the true plant with the extra mode (:func:`plant_with_extra_mode`)."""


def _evaluate_batch(task: _Task) -> list[SampleResult]:
    """Score a batch of plants (a picklable executor task)."""
    from lct_opt.experiment import wind_torque_batch
    from lct_opt.linearize import discrete_loop
    from lct_opt.simulate import SimOptions, Simulator

    setup, model = task.setup, task.model
    # The simulated setup per plant size: the 7-state plant, or the 9-state true plant with
    # the extra mode; simulators are built (compiled) on first use.
    setups = {N_PLANT: setup, TRUE_PLANT_STATES: setup.with_plant_states(TRUE_PLANT_STATES)}
    sims: dict[tuple[int, int], Simulator] = {}
    opts = SimOptions(keep_traces=False)
    winds = (
        [wind_torque_batch(sc, model, list(task.seeds)) for sc in task.scenarios]
        if task.simulate
        else []
    )
    out = []
    for smp in task.samples:
        true_plant = smp.plant
        n_p = N_PLANT if smp.extra_mode is None else TRUE_PLANT_STATES
        st7, st, rho7, rho, rms7, rms = True, True, 0.0, 0.0, [], []
        sim_rms: list[float] = []
        sim_div: list[bool] = []
        for k, sc in enumerate(task.scenarios):
            inp = setup.inputs(model, sc, true_plant=true_plant)
            loop = discrete_loop(setup.structure, inp, sc.dt)
            wind = sampled_wind(sc, model.wind, task.torque)
            r7 = stationary_error(loop.A, loop.Bd, loop.Ce, wind, sc.dt)
            if smp.extra_mode is not None:
                plant = plant_with_extra_mode(smp.plant, smp.extra_mode, sc.dt)
                A, Bd, Ce = close_loop(loop, plant)
                r = stationary_error(A, Bd, Ce, wind, sc.dt)
                sim_inp = setups[n_p].inputs(model, sc, true_plant=true_plant, plant_mats=plant)
            else:
                r, sim_inp = r7, inp
            st7, st = st7 and r7.stable, st and r.stable
            rho7, rho = max(rho7, r7.spectral_radius), max(rho, r.spectral_radius)
            rms7.append(r7.rms_arcsec)
            rms.append(r.rms_arcsec)
            if task.simulate:
                if (n_p, k) not in sims:
                    sims[n_p, k] = Simulator(setups[n_p].structure, sc.dt, sc.n_steps, opts)
                res = sims[n_p, k].run(sim_inp, winds[k], sc.window)
                sim_rms.extend(s.rms_arcsec for s in res.scores)
                sim_div.extend(bool(s.diverged) for s in res.scores)
        out.append(
            SampleResult(
                index=smp.index,
                values=smp.values(task.names),
                stable_7=bool(st7),
                spectral_radius_7=float(rho7),
                stable=bool(st),
                spectral_radius=float(rho),
                stationary_rms=float(np.mean(rms)) if st else math.inf,
                stationary_rms_7=float(np.mean(rms7)) if st7 else math.inf,
                sim_rms=tuple(float(x) for x in sim_rms),
                sim_diverged=tuple(sim_div),
                sim_has_extra_mode=bool(task.simulate and smp.extra_mode is not None),
            )
        )
    return out


def _nominal_result(
    setup,
    model,
    scenarios: Sequence[Scenario],
    seeds: Sequence[int],
    torque: str,
    simulate_runs: bool,
) -> SampleResult:
    """The nominal plant through the public API (experiment.simulate, stationary_rms)."""
    from lct_opt.experiment import simulate
    from lct_opt.simulate import SimOptions
    from lct_opt.stationary import stationary_rms

    rms, rho, st = [], 0.0, True
    sim_rms: list[float] = []
    sim_div: list[bool] = []
    for sc in scenarios:
        r = stationary_rms(setup, model, sc, torque=torque)
        st = st and r.stable
        rho = max(rho, r.spectral_radius)
        rms.append(r.rms_arcsec)
        if simulate_runs:
            res = simulate(setup, sc, model, list(seeds), options=SimOptions(keep_traces=False))
            sim_rms.extend(s.rms_arcsec for s in res.scores)
            sim_div.extend(bool(s.diverged) for s in res.scores)
    val = float(np.mean(rms)) if st else math.inf
    return SampleResult(
        -1,
        {},
        bool(st),
        float(rho),
        bool(st),
        float(rho),
        val,
        val,
        tuple(float(x) for x in sim_rms),
        tuple(sim_div),
    )


# ---------------------------------------------------------------------- statistics


def _quantile(vals: np.ndarray, q: float) -> float:
    """Empirical quantile (inverted CDF: a sample value, no interpolation; inf allowed)."""
    if vals.size == 0:
        return math.nan
    return float(np.quantile(vals, q, method="inverted_cdf"))


@dataclass(frozen=True)
class RobustStats:
    """Distribution of a per-plant RMS over the sampled plants.

    Failed plants (unstable linear loop for ``stationary``, a diverged run for
    ``simulated``) count as an infinite RMS: they fail the requirement and pull the upper
    quantiles up. Quantiles are empirical (inverted CDF).

    Attributes
    ----------
    metric : str
        ``"stationary"`` or ``"simulated"``.
    n : int
        Plants.
    stable_fraction : float
        Plants that did not fail, 1.
    median, p90, worst : float
        Of the per-plant RMS, arcsec (inf when failed plants reach the quantile).
    pass_rate : float
        Plants with RMS below the requirement, 1.
    requirement_arcsec : float
    nominal : float
        The nominal plant's RMS, arcsec.
    """

    metric: str
    n: int
    stable_fraction: float
    median: float
    p90: float
    worst: float
    pass_rate: float
    requirement_arcsec: float
    nominal: float


@dataclass(frozen=True)
class RobustResult:
    """A plant Monte Carlo of one controller and gain set.

    Attributes
    ----------
    label : str
        Gain-set label.
    controller : str
    spec_name, spec_hash : str
    scenarios : tuple of str
    seeds : tuple of int
    requirement_arcsec : float
    extra_mode : bool
        The spec sampled the unmodelled mode (in the linear, stationary and, when simulated,
        the simulated figures).
    nominal : SampleResult
        The nominal plant through the public API.
    samples : tuple of SampleResult
    wall_s : float
        Wall time, s.
    """

    label: str
    controller: str
    spec_name: str
    spec_hash: str
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    requirement_arcsec: float
    extra_mode: bool
    nominal: SampleResult
    samples: tuple[SampleResult, ...]
    wall_s: float = field(default=0.0, compare=False)

    @property
    def linear_stable_fraction(self) -> float:
        """Plants whose linear loop on the true plant is stable, 1."""
        return float(np.mean([s.stable for s in self.samples]))

    @property
    def linear_stable_fraction_7(self) -> float:
        """Plants whose linear loop on the 7-state sampled plant is stable, 1."""
        return float(np.mean([s.stable_7 for s in self.samples]))

    @property
    def simulated(self) -> bool:
        return bool(self.samples) and self.samples[0].simulated

    def stats(self, metric: str = "simulated") -> RobustStats:
        """Statistics of ``metric`` (``"stationary"`` or ``"simulated"``) over the plants."""
        vals = np.array([s.metric(metric) for s in self.samples], dtype=float)
        ok = np.isfinite(vals)
        return RobustStats(
            metric=metric,
            n=int(vals.size),
            stable_fraction=float(np.mean(ok)) if vals.size else math.nan,
            median=_quantile(vals, 0.5),
            p90=_quantile(vals, 0.9),
            worst=float(np.max(vals)) if vals.size else math.nan,
            pass_rate=float(np.mean(ok & (vals < self.requirement_arcsec))),
            requirement_arcsec=self.requirement_arcsec,
            nominal=self.nominal.metric(metric),
        )

    def to_dict(self) -> dict:
        metrics = ["stationary"] + (["simulated"] if self.simulated else [])
        return {
            "label": self.label,
            "controller": self.controller,
            "spec": {"name": self.spec_name, "hash": self.spec_hash},
            "scenarios": list(self.scenarios),
            "seeds": list(self.seeds),
            "requirement_arcsec": self.requirement_arcsec,
            "extra_mode": self.extra_mode,
            "extra_mode_simulated": self.extra_mode and self.simulated,
            "linear_stable_fraction": self.linear_stable_fraction,
            "linear_stable_fraction_7_state": self.linear_stable_fraction_7,
            "stats": {m: self.stats(m).__dict__ for m in metrics},
            "nominal": self.nominal.__dict__,
            "samples": [s.__dict__ for s in self.samples],
            "wall_s": self.wall_s,
        }


def _resolve_scenarios(spec: RobustSpec) -> tuple[Scenario, ...]:
    from lct_opt.scenario import load_scenario

    return tuple(load_scenario(s) for s in spec.scenarios)


def run_robust(
    setup,
    model,
    spec: RobustSpec,
    *,
    label: str | None = None,
    n_samples: int | None = None,
    executor: ExecutorOptions | Executor | None = None,
    scenarios: Sequence[Scenario] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RobustResult:
    """Score one controller on the spec's sampled plants.

    Parameters
    ----------
    setup : lct_opt.experiment.ControllerSetup
        Controller and gains (built on the nominal model).
    model : lct_opt.params.ModelData
        Nominal model: the controller's constants and the centre of the ranges.
    spec : RobustSpec
    label : str, optional
        Gain-set label; the controller name by default.
    n_samples : int, optional
        Overrides ``spec.samples`` (the first plants are the same for every count).
    executor : ExecutorOptions or Executor, optional
        Where the batches run; serial by default. An Executor passed in is not closed.
    scenarios : sequence of Scenario, optional
        Overrides the spec's scenario names (e.g. a custom in-memory scenario).
    progress : callable, optional
        ``progress(done, total)`` after each batch.

    Returns
    -------
    RobustResult
    """
    t0 = time.perf_counter()
    scs = tuple(scenarios) if scenarios is not None else _resolve_scenarios(spec)
    plants = sample_plants(spec, model.plant, n_samples)
    tasks = [
        _Task(
            setup,
            model,
            scs,
            spec.seeds,
            spec.torque,
            spec.simulate,
            tuple(plants[i : i + spec.batch]),
            tuple(r.name for r in spec.ranges),
        )
        for i in range(0, len(plants), spec.batch)
    ]
    own = not isinstance(executor, Executor)
    ex = make_executor(executor or ExecutorOptions(kind="serial")) if own else executor
    results: list[SampleResult] = []
    try:
        for done, part in enumerate(ex.imap(_evaluate_batch, tasks), start=1):
            results.extend(part)
            if progress is not None:
                progress(done, len(tasks))
    finally:
        if own:
            ex.close()
    nominal = _nominal_result(setup, model, scs, spec.seeds, spec.torque, spec.simulate)
    return RobustResult(
        label=label or setup.name,
        controller=setup.name,
        spec_name=spec.name,
        spec_hash=spec.hash,
        scenarios=tuple(sc.name for sc in scs),
        seeds=tuple(spec.seeds),
        requirement_arcsec=spec.requirement_arcsec,
        extra_mode=spec.extra_mode.enabled,
        nominal=nominal,
        samples=tuple(results),
        wall_s=time.perf_counter() - t0,
    )


def robust_objective(
    setup,
    model,
    spec: RobustSpec,
    *,
    statistic: str = "mean",
    metric: str = "stationary",
    n_samples: int | None = None,
    executor: ExecutorOptions | Executor | None = None,
    unstable_cost: float = UNSTABLE_COST,
) -> float:
    """Mean, p90 or worst RMS over the spec's sampled plants: a robust tuning objective.

    The plants are the same for every call (seeded by the spec), so the objective is a
    deterministic function of the gains (common random numbers). With ``metric =
    "stationary"`` each plant costs one linearisation and Lyapunov solve (milliseconds) and
    the objective is smooth wherever every sampled loop is stable.

    Parameters
    ----------
    setup : lct_opt.experiment.ControllerSetup
    model : lct_opt.params.ModelData
    spec : RobustSpec
    statistic : {"mean", "p90", "worst"}
    metric : {"stationary", "simulated"}
    n_samples : int, optional
    executor : ExecutorOptions or Executor, optional
    unstable_cost : float
        RMS given to a failed plant, arcsec (keeps the mean finite).

    Returns
    -------
    float
        arcsec.
    """
    if statistic not in STATISTICS:
        raise ValueError(f"statistic must be one of {STATISTICS}")
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}")
    from dataclasses import replace

    sp = replace(spec, simulate=(metric == "simulated"))
    res = run_robust(setup, model, sp, n_samples=n_samples, executor=executor)
    vals = np.array([s.metric(metric) for s in res.samples], dtype=float)
    vals = np.where(np.isfinite(vals), vals, unstable_cost)
    if statistic == "mean":
        return float(np.mean(vals))
    if statistic == "p90":
        return _quantile(vals, 0.9)
    return float(np.max(vals))


# --------------------------------------------------------------------------- report


def _f(v: float, nd: int = 4) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "unstable"
        return f"{v:.{nd}g}"
    return str(v)


def _summary_rows(results: Sequence[RobustResult]) -> list[dict]:
    rows = []
    for r in results:
        metrics = ["stationary"] + (["simulated"] if r.simulated else [])
        for m in metrics:
            s = r.stats(m)
            rows.append(
                {
                    "label": r.label,
                    "controller": r.controller,
                    "metric": m,
                    "n_plants": s.n,
                    "linear_stable_fraction": r.linear_stable_fraction,
                    "linear_stable_fraction_7_state": r.linear_stable_fraction_7,
                    "ok_fraction": s.stable_fraction,
                    "nominal_arcsec": s.nominal,
                    "median_arcsec": s.median,
                    "p90_arcsec": s.p90,
                    "worst_arcsec": s.worst,
                    "pass_rate": s.pass_rate,
                }
            )
    return rows


def plot_robust(results: Sequence[RobustResult], path, metric: str = "simulated"):
    """Box plot of the per-plant RMS for each gain set, failed plants counted in the label."""
    from lct_opt.plots import REQUIREMENT_ARCSEC, plt, save_figure

    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(results) + 2), 4.8))
    data, labels = [], []
    for r in results:
        vals = np.array([s.metric(metric) for s in r.samples], dtype=float)
        fin = vals[np.isfinite(vals)]
        data.append(fin if fin.size else np.array([np.nan]))
        n_fail = int(vals.size - fin.size)
        labels.append(f"{r.label}\n({n_fail} failed)" if n_fail else r.label)
    ax.boxplot(data, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    for i, r in enumerate(results, start=1):
        nom = r.nominal.metric(metric)
        if math.isfinite(nom):
            ax.plot(
                [i],
                [nom],
                marker="D",
                color="tab:red",
                ms=5,
                label="nominal plant" if i == 1 else None,
            )
    ax.axhline(REQUIREMENT_ARCSEC, color="tab:orange", ls="--", lw=1, label='3" requirement')
    ax.set_yscale("log")
    ax.set_ylabel(f"{metric} RMS per plant [arcsec]")
    ax.grid(alpha=0.3, which="both", axis="y")
    ax.legend(fontsize=8)
    ax.set_title(f"Plant Monte Carlo ({metric}; whiskers 5-95 %)")
    return save_figure(fig, path)


def write_robust_report(results: Sequence[RobustResult], out_dir, stem: str = "robust") -> list:
    """Write ``<stem>.md``, ``<stem>_summary.csv``, ``<stem>_samples.csv`` and box plots.

    Parameters
    ----------
    results : sequence of RobustResult
    out_dir : str or Path
    stem : str
        File-name stem.

    Returns
    -------
    list of Path
    """
    from pathlib import Path

    out = Path(out_dir)
    rows = _summary_rows(results)
    cols = list(rows[0]) if rows else []
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    wr.writeheader()
    wr.writerows(rows)
    files = [atomic_write_text(out / f"{stem}_summary.csv", buf.getvalue())]

    names = sorted({k for r in results for s in r.samples for k in s.values})
    sbuf = io.StringIO()
    sw = csv.writer(sbuf, lineterminator="\n")
    sw.writerow(
        [
            "label",
            "controller",
            "index",
            *names,
            "stable_7",
            "stable",
            "stationary_rms_7_arcsec",
            "stationary_rms_arcsec",
            "sim_mean_rms_arcsec",
            "sim_diverged",
        ]
    )
    for r in results:
        for s in r.samples:
            sw.writerow(
                [
                    r.label,
                    r.controller,
                    s.index,
                    *[s.values.get(n, "") for n in names],
                    s.stable_7,
                    s.stable,
                    s.stationary_rms_7,
                    s.stationary_rms,
                    s.sim_mean,
                    any(s.sim_diverged),
                ]
            )
    files.append(atomic_write_text(out / f"{stem}_samples.csv", sbuf.getvalue()))

    lines = ["# Robustness against plant uncertainty", ""]
    if results:
        r0 = results[0]
        lines += [
            f"Spec `{r0.spec_name}` (hash {r0.spec_hash[:12]}), {len(r0.samples)} sampled "
            f"plants, scenarios {', '.join(r0.scenarios)}, wind seeds "
            f"{', '.join(map(str, r0.seeds))}; requirement {r0.requirement_arcsec:g} arcsec.",
            "",
            "The controllers keep the nominal model. *stationary*: exact stationary RMS of the "
            "linear fine-tracking loop on the true plant"
            + (" including the unmodelled 20-30 Hz mode" if r0.extra_mode else "")
            + "; *simulated*: mean window RMS of the compiled simulator (switching, saturation)"
            + (
                " on the same true plant, the unmodelled mode included (9 states)"
                if r0.extra_mode
                else ""
            )
            + ". The stationary figure scales the gust by the expected amplitude (gust_scaling "
            '"expected") and is the long-run limit; the simulated one uses the scenario\'s own '
            "scaling over its window, so the two differ even on the nominal plant. A failed "
            "plant (unstable loop, diverged run) counts as an infinite RMS.",
            "",
        ]
    head = [
        "gain set",
        "controller",
        "metric",
        "linear stable (true / 7-state)",
        "ok",
        "nominal",
        "median",
        "p90",
        "worst",
        "pass rate",
    ]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "|".join("---" for _ in head) + "|")
    for row in rows:
        lines.append(
            "| "
            + " | ".join(
                [
                    row["label"],
                    row["controller"],
                    row["metric"],
                    f"{row['linear_stable_fraction']:.1%} / "
                    f"{row['linear_stable_fraction_7_state']:.1%}",
                    f"{row['ok_fraction']:.1%}",
                    _f(row["nominal_arcsec"]),
                    _f(row["median_arcsec"]),
                    _f(row["p90_arcsec"]),
                    _f(row["worst_arcsec"]),
                    f"{row['pass_rate']:.1%}",
                ]
            )
            + " |"
        )
    lines.append("")
    if results and results[0].simulated:
        files.append(plot_robust(results, out / f"{stem}_box_simulated.png", "simulated"))
        lines.append(f"![simulated]({stem}_box_simulated.png)")
    files.append(plot_robust(results, out / f"{stem}_box_stationary.png", "stationary"))
    lines.append(f"![stationary]({stem}_box_stationary.png)")
    files.insert(0, atomic_write_text(out / f"{stem}.md", "\n".join(lines) + "\n"))
    return files
