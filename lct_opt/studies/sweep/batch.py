"""Sweep batches: cells grouped into tasks for an executor, and one task's execution.

Owns the task format sent to workers and what a worker runs. Must not plan or write files.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

from lct_opt.controllers.feedback import StateSpaceController
from lct_opt.controllers.gains import GainSet
from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.structure import Sampling
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.studies.sweep.keys import SIM_OPTIONS, _finite
from lct_opt.studies.sweep.plan import _Planned
from lct_opt.tuning.spec import TuningSpec

BATCH_RUNS = 64
"""Closed-loop runs per task (whole cells; a cell's seeds are never split).

Why 64: one 20 s run costs about 8 ms on an idle core here (2-3 ms in the compiled simulator,
3-4 ms of gust generation, the rest loop set-up and scoring), so a task is about 0.5 s. Measured
with ``benchmarks/bench_sweep.py`` (2-core machine, Dask LocalCluster of 2 processes): a no-op
Dask task costs about 3 ms when many are in flight and 11 ms for a lone round trip; a real task
of this size costs about 14 ms beyond its simulation when sent alone (pickling the task and
the scores, scheduling, the round trip). The local process pool: 0.1 ms and 1.3 ms. So a task
is 35 to 170 times longer than the Dask overhead (1-3 % lost at worst), while a 1000-cell sweep
still makes about 130 tasks to share out over the workers and to checkpoint at (the cache is
written as each task returns). Bigger tasks would save under 2 %; smaller ones would lose
more to Dask and balance no better.

Those costs are the reference path's. The batched path (:mod:`lct_opt.loop.batch`, the wind
realised in compiled code) makes a run about 4 to 5 times cheaper in this sweep
(``benchmarks/bench_end_to_end.py``, part c), so a task of 64 runs is now about 7 to 36
times the Dask overhead (3 to 14 % lost): the case for larger tasks is worth re-measuring
with ``benchmarks/bench_sweep.py``."""

MIN_TASKS_PER_WORKER = 4
"""Small sweeps get smaller tasks, so that every worker has at least this many (balance)."""


# ------------------------------------------------------------------------------ tasks


@dataclass(frozen=True)
class TaskCell:
    """One cell as shipped to a worker.

    Attributes
    ----------
    key : str
    scenario : Scenario
        The base scenario with the cell's wind.
    seeds : tuple of int
    gains : GainSet
    retune : TuningSpec or None
        Retune from ``gains`` before scoring.
    """

    key: str
    scenario: Scenario
    seeds: tuple[int, ...]
    gains: GainSet
    retune: TuningSpec | None = None


@dataclass(frozen=True)
class BatchTask:
    """One task: cells sharing a controller structure (compiled or loaded once per worker).

    Attributes
    ----------
    controller : str
    hinf : StateSpaceController or None
    model : ModelData
    cells : tuple of TaskCell
    """

    controller: str
    hinf: StateSpaceController | None
    model: ModelData
    cells: tuple[TaskCell, ...]
    sampling: Sampling | None = None

    @property
    def n_runs(self) -> int:
        return sum(len(c.seeds) for c in self.cells)


@dataclass(frozen=True)
class BatchOutcome:
    """What a worker sends back.

    Attributes
    ----------
    results : tuple of dict
        One JSON-ready result per cell, in the task's order.
    compute_s : float
        Wall time spent in the worker on the task, s.
    cpu_s : float
        CPU time of the worker process on the task, s (below ``compute_s`` when the core
        was shared with other work).
    """

    results: tuple[dict, ...]
    compute_s: float
    cpu_s: float = 0.0


def _retune(task: BatchTask, tc: TaskCell) -> tuple[GainSet, dict]:
    """Retune ``tc.gains`` at the cell's wind (:func:`lct_opt.tuning.run.tune`); slow."""
    from lct_opt.tuning.run import tune

    if tc.retune is None:  # pragma: no cover - guarded by the caller
        raise ValueError("no tuning spec")
    spec = replace(tc.retune, controller=task.controller)
    gs, res = tune(tc.scenario, spec, task.model, tc.gains, task.hinf)
    return res.gains, gs.to_dict()


def run_batch(task: BatchTask) -> BatchOutcome:
    """Simulate every cell of a task (the function the executors map; no I/O)."""
    t0, c0 = time.perf_counter(), time.process_time()
    results = []
    for tc in task.cells:
        gains, retuned = tc.gains, None
        if tc.retune is not None:
            gains, doc = _retune(task, tc)
            retuned = {"params": gains.as_dict(), "gainset": doc}
        setup = setup_controller(task.controller, gains, task.hinf, task.sampling, model=task.model)
        res = simulate(setup, tc.scenario, task.model, list(tc.seeds), options=SIM_OPTIONS)
        sc = res.scores
        results.append(
            {
                "rms_arcsec": [_finite(s.rms_arcsec) for s in sc],
                "max_abs_arcsec": [_finite(s.max_abs_arcsec) for s in sc],
                "mean_arcsec": [_finite(s.mean_arcsec) for s in sc],
                "diverged": [bool(s.diverged) for s in sc],
                "t_diverged": [s.t_diverged for s in sc],
                "reason": next((s.reason for s in sc if s.diverged), ""),
                "sat_fraction": [float(s.sat_fraction) for s in sc],
                "peak_u": [_finite(s.peak_u) for s in sc],
                "spectral_radius": float(res.linear_spectral_radius),
                "retuned": retuned,
            }
        )
    return BatchOutcome(tuple(results), time.perf_counter() - t0, time.process_time() - c0)


def make_batches(
    planned: Sequence[_Planned],
    model: ModelData,
    batch_runs: int = BATCH_RUNS,
    workers: int = 1,
) -> list[tuple[BatchTask, list[_Planned]]]:
    """Group cells by controller structure and cut each group into tasks of whole cells.

    Parameters
    ----------
    planned : sequence
        Cells to compute.
    model : ModelData
    batch_runs : int
        Target runs per task (:data:`BATCH_RUNS`).
    workers : int
        Workers that will share the tasks; small sweeps get smaller tasks so each worker has
        :data:`MIN_TASKS_PER_WORKER` of them.
    """
    total = sum(len(p.cell.seeds) for p in planned)
    target = max(1, min(batch_runs, math.ceil(total / (MIN_TASKS_PER_WORKER * max(workers, 1)))))
    groups: dict[tuple, list[_Planned]] = {}
    for p in planned:
        gk = (p.cell.controller, p.resolved.hinf_hash, p.entry.retune)
        groups.setdefault(gk, []).append(p)
    out: list[tuple[BatchTask, list[_Planned]]] = []
    for members in groups.values():
        chunk: list[_Planned] = []
        runs = 0
        for p in members:
            chunk.append(p)
            runs += len(p.cell.seeds)
            if runs >= target or p.entry.retune:
                out.append((_task(chunk, model), chunk))
                chunk, runs = [], 0
        if chunk:
            out.append((_task(chunk, model), chunk))
    return out


def _task(chunk: list[_Planned], model: ModelData) -> BatchTask:
    first = chunk[0]
    return BatchTask(
        first.cell.controller,
        first.resolved.hinf,
        model,
        tuple(
            TaskCell(
                p.key,
                p.scenario,
                p.cell.seeds,
                p.gains,
                p.entry.tuning_spec if p.entry.retune else None,
            )
            for p in chunk
        ),
        first.sampling,
    )
