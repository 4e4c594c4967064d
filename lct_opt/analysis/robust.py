"""Robustness Monte Carlo: sampled true plants against controllers built on the nominal model.

Owns scoring each plant (linear stability, exact stationary RMS, simulated RMS), the run
over every plant and a robust tuning objective. Must not tune or render. The typed results and
their statistics live in lct_opt.analysis.robust_result (re-exported here).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lct_opt.analysis.robust_plants import (
    TRUE_PLANT_STATES,
    PlantSample,
    close_loop,
    plant_with_extra_mode,
    sample_plants,
)
from lct_opt.analysis.robust_result import (
    METRICS,
    RobustResult,
    RobustStats,
    SampleResult,
    _quantile,
)
from lct_opt.analysis.robust_spec import RobustSpec
from lct_opt.analysis.stationary import UNSTABLE_COST, StationaryRMS, stationary_error
from lct_opt.loop.structure import N_PLANT
from lct_opt.model.scenario import Scenario
from lct_opt.model.wind.sampled import sampled_wind
from lct_opt.parallel.executors import Executor, ExecutorOptions, make_executor

if TYPE_CHECKING:
    from lct_opt.loop.inputs import LoopInputs
    from lct_opt.loop.setup import ControllerSetup
    from lct_opt.loop.simulator import RunScore, Simulator
    from lct_opt.model.params import ModelData

__all__ = [
    "METRICS",
    "STATISTICS",
    "RobustResult",
    "RobustStats",
    "SampleResult",
    "robust_objective",
    "run_robust",
]

STATISTICS = ("mean", "p90", "worst")
"""Aggregates :func:`robust_objective` offers over the sampled plants."""


# ------------------------------------------------------------------------ evaluation


@dataclass(frozen=True)
class _Task:
    setup: ControllerSetup
    model: ModelData
    scenarios: tuple[Scenario, ...]
    seeds: tuple[int, ...]
    torque: str
    simulate: bool
    samples: tuple[PlantSample, ...]
    names: tuple[str, ...]


@dataclass(eq=False)
class _BatchScorer:
    """Scores the plants of one task; builds (compiles) each simulator on first use.

    The simulated setup per plant size: the 7-state plant, or the 9-state true plant with
    the extra mode. Simulators are keyed by (plant states, scenario index).
    """

    task: _Task
    setups: dict[int, ControllerSetup]
    winds: list[np.ndarray]
    sims: dict[tuple[int, int], Simulator] = field(default_factory=dict)

    @classmethod
    def for_task(cls, task: _Task) -> _BatchScorer:
        from lct_opt.loop.runs import wind_torque_batch

        setup = task.setup
        setups = {N_PLANT: setup, TRUE_PLANT_STATES: setup.with_plant_states(TRUE_PLANT_STATES)}
        winds = (
            [wind_torque_batch(sc, task.model, list(task.seeds)) for sc in task.scenarios]
            if task.simulate
            else []
        )
        return cls(task, setups, winds)

    def _stationary(
        self, smp: PlantSample, sc: Scenario, n_p: int
    ) -> tuple[StationaryRMS, StationaryRMS, LoopInputs]:
        """Stationary error on the 7-state plant and on the true plant; true-plant sim inputs."""
        from lct_opt.loop.linearize import discrete_loop

        setup, model = self.task.setup, self.task.model
        inp = setup.inputs(model, sc, true_plant=smp.plant)
        loop = discrete_loop(setup.structure, inp, sc.dt)
        wind = sampled_wind(sc, model.wind, self.task.torque)
        r7 = stationary_error(loop.A, loop.Bd, loop.Ce, wind, sc.dt)
        if smp.extra_mode is None:
            return r7, r7, inp
        plant = plant_with_extra_mode(smp.plant, smp.extra_mode, sc.dt)
        A, Bd, Ce = close_loop(loop, plant)
        r = stationary_error(A, Bd, Ce, wind, sc.dt)
        sim_inp = self.setups[n_p].inputs(model, sc, true_plant=smp.plant, plant_mats=plant)
        return r7, r, sim_inp

    def _simulate(self, n_p: int, k: int, sc: Scenario, inputs: LoopInputs) -> list[RunScore]:
        """Window scores of every wind seed of scenario k on the given inputs."""
        from lct_opt.loop.simulator import SimOptions, Simulator

        if (n_p, k) not in self.sims:
            structure = self.setups[n_p].structure
            opts = SimOptions(keep_traces=False)
            self.sims[n_p, k] = Simulator(structure, sc.dt, sc.n_steps, opts)
        return self.sims[n_p, k].run(inputs, self.winds[k], sc.window).scores

    def score(self, smp: PlantSample) -> SampleResult:
        """One plant over every scenario (and, when simulating, every wind seed)."""
        n_p = N_PLANT if smp.extra_mode is None else TRUE_PLANT_STATES
        st7, st, rho7, rho, rms7, rms = True, True, 0.0, 0.0, [], []
        sim_rms: list[float] = []
        sim_div: list[bool] = []
        for k, sc in enumerate(self.task.scenarios):
            r7, r, sim_inp = self._stationary(smp, sc, n_p)
            st7, st = st7 and r7.stable, st and r.stable
            rho7, rho = max(rho7, r7.spectral_radius), max(rho, r.spectral_radius)
            rms7.append(r7.rms_arcsec)
            rms.append(r.rms_arcsec)
            if self.task.simulate:
                scores = self._simulate(n_p, k, sc, sim_inp)
                sim_rms.extend(s.rms_arcsec for s in scores)
                sim_div.extend(bool(s.diverged) for s in scores)
        return SampleResult(
            index=smp.index,
            values=smp.values(self.task.names),
            stable_7=bool(st7),
            spectral_radius_7=float(rho7),
            stable=bool(st),
            spectral_radius=float(rho),
            stationary_rms=float(np.mean(rms)) if st else math.inf,
            stationary_rms_7=float(np.mean(rms7)) if st7 else math.inf,
            sim_rms=tuple(float(x) for x in sim_rms),
            sim_diverged=tuple(sim_div),
            sim_has_extra_mode=bool(self.task.simulate and smp.extra_mode is not None),
        )


def _evaluate_batch(task: _Task) -> list[SampleResult]:
    """Score a batch of plants (a picklable executor task)."""
    scorer = _BatchScorer.for_task(task)
    return [scorer.score(smp) for smp in task.samples]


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


def _resolve_scenarios(spec: RobustSpec) -> tuple[Scenario, ...]:
    from lct_opt.model.scenario import load_scenario

    return tuple(load_scenario(s) for s in spec.scenarios)


def _batches(
    setup, model, spec: RobustSpec, scenarios: tuple[Scenario, ...], plants: list[PlantSample]
) -> list[_Task]:
    """The plants cut into executor tasks of ``spec.batch`` plants each, in order."""
    return [
        _Task(
            setup,
            model,
            scenarios,
            spec.seeds,
            spec.torque,
            spec.simulate,
            tuple(plants[i : i + spec.batch]),
            tuple(r.name for r in spec.ranges),
        )
        for i in range(0, len(plants), spec.batch)
    ]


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
        ``progress(done, total)`` at the start, after each batch and after the nominal plant
        (the last of the ``total`` units).

    Returns
    -------
    RobustResult
    """
    t0 = time.perf_counter()
    scs = tuple(scenarios) if scenarios is not None else _resolve_scenarios(spec)
    plants = sample_plants(spec, model.plant, n_samples)
    tasks = _batches(setup, model, spec, scs, plants)
    if isinstance(executor, Executor):
        ex, own = executor, False
    else:
        ex, own = make_executor(executor or ExecutorOptions(kind="serial")), True
    results: list[SampleResult] = []
    if progress is not None:
        progress(0, len(tasks) + 1)
    try:
        for done, part in enumerate(ex.imap(_evaluate_batch, tasks), start=1):
            results.extend(part)
            if progress is not None:
                progress(done, len(tasks) + 1)
    finally:
        if own:
            ex.close()
    nominal = _nominal_result(setup, model, scs, spec.seeds, spec.torque, spec.simulate)
    if progress is not None:
        progress(len(tasks) + 1, len(tasks) + 1)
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
