"""Running a sweep: plan, cache, batches on an executor, results document, progress.

Owns the orchestration of :func:`run_sweep` and the per-cell cache under ``<out>/cache/``.
Must not plot or format (that is :mod:`lct_opt.report.sweep`) and must not import Dask.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from lct_opt.controllers.parameters import UNITS
from lct_opt.io.atomic import atomic_write_json
from lct_opt.loop.simulator import Simulator
from lct_opt.loop.structure import LoopStructure
from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.model.params import ModelData, load_model
from lct_opt.model.scenario import Scenario
from lct_opt.parallel.executors import Executor, ExecutorOptions, make_executor
from lct_opt.studies.sweep.batch import BATCH_RUNS, BatchTask, make_batches, run_batch
from lct_opt.studies.sweep.keys import (
    CACHE_SCHEMA,
    NUMERICS_SOURCES,
    SIM_OPTIONS,
    hinf_hash,
    library_versions,
    source_hash,
)
from lct_opt.studies.sweep.plan import ResolvedGains, _Planned, plan_cells
from lct_opt.studies.sweep.results import (
    BaseScenarioRecord,
    CellResult,
    ControllerRecord,
    GainParam,
    GainSetRecord,
    GridAxes,
    HinfRecord,
    ParamAxisRecord,
    ParamSweepRecord,
    Provenance,
    SpecRecord,
    SweepDocument,
    SweepProgress,
    SweepResult,
    SweepStats,
    _cell_result,
)
from lct_opt.studies.sweep.spec import SweepSpec, _display_path
from lct_opt.tuning.gainfile import package_version

# ------------------------------------------------------------------------------ driver


@dataclass(frozen=True)
class SweepOptions:
    """How to run a sweep.

    Attributes
    ----------
    executor : ExecutorOptions
        Serial, local process pool (default) or Dask.
    batch_runs : int
        Target closed-loop runs per task (:data:`BATCH_RUNS`).
    warm_up : bool
        Compile (or load) each loop structure in this process before dispatch, so that
        workers load the cached shared object instead of all compiling it at once.
    """

    executor: ExecutorOptions = ExecutorOptions()
    batch_runs: int = BATCH_RUNS
    warm_up: bool = True

    def __post_init__(self) -> None:
        if self.batch_runs < 1:
            raise ValueError("batch_runs must be >= 1 run per task")


def _read_cache(path: Path, key: str) -> dict | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(doc, dict) or doc.get("key") != key or "result" not in doc:
        return None
    return doc["result"]


RESULT_BYTES_PER_RUN = 2048
"""Memory of one run's scores in the gathered results, bytes (an upper estimate: a cell's
JSON record divided by its runs)."""


def check_sweep_memory(spec: SweepSpec, batch_runs: int, workers: int) -> None:
    """Refuse a sweep whose tasks in flight (``workers`` tasks of ``batch_runs`` runs) and
    gathered results would need more memory than the limit.

    Raises
    ------
    lct_opt.io.errors.ResourceLimitError
    """
    from lct_opt.io.limits import check_memory, run_batch_bytes

    n_steps = spec.base.n_steps
    need = workers * run_batch_bytes(batch_runs, n_steps) + spec.n_runs * RESULT_BYTES_PER_RUN
    check_memory(
        need,
        f"the sweep {spec.name} ({spec.n_runs} runs of {n_steps} steps, {workers} task(s) of "
        f"{batch_runs} runs at a time)",
        "use fewer workers, a smaller --batch-runs, fewer seeds or a coarser grid",
    )


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    options: SweepOptions | None = None,
    progress: Callable[[SweepProgress], None] | None = None,
    executor: Executor | None = None,
) -> SweepResult:
    """Run a sweep: read cached cells, compute the rest in batches, write the results.

    Parameters
    ----------
    spec : SweepSpec
    out : str or Path
        Output folder: ``cache/<key>.json`` per cell, ``results.json`` (all cells with
        provenance, deterministic) and ``run.json`` (timings), all written atomically.
    options : SweepOptions, optional
    progress : callable, optional
        Called with a :class:`SweepProgress` after the cache scan and after each task. An
        exception it raises stops the sweep; the cells finished so far stay cached.
    executor : Executor, optional
        An executor to use instead of making one from ``options.executor`` (left open).

    Returns
    -------
    SweepResult

    Raises
    ------
    ConfigError
        A gain source is missing or does not fit its entry (names the spec field).
    lct_opt.parallel.executors.MissingExtraError
        The Dask executor was asked for without the ``dask`` extra installed.
    """
    options = options or SweepOptions()
    out = Path(out)
    cache = out / "cache"
    t0 = time.perf_counter()
    model = load_model(spec.model_file) if spec.model_file is not None else load_model()
    planned = plan_cells(spec, model)
    results, todo = _scan_cache(planned, cache)
    kind = executor.kind if executor is not None else options.executor.kind
    workers = 1 if kind == "serial" else options.executor.n_workers
    check_sweep_memory(spec, options.batch_runs, workers)
    batches = make_batches(todo, model, options.batch_runs, workers)
    tally = _Tally(
        n_total=len(planned),
        n_cached=sum(1 for p in planned if p.key in results),
        batches_total=len(batches),
        runs_todo=sum(len(p.cell.seeds) for p in todo),
        progress=progress,
    )
    tally.report(0)
    if batches:
        if options.warm_up:
            _warm_up([b for b, _ in batches], spec.base)
            tally.t_start = time.perf_counter()  # the ETA counts simulation, not compilation
        own = executor is None
        ex = executor if executor is not None else make_executor(options.executor)
        try:
            _run_batches(ex, batches, cache, results, _multiplicity(planned), tally)
        finally:
            if own:
                ex.close()
    cells = [_cell_result(p, results[p.key]) for p in planned]
    doc = results_document(spec, model, planned, cells)
    doc.write(out / "results.json")
    stats = tally.stats(options.batch_runs, kind, workers, time.perf_counter() - t0)
    atomic_write_json(out / "run.json", {"stats": asdict(stats), "pid": os.getpid()})
    return SweepResult(spec, tuple(cells), doc, stats, out)


def _multiplicity(planned: Sequence[_Planned]) -> dict[str, int]:
    """How many planned cells share each cache key (one computation serves them all)."""
    multiplicity: dict[str, int] = {}
    for p in planned:
        multiplicity[p.key] = multiplicity.get(p.key, 0) + 1
    return multiplicity


def _scan_cache(planned: Sequence[_Planned], cache: Path) -> tuple[dict[str, dict], list[_Planned]]:
    """The cached results by key, and the cells still to compute (one per key, plan order)."""
    results: dict[str, dict] = {}
    todo: list[_Planned] = []
    seen: set[str] = set()
    for p in planned:
        if p.key in results or p.key in seen:
            continue
        r = _read_cache(cache / f"{p.key}.json", p.key)
        if r is None:
            todo.append(p)
            seen.add(p.key)
        else:
            results[p.key] = r
    return results, todo


@dataclass
class _Tally:
    """The running counts of one :func:`run_sweep` call, and its progress callback.

    Attributes
    ----------
    n_total, n_cached : int
        Planned cells, and those read from the cache.
    batches_total : int
    runs_todo : int
        Closed-loop runs to compute.
    progress : callable or None
    n_computed, runs_done : int
        Cells and runs computed so far.
    compute_s, cpu_s : float
        Sums over returned tasks of the workers' wall and CPU time, s.
    t_start : float
        ``time.perf_counter()`` when the simulation started, s (for the ETA).
    """

    n_total: int
    n_cached: int
    batches_total: int
    runs_todo: int
    progress: Callable[[SweepProgress], None] | None
    n_computed: int = 0
    runs_done: int = 0
    compute_s: float = 0.0
    cpu_s: float = 0.0
    t_start: float = field(default_factory=time.perf_counter)

    def stats(self, batch_runs: int, executor: str, workers: int, wall_s: float) -> SweepStats:
        """The finished call's :class:`SweepStats` (``wall_s``: its wall time, s)."""
        return SweepStats(
            cells_total=self.n_total,
            cells_cached=self.n_cached,
            cells_computed=self.n_computed,
            runs_computed=self.runs_done,
            batches=self.batches_total,
            batch_runs=batch_runs,
            executor=executor,
            workers=workers,
            wall_s=wall_s,
            compute_s=self.compute_s,
            cpu_s=self.cpu_s,
        )

    def report(self, done_batches: int) -> None:
        """Call the progress callback, if any, with the counts after ``done_batches`` tasks."""
        if self.progress is None:
            return
        el = time.perf_counter() - self.t_start
        eta = (
            None if self.runs_done == 0 else el / self.runs_done * (self.runs_todo - self.runs_done)
        )
        self.progress(
            SweepProgress(
                self.n_cached + self.n_computed,
                self.n_total,
                self.n_cached,
                self.n_computed,
                done_batches,
                self.batches_total,
                el,
                eta,
            )
        )


def _run_batches(
    ex: Executor,
    batches: Sequence[tuple[BatchTask, list[_Planned]]],
    cache: Path,
    results: dict[str, dict],
    multiplicity: dict[str, int],
    tally: _Tally,
) -> None:
    """Run ``batches`` on ``ex``; cache and record each cell as its task returns."""
    for i, outcome in enumerate(ex.imap(run_batch, [b for b, _ in batches])):
        chunk = batches[i][1]
        for p, r in zip(chunk, outcome.results, strict=True):
            atomic_write_json(
                cache / f"{p.key}.json",
                {"key": p.key, "definition": p.definition, "result": r},
            )
            results[p.key] = r
            tally.n_computed += multiplicity[p.key]
            tally.runs_done += len(p.cell.seeds)
        tally.compute_s += outcome.compute_s
        tally.cpu_s += outcome.cpu_s
        tally.report(i + 1)


def _warm_up(tasks: Sequence[BatchTask], base: Scenario) -> None:
    """Compile or load each loop structure's kernel and the wind's pre-pass once here
    (workers then load the cached objects)."""
    from lct_opt.loop.windpass import prepare

    done: set[str] = set()
    for t in tasks:
        nk = t.hinf.A.shape[0] if t.hinf is not None else 1
        st = LoopStructure.for_controller(t.controller, nk=nk)
        if st.key not in done:
            _ = Simulator(st, base.dt, base.n_steps, SIM_OPTIONS).compiled  # builds or loads
            done.add(st.key)
    if tasks:
        prepare(base, tasks[0].model.wind)


# ---------------------------------------------------------------- results document


def _gain_set_record(p: _Planned, model: ModelData, used_by: list[str]) -> GainSetRecord:
    r = p.resolved
    return GainSetRecord(
        source=r.source,
        file=r.file,
        file_sha256=r.file_sha256,
        scenario=r.scenario,
        params={k: GainParam(v, UNITS.get(k, "")) for k, v in r.gains.as_dict().items()},
        K_p_model=model.K_p,
        hinf=_hinf_record(r),
        used_by=tuple(used_by),
    )


def _hinf_record(r: ResolvedGains) -> HinfRecord | None:
    """The H-inf feedback block of a gain set (None without one)."""
    if r.hinf is None:
        return None
    source = r.hinf.source if r.hinf_source is None else r.hinf_source  # set with the block
    return HinfRecord(hinf_hash(r.hinf), int(r.hinf.A.shape[0]), source)


def _gain_sets(
    model: ModelData, planned: list[_Planned], cells: list[CellResult]
) -> dict[str, GainSetRecord]:
    first: dict[str, _Planned] = {}
    used: dict[str, list[str]] = {}
    for p, c in zip(planned, cells, strict=True):
        first.setdefault(c.gain_set, p)
        tags = used.setdefault(c.gain_set, [])
        tag = f"{c.cell.label} ({c.cell.kind})"
        if tag not in tags:
            tags.append(tag)
    return {h: _gain_set_record(first[h], model, used[h]) for h in first}


def _provenance(spec: SweepSpec, model: ModelData) -> Provenance:
    b = spec.base
    t0, t1 = b.window
    return Provenance(
        model_hash=model.hash,
        model_file=_display_path(model.path),
        calibration_file=_display_path(model.calibration_path),
        spec_hash=spec.hash,
        spec_file=_display_path(spec.path),
        package_version=package_version(),
        numerics_hash=source_hash(),
        numerics_files=tuple(_display_path(q) for q in NUMERICS_SOURCES),
        libraries=library_versions(),
        cache_schema=CACHE_SCHEMA,
        base_scenario=BaseScenarioRecord(
            b.name, b.hash, b.dt, b.horizon, (t0, t1), b.step_deg, b.seed, b.gust_scaling
        ),
        seeds=tuple(spec.seeds),
        seeding="run seed s of every cell uses SeedSequence([gust_seed, s])",
        sim_options=SIM_OPTIONS,
        requirement_arcsec=REQUIREMENT_ARCSEC,
    )


def _param_sweeps(
    spec: SweepSpec, model: ModelData, planned: list[_Planned]
) -> tuple[ParamSweepRecord, ...]:
    out = []
    for i, ps in enumerate(spec.param_sweeps):
        base_cell = next(p for p in planned if p.cell.kind == "param" and p.cell.sweep == i)
        axes = []
        for a in ps.axes:
            bv = getattr(base_cell.resolved.gains, a.name)
            if bv is None:  # K_p from the model file
                bv = model.K_p
            axes.append(ParamAxisRecord(a.name, a.unit, tuple(a.values), bv))
        e = ps.entry
        out.append(
            ParamSweepRecord(
                e.label,
                e.controller,
                e.gains.describe(),
                ps.mean_speed,
                ps.gust_amplitude,
                tuple(ps.seeds),
                tuple(axes),
                base_cell.resolved.content_hash,
            )
        )
    return tuple(out)


def results_document(
    spec: SweepSpec, model: ModelData, planned: list[_Planned], cells: list[CellResult]
) -> SweepDocument:
    """The results document of a finished sweep (``planned`` and ``cells`` in step)."""
    return SweepDocument(
        name=spec.name,
        spec=SpecRecord(_display_path(spec.path), spec.hash, spec.text),
        axes=GridAxes(
            tuple(spec.mean_speeds),
            tuple(spec.gust_amplitudes),
            tuple(spec.seeds),
            {"mean_speed": "m/s", "gust_amplitude": "m/s", "rms": "arcsec"},
        ),
        controllers=tuple(
            ControllerRecord(e.label, e.controller, e.gains.describe(), e.retune)
            for e in spec.controllers
        ),
        param_sweeps=_param_sweeps(spec, model, planned),
        gain_sets=_gain_sets(model, planned, cells),
        provenance=_provenance(spec, model),
        cells=tuple(c.record() for c in cells),
    )
