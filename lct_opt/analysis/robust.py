"""Robustness Monte Carlo: sampled true plants against controllers built on the nominal model.

Owns scoring each plant (linear stability, exact stationary RMS, simulated RMS), the
statistics and a robust tuning objective. Must not tune or render.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from lct_opt.analysis.robust_plants import (
    TRUE_PLANT_STATES,
    PlantSample,
    close_loop,
    plant_with_extra_mode,
    sample_plants,
)
from lct_opt.analysis.robust_spec import RobustSpec
from lct_opt.analysis.sampled_wind import sampled_wind
from lct_opt.analysis.stationary import UNSTABLE_COST, stationary_error
from lct_opt.loop.structure import N_PLANT
from lct_opt.model.scenario import Scenario
from lct_opt.parallel.executors import Executor, ExecutorOptions, make_executor

STATISTICS = ("mean", "p90", "worst")
"""Aggregates :func:`robust_objective` offers over the sampled plants."""

METRICS = ("stationary", "simulated")
"""Per-plant RMS figures: exact stationary (linear loop) or simulated (compiled simulator)."""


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


def _evaluate_batch(task: _Task) -> list[SampleResult]:
    """Score a batch of plants (a picklable executor task)."""
    from lct_opt.loop.linearize import discrete_loop
    from lct_opt.loop.runs import wind_torque_batch
    from lct_opt.loop.simulator import SimOptions, Simulator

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
    from lct_opt.analysis.stationary import stationary_rms
    from lct_opt.loop.runs import simulate
    from lct_opt.loop.simulator import SimOptions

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
    from lct_opt.model.scenario import load_scenario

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
    setup : lct_opt.loop.setup.ControllerSetup
        Controller and gains (built on the nominal model).
    model : lct_opt.model.params.ModelData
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
    setup : lct_opt.loop.setup.ControllerSetup
    model : lct_opt.model.params.ModelData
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
