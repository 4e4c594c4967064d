"""Batch sweeps: a spec expanded into cells, a content-addressed cache, batched execution.

Owns turning a :class:`~lct_opt.sweep_spec.SweepSpec` into cells, resolving each cell's gain
set, the per-cell cache under ``<out>/cache/``, batching cells into tasks for an executor of
:mod:`lct_opt.executors`, and writing ``<out>/results.json``. Must not plot or format (that is
:mod:`lct_opt.sweep_report`) and must not import Dask (the executor does, when asked).

A cell is one controller with one gain set at one wind (or one gain-parameter value) over its
seeds. Its cache key hashes everything its numbers depend on: the cell definition (controller,
scenario with its wind, seeds, every gain value), the model hash, the H-inf matrices, the
package version, the library versions and the source of the numerics
(:data:`NUMERICS_SOURCES`). A re-run, or a resumed run after a crash, computes only the cells
whose key has no cache file, and gives the same numbers to the last bit: a run depends only
on its inputs (the gust realisation of seed s is ``SeedSequence([base seed, s])``), never on
the executor, the batch or the order.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from lct_opt.atomic import atomic_write_json
from lct_opt.closed_loop import LoopStructure, Sampling
from lct_opt.errors import ConfigError
from lct_opt.executors import Executor, ExecutorOptions, make_executor
from lct_opt.experiment import ContinuousController, load_hinf, setup_controller, simulate
from lct_opt.gains import DEFAULT_GAINS_FILE, UNITS, GainSet, load_gains
from lct_opt.gainset import load_gainset, package_version
from lct_opt.params import ModelData, load_model
from lct_opt.scenario import REPO_ROOT, Scenario
from lct_opt.simulate import SimOptions, Simulator
from lct_opt.sweep_spec import ControllerEntry, GainSource, SweepSpec, _display_path
from lct_opt.tomlio import file_sha256
from lct_opt.tuning_spec import TuningSpec

SCHEMA = "lct-opt/sweep"
SCHEMA_VERSION = 1
"""Version 1 of ``results.json``: schema, schema_version, name, spec {file, hash, text}, axes
{mean_speed, gust_amplitude, seeds}, controllers [...], param_sweeps [...], gain_sets {hash:
{...}}, provenance {...}, cells [...]. It holds no wall times, so the same spec gives the same
file byte for byte; timings go to ``run.json``."""

CACHE_SCHEMA = 1
"""Bumped whenever a cell's stored result changes meaning; part of every cache key."""

REQUIREMENT_ARCSEC = 3.0
"""LCT pointing requirement, arcsec RMS (seed §1)."""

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
more to Dask and balance no better."""

MIN_TASKS_PER_WORKER = 4
"""Small sweeps get smaller tasks, so that every worker has at least this many (balance)."""

SIM_OPTIONS = SimOptions(keep_traces=False)
"""Simulator options of every sweep run (scores only)."""

PAPER_POINTS = tuple((v, a) for v in (10.0, 15.0, 20.0) for a in (2.0, 6.0, 10.0))
"""The paper's nine wind cases (mean speed, gust amplitude), m/s (seed §4.1)."""

_PKG = Path(__file__).resolve().parent

NUMERICS_SOURCES = (
    _PKG / "closed_loop.py",
    *sorted((_PKG / "controllers").glob("*.py")),
    _PKG / "wind.py",
    _PKG / "model.py",
    _PKG / "simulate.py",
    _PKG / "experiment.py",
    *[p for p in (_PKG / "linearize.py",) if p.exists()],
)
"""Source files that define a run's numbers; their hash is part of every cache key."""

RETUNE_SOURCES = (_PKG / "tune.py", _PKG / "objective.py", _PKG / "tune_run.py")
"""Extra sources in the key of retuned cells."""


def _sha(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def source_hash(files: Sequence[Path] = NUMERICS_SOURCES) -> str:
    """SHA-256 over the names and bytes of ``files`` (the numerics' source)."""
    h = hashlib.sha256()
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def library_versions() -> dict[str, str]:
    """Versions of the numerical libraries a run's last bits depend on."""
    import casadi
    import scipy

    return {"numpy": np.__version__, "scipy": scipy.__version__, "casadi": casadi.__version__}


def hinf_hash(K: ContinuousController | None) -> str | None:
    """SHA-256 of an H-inf controller's matrices (shapes and float64 bytes), or None."""
    if K is None:
        return None
    h = hashlib.sha256()
    for M in (K.A, K.B, K.C, K.D):
        a = np.ascontiguousarray(M, dtype=np.float64)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


# ------------------------------------------------------------------------------- cells


@dataclass(frozen=True)
class Cell:
    """One point of a sweep: a controller with its gain set at one wind, over its seeds.

    Attributes
    ----------
    kind : str
        ``"grid"`` (wind grid) or ``"param"`` (a parameter-sweep curve).
    label : str
        The controller entry's label.
    controller : str
    mean_speed : float
        Mean wind speed, m/s.
    gust_amplitude : float
        Gust amplitude (seed Eq. 35), m/s.
    seeds : tuple of int
    param : str or None
        The swept gain parameter (``"param"`` cells).
    value : float or None
        Its value, in its unit (:data:`lct_opt.gains.UNITS`).
    sweep : int or None
        Index of the parameter sweep in the spec.
    """

    kind: str
    label: str
    controller: str
    mean_speed: float
    gust_amplitude: float
    seeds: tuple[int, ...]
    param: str | None = None
    value: float | None = None
    sweep: int | None = None


@dataclass(frozen=True)
class ResolvedGains:
    """The gain set a cell runs with, and where it came from.

    Attributes
    ----------
    gains : GainSet
    hinf : ContinuousController or None
        The feedback block of ``hinf*`` controllers.
    source : str
        The gain source's description (``"default"``, ``"tuned (results/gains)"``, ...).
    file : str
        The gain-set file, relative to the repository when inside it.
    file_sha256 : str
    scenario : str or None
        The paper scenario whose tuned set was taken (``"tuned"`` sources).
    hinf_source : str or None
    """

    gains: GainSet
    hinf: ContinuousController | None
    source: str
    file: str
    file_sha256: str
    scenario: str | None = None
    hinf_source: str | None = None

    @property
    def hinf_hash(self) -> str | None:
        return hinf_hash(self.hinf)

    @property
    def content_hash(self) -> str:
        """SHA-256 of the gain values and the H-inf matrices: what the numbers depend on."""
        return _sha({"gains": self.gains.as_dict(), "hinf": self.hinf_hash})


def nearest_paper_scenario(mean_speed: float, gust_amplitude: float) -> str:
    """Name of the paper case nearest (Euclidean, m/s) to a wind; ties go to the stronger."""
    v, a = min(
        PAPER_POINTS,
        key=lambda p: (math.hypot(p[0] - mean_speed, p[1] - gust_amplitude), -p[0], -p[1]),
    )
    return f"v{v:g}-a{a:g}"


class _GainResolver:
    """Resolves (entry, wind) to gains, loading each file once."""

    def __init__(self, spec: SweepSpec, model: ModelData) -> None:
        self.spec = spec
        self.model = model
        self._files: dict[tuple[str, bool], tuple[GainSet, ContinuousController | None, str]] = {}
        """(file, force) -> (gains, the file's H-inf block or None, the file's sha256)."""
        self._hinf: dict[str, ContinuousController] = {}

    def _hinf_for(self, entry: ControllerEntry) -> ContinuousController:
        key = str(entry.hinf)
        if key not in self._hinf:
            self._hinf[key] = load_hinf(entry.hinf)
        return self._hinf[key]

    def _load(self, entry: ControllerEntry, path: Path, field_: str) -> tuple:
        ck = (str(path), entry.gains.force)
        if ck not in self._files:
            sha = file_sha256(path)
            if path.suffix == ".toml":
                self._files[ck] = (load_gains(path), None, sha)
            else:
                try:
                    gs = load_gainset(path, self.model, force=entry.gains.force)
                except ConfigError as exc:
                    raise ConfigError(
                        self.spec.path,
                        field_,
                        f"{exc.path}, field '{exc.field}': {exc.problem}",
                        f"{exc.fix} (in a sweep spec, force = true in the entry)",
                    ) from exc
                if gs.controller != entry.controller:
                    raise ConfigError(
                        self.spec.path,
                        field_,
                        f"{path} was tuned for {gs.controller!r}, the entry runs "
                        f"{entry.controller!r}",
                        f"set controller = {gs.controller!r} or use a gain set tuned for "
                        f"{entry.controller!r}",
                    )
                self._files[ck] = (gs.gains, gs.hinf, sha)
        return self._files[ck]

    def resolve(self, entry: ControllerEntry, mean_speed: float, gust: float) -> ResolvedGains:
        src: GainSource = entry.gains
        field_ = f"{entry.field}.gains" if entry.field else "gains"
        scenario = None
        if src.kind == "default":
            path = DEFAULT_GAINS_FILE
        elif src.kind == "file" and src.path is not None:
            path = src.path
        else:
            folder = src.path if src.path is not None else REPO_ROOT / "results" / "gains"
            if src.kind == "robust":
                path = folder / "robust.json"
            else:
                scenario = nearest_paper_scenario(mean_speed, gust)
                path = folder / f"{scenario}.json"
            if not path.is_file():
                what = (
                    "the robust gain set"
                    if src.kind == "robust"
                    else f"the tuned gain set of {scenario} (the paper case nearest "
                    f"{mean_speed:g} m/s, {gust:g} m/s)"
                )
                cmd = "lct-opt tune --robust" if src.kind == "robust" else "lct-opt tune --all"
                raise ConfigError(
                    self.spec.path,
                    field_,
                    f"{what} is missing: no file {path}",
                    f'run `{cmd}` first, set gains_dir to where they are, or use gains = "default"',
                )
        gains, file_hinf, sha = self._load(entry, path, field_)
        hinf = None
        hinf_src = None
        if entry.controller.startswith("hinf"):
            if file_hinf is not None and entry.hinf is None:
                hinf, hinf_src = file_hinf, f"{_display_path(path)} (feedback block)"
            else:
                hinf = self._hinf_for(entry)
                src_path = Path(hinf.source) if entry.hinf is None else entry.hinf
                hinf_src = _display_path(src_path) if src_path.exists() else hinf.source
        return ResolvedGains(
            gains,
            hinf,
            src.describe(),
            _display_path(path),
            sha,
            scenario,
            hinf_src,
        )


def expand_cells(spec: SweepSpec) -> list[Cell]:
    """All cells of a spec, in a fixed order: grid (controller, gust, speed), then curves."""
    cells = [
        Cell("grid", e.label, e.controller, v, a, spec.seeds)
        for e in spec.controllers
        for a in spec.gust_amplitudes
        for v in spec.mean_speeds
    ]
    for i, ps in enumerate(spec.param_sweeps):
        e = ps.entry
        for axis in ps.axes:
            for val in axis.values:
                cells.append(
                    Cell(
                        "param",
                        e.label,
                        e.controller,
                        ps.mean_speed,
                        ps.gust_amplitude,
                        ps.seeds,
                        axis.name,
                        val,
                        i,
                    )
                )
    return cells


@dataclass(frozen=True)
class _Planned:
    """A cell with its gains, its scenario and its cache key (driver side)."""

    cell: Cell
    entry: ControllerEntry
    resolved: ResolvedGains
    gains: GainSet
    scenario: Scenario
    definition: dict
    key: str
    sampling: Sampling | None = None


def _grid_entry(spec: SweepSpec, cell: Cell) -> ControllerEntry:
    if cell.kind == "param" and cell.sweep is not None:
        return spec.param_sweeps[cell.sweep].entry
    return next(e for e in spec.controllers if e.label == cell.label)


def plan_cells(spec: SweepSpec, model: ModelData) -> list[_Planned]:
    """Resolve every cell's gain set and compute its cache key."""
    resolver = _GainResolver(spec, model)
    common = {
        "cache_schema": CACHE_SCHEMA,
        "model_hash": model.hash,
        "package_version": package_version(),
        "numerics_hash": source_hash(),
        "libraries": library_versions(),
        "sim_options": asdict(SIM_OPTIONS),
    }
    retune_hash = source_hash(RETUNE_SOURCES)
    smp = spec.sampling.sampling(spec.base.dt)
    if not smp.ideal:
        common["sampling"] = asdict(smp)  # ideal sampling keeps the earlier cache keys
    out = []
    for cell in expand_cells(spec):
        entry = _grid_entry(spec, cell)
        res = resolver.resolve(entry, cell.mean_speed, cell.gust_amplitude)
        gains = res.gains
        if cell.param is not None and cell.value is not None:
            gains = gains.replace(**{cell.param: cell.value})
        sc = spec.base.with_wind(cell.mean_speed, cell.gust_amplitude)
        scen = asdict(sc)
        scen["window"] = list(sc.window)
        definition = {
            **common,
            "controller": cell.controller,
            "scenario": scen,
            "seeds": list(cell.seeds),
            "gains": gains.as_dict(),
            "hinf": res.hinf_hash,
            "retune": None
            if not entry.retune or entry.tuning_spec is None
            else {"spec_hash": entry.tuning_spec.hash, "sources": retune_hash},
        }
        out.append(_Planned(cell, entry, res, gains, sc, definition, _sha(definition), smp))
    return out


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
    hinf : ContinuousController or None
    model : ModelData
    cells : tuple of TaskCell
    """

    controller: str
    hinf: ContinuousController | None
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


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _retune(task: BatchTask, tc: TaskCell) -> tuple[GainSet, dict]:
    """Retune ``tc.gains`` at the cell's wind (lct_opt.tune_run.run_job); slow."""
    from lct_opt.tune_run import TuneJob, run_job

    if tc.retune is None:  # pragma: no cover - guarded by the caller
        raise ValueError("no tuning spec")
    spec = replace(tc.retune, controller=task.controller)
    with tempfile.TemporaryDirectory(prefix="lct_retune_") as tmp:
        res, path = run_job(
            TuneJob(tc.scenario.name, [tc.scenario]),
            spec,
            task.model,
            tc.gains,
            Path(tmp),
            hinf=task.hinf,
            show_progress=False,
        )
        doc = json.loads(path.read_text(encoding="utf-8"))
    return res.gains, doc


def run_batch(task: BatchTask) -> BatchOutcome:
    """Simulate every cell of a task (the function the executors map; no I/O)."""
    t0, c0 = time.perf_counter(), time.process_time()
    results = []
    for tc in task.cells:
        gains, retuned = tc.gains, None
        if tc.retune is not None:
            gains, doc = _retune(task, tc)
            retuned = {"params": gains.as_dict(), "gainset": doc}
        setup = setup_controller(task.controller, gains, task.hinf, task.sampling)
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


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class CellResult:
    """Scores of one cell over its seeds.

    Attributes
    ----------
    cell : Cell
    key : str
        Cache key (SHA-256 of the cell definition).
    rms_arcsec : tuple of float
        RMS pointing error over the scoring window per seed, arcsec (NaN where diverged).
    max_abs_arcsec : tuple of float
        Max |e| over the window per seed, arcsec (NaN where diverged).
    diverged : tuple of bool
    reason : str
        Why the first diverged seed diverged ("" when none did).
    sat_fraction : tuple of float
        Fraction of the window with the command saturated, per seed.
    spectral_radius : float
        Of the linearised fine-tracking loop (>= 1: unstable).
    gain_set : str
        Content hash of the entry's gain set (a key of :attr:`SweepResult.gain_sets`);
        ``param`` cells change ``cell.param`` to ``cell.value`` from it.
    retuned : dict or None
        The retuned gain set (``retune`` entries).
    """

    cell: Cell
    key: str
    rms_arcsec: tuple[float, ...]
    max_abs_arcsec: tuple[float, ...]
    diverged: tuple[bool, ...]
    reason: str
    sat_fraction: tuple[float, ...]
    spectral_radius: float
    gain_set: str
    retuned: dict | None = None

    @property
    def n_diverged(self) -> int:
        return int(sum(self.diverged))

    @property
    def mean(self) -> float:
        """Mean RMS over seeds, arcsec; NaN when any seed diverged."""
        return float("nan") if any(self.diverged) else float(np.mean(self.rms_arcsec))

    @property
    def std(self) -> float:
        """Sample standard deviation of the RMS over seeds, arcsec (0 for one seed)."""
        if any(self.diverged):
            return float("nan")
        return float(np.std(self.rms_arcsec, ddof=1)) if len(self.rms_arcsec) > 1 else 0.0

    def to_dict(self) -> dict:
        c = self.cell
        return {
            "key": self.key,
            "kind": c.kind,
            "label": c.label,
            "controller": c.controller,
            "mean_speed": c.mean_speed,
            "gust_amplitude": c.gust_amplitude,
            "param": c.param,
            "value": c.value,
            "sweep": c.sweep,
            "seeds": list(c.seeds),
            "rms_arcsec": [_finite(x) for x in self.rms_arcsec],
            "max_abs_arcsec": [_finite(x) for x in self.max_abs_arcsec],
            "diverged": list(self.diverged),
            "n_diverged": self.n_diverged,
            "reason": self.reason,
            "mean_rms_arcsec": _finite(self.mean),
            "std_rms_arcsec": _finite(self.std),
            "sat_fraction": list(self.sat_fraction),
            "spectral_radius": self.spectral_radius,
            "gain_set": self.gain_set,
            "retuned": None if self.retuned is None else self.retuned["params"],
        }


def _cell_result(p: _Planned, r: dict) -> CellResult:
    nan = float("nan")
    return CellResult(
        p.cell,
        p.key,
        tuple(nan if x is None else float(x) for x in r["rms_arcsec"]),
        tuple(nan if x is None else float(x) for x in r["max_abs_arcsec"]),
        tuple(bool(x) for x in r["diverged"]),
        str(r["reason"]),
        tuple(float(x) for x in r["sat_fraction"]),
        float(r["spectral_radius"]),
        p.resolved.content_hash,
        r.get("retuned"),
    )


@dataclass(frozen=True)
class SweepStats:
    """How a sweep ran (not part of its results).

    Attributes
    ----------
    cells_total : int
    cells_cached : int
        Read from the cache.
    cells_computed : int
        Simulated in this call.
    runs_computed : int
        Closed-loop runs simulated in this call.
    batches : int
        Tasks sent to the executor.
    batch_runs : int
        Target runs per task used.
    executor : str
    workers : int
    wall_s : float
        Wall time of the call, s.
    compute_s : float
        Sum over tasks of the wall time spent in the workers, s.
    cpu_s : float
        Sum over tasks of the workers' CPU time, s.
    """

    cells_total: int
    cells_cached: int
    cells_computed: int
    runs_computed: int
    batches: int
    batch_runs: int
    executor: str
    workers: int
    wall_s: float
    compute_s: float
    cpu_s: float = 0.0


@dataclass(frozen=True)
class SweepProgress:
    """Progress report passed to the callback after the cache scan and after each task.

    Attributes
    ----------
    cells_done, cells_total : int
        Cells finished (cached or computed) and in all.
    cells_cached, cells_computed : int
    batches_done, batches_total : int
    elapsed_s : float
        Since the computation started, s.
    eta_s : float or None
        Estimated time to finish, s (None until a task has returned).
    """

    cells_done: int
    cells_total: int
    cells_cached: int
    cells_computed: int
    batches_done: int
    batches_total: int
    elapsed_s: float
    eta_s: float | None

    @property
    def cells_remaining(self) -> int:
        return self.cells_total - self.cells_done


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep.

    Attributes
    ----------
    spec : SweepSpec
    cells : tuple of CellResult
        In :func:`expand_cells` order.
    gain_sets : dict
        Content hash to the gain set's description (parameters, file, hashes).
    provenance : dict
    stats : SweepStats
    out : Path
        The output folder (``results.json``, ``run.json``, ``cache/``).
    """

    spec: SweepSpec
    cells: tuple[CellResult, ...]
    gain_sets: dict[str, dict]
    provenance: dict
    stats: SweepStats
    out: Path
    document: dict = field(repr=False, default_factory=dict)

    def grid(self, label: str) -> np.ndarray:
        """Mean RMS per grid point, (n_gust, n_speed) arcsec; NaN where diverged."""
        spec = self.spec
        out = np.full((len(spec.gust_amplitudes), len(spec.mean_speeds)), np.nan)
        iv = {v: j for j, v in enumerate(spec.mean_speeds)}
        ia = {a: i for i, a in enumerate(spec.gust_amplitudes)}
        for c in self.cells:
            if c.cell.kind == "grid" and c.cell.label == label:
                out[ia[c.cell.gust_amplitude], iv[c.cell.mean_speed]] = c.mean
        return out

    @property
    def results_file(self) -> Path:
        return self.out / "results.json"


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


def _gain_set_doc(p: _Planned, model: ModelData) -> dict:
    r = p.resolved
    g = r.gains.as_dict()
    return {
        "source": r.source,
        "file": r.file,
        "file_sha256": r.file_sha256,
        "scenario": r.scenario,
        "params": {k: {"value": v, "unit": UNITS.get(k, "")} for k, v in g.items()},
        "K_p_model": model.K_p,
        "hinf": None
        if r.hinf is None
        else {"sha256": r.hinf_hash, "order": int(r.hinf.A.shape[0]), "source": r.hinf_source},
        "used_by": [],
    }


def _document(
    spec: SweepSpec, model: ModelData, planned: list[_Planned], cells: list[CellResult]
) -> tuple[dict, dict[str, dict], dict]:
    gain_sets: dict[str, dict] = {}
    for p, c in zip(planned, cells, strict=True):
        if c.gain_set not in gain_sets:
            gain_sets[c.gain_set] = _gain_set_doc(p, model)
        used = gain_sets[c.gain_set]["used_by"]
        tag = f"{c.cell.label} ({c.cell.kind})"
        if tag not in used:
            used.append(tag)
    base = spec.base
    prov = {
        "model_hash": model.hash,
        "model_file": _display_path(model.path),
        "calibration_file": _display_path(model.calibration_path),
        "spec_hash": spec.hash,
        "spec_file": _display_path(spec.path),
        "package_version": package_version(),
        "numerics_hash": source_hash(),
        "numerics_files": [_display_path(q) for q in NUMERICS_SOURCES],
        "libraries": library_versions(),
        "cache_schema": CACHE_SCHEMA,
        "base_scenario": {
            "name": base.name,
            "hash": base.hash,
            "dt_s": base.dt,
            "horizon_s": base.horizon,
            "window_s": list(base.window),
            "step_deg": base.step_deg,
            "gust_seed": base.seed,
            "gust_scaling": base.gust_scaling,
        },
        "seeds": list(spec.seeds),
        "seeding": "run seed s of every cell uses SeedSequence([gust_seed, s])",
        "sim_options": asdict(SIM_OPTIONS),
        "requirement_arcsec": REQUIREMENT_ARCSEC,
    }
    param_sweeps = []
    for i, ps in enumerate(spec.param_sweeps):
        base_cell = next(p for p in planned if p.cell.kind == "param" and p.cell.sweep == i)
        base_gains = base_cell.resolved.gains
        axes = []
        for a in ps.axes:
            bv = getattr(base_gains, a.name)
            if bv is None:  # K_p from the model file
                bv = model.K_p
            axes.append({"name": a.name, "unit": a.unit, "values": list(a.values), "base": bv})
        param_sweeps.append(
            {
                "label": ps.entry.label,
                "controller": ps.entry.controller,
                "gains": ps.entry.gains.describe(),
                "mean_speed": ps.mean_speed,
                "gust_amplitude": ps.gust_amplitude,
                "seeds": list(ps.seeds),
                "axes": axes,
                "base_gain_set": base_cell.resolved.content_hash,
            }
        )
    doc = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "name": spec.name,
        "spec": {"file": _display_path(spec.path), "hash": spec.hash, "text": spec.text},
        "axes": {
            "mean_speed": list(spec.mean_speeds),
            "gust_amplitude": list(spec.gust_amplitudes),
            "seeds": list(spec.seeds),
            "units": {"mean_speed": "m/s", "gust_amplitude": "m/s", "rms": "arcsec"},
        },
        "controllers": [
            {
                "label": e.label,
                "controller": e.controller,
                "gains": e.gains.describe(),
                "retune": e.retune,
            }
            for e in spec.controllers
        ],
        "param_sweeps": param_sweeps,
        "gain_sets": gain_sets,
        "provenance": prov,
        "cells": [c.to_dict() for c in cells],
    }
    return doc, gain_sets, prov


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
    lct_opt.executors.MissingExtraError
        The Dask executor was asked for without the ``dask`` extra installed.
    """
    options = options or SweepOptions()
    out = Path(out)
    cache = out / "cache"
    t0 = time.perf_counter()
    model = load_model(spec.model_file) if spec.model_file is not None else load_model()
    planned = plan_cells(spec, model)
    multiplicity: dict[str, int] = {}
    for p in planned:
        multiplicity[p.key] = multiplicity.get(p.key, 0) + 1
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
    n_total = len(planned)
    n_cached = sum(1 for p in planned if p.key in results)
    kind = executor.kind if executor is not None else options.executor.kind
    workers = 1 if kind == "serial" else options.executor.n_workers
    batches = make_batches(todo, model, options.batch_runs, workers)
    runs_todo = sum(len(p.cell.seeds) for p in todo)
    n_computed = 0
    runs_done = 0
    compute_s = 0.0
    cpu_s = 0.0
    t_start = [time.perf_counter()]

    def report(done_batches: int) -> None:
        if progress is None:
            return
        el = time.perf_counter() - t_start[0]
        eta = None if runs_done == 0 else el / runs_done * (runs_todo - runs_done)
        progress(
            SweepProgress(
                n_cached + n_computed,
                n_total,
                n_cached,
                n_computed,
                done_batches,
                len(batches),
                el,
                eta,
            )
        )

    report(0)
    if batches:
        if options.warm_up:
            _warm_up([b for b, _ in batches], spec.base)
            t_start[0] = time.perf_counter()  # the ETA counts simulation, not compilation
        own = executor is None
        ex = executor if executor is not None else make_executor(options.executor)
        try:
            for i, outcome in enumerate(ex.imap(run_batch, [b for b, _ in batches])):
                chunk = batches[i][1]
                for p, r in zip(chunk, outcome.results, strict=True):
                    atomic_write_json(
                        cache / f"{p.key}.json",
                        {"key": p.key, "definition": p.definition, "result": r},
                    )
                    results[p.key] = r
                    n_computed += multiplicity[p.key]
                    runs_done += len(p.cell.seeds)
                compute_s += outcome.compute_s
                cpu_s += outcome.cpu_s
                report(i + 1)
        finally:
            if own:
                ex.close()
    cells = [_cell_result(p, results[p.key]) for p in planned]
    doc, gain_sets, prov = _document(spec, model, planned, cells)
    atomic_write_json(out / "results.json", doc)
    stats = SweepStats(
        cells_total=n_total,
        cells_cached=n_cached,
        cells_computed=n_computed,
        runs_computed=runs_done,
        batches=len(batches),
        batch_runs=options.batch_runs,
        executor=kind,
        workers=workers,
        wall_s=time.perf_counter() - t0,
        compute_s=compute_s,
        cpu_s=cpu_s,
    )
    atomic_write_json(out / "run.json", {"stats": asdict(stats), "pid": os.getpid()})
    return SweepResult(spec, tuple(cells), gain_sets, prov, stats, out, doc)


def _warm_up(tasks: Sequence[BatchTask], base: Scenario) -> None:
    """Compile or load each loop structure once here (workers then load the cached object)."""
    done: set[str] = set()
    for t in tasks:
        nk = t.hinf.A.shape[0] if t.hinf is not None else 1
        st = LoopStructure.for_controller(t.controller, nk=nk)
        if st.key not in done:
            Simulator(st, base.dt, base.n_steps, SIM_OPTIONS)
            done.add(st.key)


def load_results(path: str | Path) -> dict:
    """Read a sweep's ``results.json`` (a folder or the file), checking its schema.

    Raises
    ------
    ConfigError
        Missing file, invalid JSON or another schema.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "results.json"
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ConfigError(
            p, "<file>", "no sweep results here", "run `lct-opt sweep SPEC --out DIR` first"
        ) from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(p, "<syntax>", f"not valid JSON ({exc})", "re-run the sweep") from exc
    if doc.get("schema") != SCHEMA:
        raise ConfigError(
            p, "schema", f"expected {SCHEMA!r}, got {doc.get('schema')!r}", "pass a sweep folder"
        )
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise ConfigError(
            p,
            "schema_version",
            f"unsupported {doc.get('schema_version')!r}",
            f"re-run the sweep with this version (schema {SCHEMA_VERSION})",
        )
    return doc
