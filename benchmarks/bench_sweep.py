"""Sweep throughput: serial vs the local process pool vs Dask, on the same workload.

Dask runs twice: as ``lct-opt sweep`` starts it (the workers' malloc thresholds fixed by
``lct_opt.parallel.allocator``) and as ``--keep-allocator`` leaves it (``dask-env``: the nanny's
``MALLOC_TRIM_THRESHOLD_`` in force), which shows why the first exists.

The workload is one sweep spec (written to a temporary folder): the four controllers on a
wind grid of the 20 s v15-a6 settings, every cell computed afresh (a new output folder per
repeat, so nothing comes from the cache). Each executor is started, warmed up by one untimed
sweep (imports, shared objects loaded in every worker), timed over the repeats and closed
before the next starts, so no idle executor shares the cores; the figures are medians.

Reported:

* throughput in closed-loop runs per second, and per second per core;
* parallel efficiency = throughput_parallel / (n_workers * throughput_serial), target >= 80 %;
* the Dask per-task overhead: the median over repeats of (wall time / n) for n no-op tasks
  mapped and gathered, and the median round trip of one no-op task; the same for the pool;
* the CPU share: the workers' CPU time / (n_workers * wall time); well below 100 % means the
  cores were shared with other work during the measurement (the efficiency then says more
  about the machine than about the executor);
* the per-batch overhead: the median, for one real task of the workload sent alone, of its
  wall time through the executor minus its compute time in the worker;
* the batch size the sweep uses (lct_opt.studies.sweep.batch.BATCH_RUNS) and why.

Run::

    python benchmarks/bench_sweep.py            # table
    python benchmarks/bench_sweep.py --json     # the same numbers as JSON
    python benchmarks/bench_sweep.py --quick    # a smaller grid, one repeat
    python benchmarks/bench_sweep.py --reference  # also serial on the reference path

With ``--reference`` the serial executor runs the workload a second time on the simulator's
reference path (``lct_opt.loop.runs.simulate_reference``: the wind by NumPy and SciPy, one
compiled call per run), the in-repo baseline of the batched path's throughput.

The machine may be shared and noisy: compare the medians, and the ratios more than the times.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from lct_opt.model.params import load_model
from lct_opt.parallel.executors import DaskExecutor, Executor, ExecutorOptions, LocalExecutor
from lct_opt.studies.sweep.batch import BATCH_RUNS, BatchTask, make_batches, run_batch
from lct_opt.studies.sweep.plan import plan_cells
from lct_opt.studies.sweep.run import SweepOptions, run_sweep
from lct_opt.studies.sweep.spec import SweepSpec, load_sweep_spec

TARGET_EFFICIENCY = 0.80
"""Target parallel efficiency on the cores of this machine."""

NOOP_TASKS = 200
"""No-op tasks per overhead measurement."""

PARALLEL = ("local", "dask", "dask-env")
"""The parallel executors timed; ``dask-env`` is Dask with ``--keep-allocator``."""


def _spec(folder: Path, n_speeds: int, n_gusts: int, seeds: int) -> SweepSpec:
    text = f"""
controllers = ["p", "hinf", "p+lqrdob", "hinf+lqrdob"]
[sweep]
name = "bench"
base_scenario = "v15-a6"
seeds = {seeds}
[grid]
mean_speed = {{ start = 6.0, stop = 24.0, num = {n_speeds} }}
gust_amplitude = {{ start = 1.0, stop = 11.0, num = {n_gusts} }}
"""
    p = folder / "bench.toml"
    p.write_text(text)
    return load_sweep_spec(p)


def _noop(x: int) -> int:
    return x


def _task_overhead(ex: Executor, repeats: int) -> dict[str, float]:
    """Median wall time per no-op task (n mapped at once) and of one round trip, s."""
    per_task, single = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ex.map(_noop, list(range(NOOP_TASKS)))
        per_task.append((time.perf_counter() - t0) / NOOP_TASKS)
        for i in range(10):
            t0 = time.perf_counter()
            ex.map(_noop, [i])
            single.append(time.perf_counter() - t0)
    return {"per_task_s": statistics.median(per_task), "round_trip_s": statistics.median(single)}


def _batch_overhead(ex: Executor, task: BatchTask, repeats: int) -> float:
    """Median over repeats of (wall time of one real task through ``ex`` - its compute), s.

    This is what a task costs beyond its simulation: pickling the task (model, scenarios,
    gains, H-inf matrices), scheduling, the worker's call and sending the scores back.
    """
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        (outcome,) = ex.map(run_batch, [task])
        out.append(time.perf_counter() - t0 - outcome.compute_s)
    return statistics.median(out)


def _sweep_once(ex: Executor, spec: SweepSpec, out: Path, kind: str, workers: int) -> dict:
    opts = ExecutorOptions(ex.kind, workers=workers)  # recorded in the stats; ex runs the work
    res = run_sweep(spec, out, SweepOptions(opts), executor=ex)
    s = res.stats
    return {"wall_s": s.wall_s, "runs": s.runs_computed, "tasks": s.batches, "cpu_s": s.cpu_s}


def _print_rows(out: dict) -> None:
    """One table row per executor timed."""
    for k in ("serial", "serial-ref", *PARALLEL):
        if k not in out:
            continue
        r = out[k]
        if "skipped" in r:
            print(f"{k:9s} skipped: {r['skipped']}")
            continue
        eff = f"{100 * r['efficiency']:.0f} %" if "efficiency" in r else "—"
        noop = f"{1e3 * r['per_task_s']:.2f} ms" if "per_task_s" in r else "—"
        rt = f"{1e3 * r['round_trip_s']:.2f} ms" if "round_trip_s" in r else "—"
        pb = f"{1e3 * r['per_batch_overhead_s']:.1f} ms" if "per_batch_overhead_s" in r else "—"
        print(
            f"{k:9s} {r['wall_s']:8.2f} {r['runs_per_s']:8.1f} {r['runs_per_s_per_core']:12.1f} "
            f"{eff:>6s} {r['tasks']:6d} {100 * r['cpu_share']:8.0f}% {noop:>11s} {rt:>11s} "
            f"{pb:>10s}"
        )


def _use_reference_path(on: bool) -> None:
    """Make the sweep's in-process worker function the reference path (or the batched one)."""
    from lct_opt.loop import runs
    from lct_opt.studies.sweep import batch

    batch.simulate = runs.simulate_reference if on else runs.simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="smaller grid, one repeat")
    ap.add_argument("--workers", type=int, default=0, help="parallel workers (0: cores)")
    ap.add_argument(
        "--reference", action="store_true", help="also time serial on the reference path"
    )
    args = ap.parse_args()
    workers = args.workers or (os.cpu_count() or 1)
    repeats = 1 if args.quick else 3
    load0 = os.getloadavg()
    out: dict = {"workers": workers, "repeats": repeats}
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as d:
        tmp = Path(d)
        spec = _spec(tmp, 4, 3, 4) if args.quick else _spec(tmp, 8, 6, 4)
        out["runs_per_sweep"] = spec.n_runs
        model = load_model()
        first_task = make_batches(plan_cells(spec, model), model)[0][0]
        makers = {"serial": (lambda: Executor(), 1)}
        if args.reference:
            makers["serial-ref"] = (lambda: Executor(), 1)
        makers["local"] = (lambda: LocalExecutor(workers), workers)
        makers["dask"] = (lambda: DaskExecutor(workers), workers)
        # The same cluster with the workers' malloc left as Dask's nanny sets it
        # (MALLOC_TRIM_THRESHOLD_), to show what lct_opt.parallel.allocator is for.
        makers["dask-env"] = (lambda: DaskExecutor(workers, tune_allocator=False), workers)
        # One executor alive at a time: idle Dask workers (heartbeats, event loops) and an idle
        # pool would otherwise share the two cores with the one being timed.
        for kind, (make, n) in makers.items():
            try:
                ex = make()
            except ImportError as exc:  # MissingExtraError: the dask extra is not installed
                out[kind] = {"skipped": str(exc)}
                continue
            _use_reference_path(kind == "serial-ref")
            try:
                _sweep_once(ex, spec, tmp / f"warm-{kind}", kind, n)  # imports, shared objects
                walls, share = [], []
                for r in range(repeats):
                    got = _sweep_once(ex, spec, tmp / f"{kind}-{r}", kind, n)
                    walls.append(got["wall_s"])
                    share.append(got["cpu_s"] / (n * got["wall_s"]))
                    out.setdefault(kind, {}).update(runs=got["runs"], tasks=got["tasks"])
                wall = statistics.median(walls)
                runs = out[kind]["runs"]
                out[kind].update(
                    wall_s=wall,
                    runs_per_s=runs / wall,
                    runs_per_s_per_core=runs / wall / n,
                    cpu_share=statistics.median(share),
                )
                if kind not in ("serial", "serial-ref"):
                    out[kind].update(_task_overhead(ex, repeats))
                    out[kind]["per_batch_overhead_s"] = _batch_overhead(ex, first_task, repeats)
            finally:
                _use_reference_path(False)
                ex.close()
    out["load_average_1min"] = [load0[0], os.getloadavg()[0]]
    base = out["serial"]["runs_per_s"]
    if "runs_per_s" in out.get("serial-ref", {}):
        out["serial_over_reference"] = base / out["serial-ref"]["runs_per_s"]
    for k in PARALLEL:
        if "runs_per_s" in out.get(k, {}):
            out[k]["efficiency"] = out[k]["runs_per_s"] / (workers * base)
    run_ms = 1e3 / base
    task_s = BATCH_RUNS * run_ms / 1e3
    dask_ovh = out.get("dask", {}).get("per_batch_overhead_s")
    out["batch"] = {
        "batch_runs": BATCH_RUNS,
        "serial_ms_per_run": run_ms,
        "task_s": task_s,
        "task_over_dask_batch_overhead": None if not dask_ovh else task_s / dask_ovh,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(
        f"workload: {spec.n_runs} closed-loop runs of 20 s (4 controllers, "
        f"{len(spec.mean_speeds)} x {len(spec.gust_amplitudes)} winds, {len(spec.seeds)} seeds); "
        f"{workers} workers; median of {repeats}; 1-min load average "
        f"{out['load_average_1min'][0]:.1f} before, {out['load_average_1min'][1]:.1f} after"
    )
    print(
        f"{'executor':9s} {'wall s':>8s} {'runs/s':>8s} {'runs/s/core':>12s} {'eff.':>6s} "
        f"{'tasks':>6s} {'CPU share':>9s} {'no-op task':>11s} {'round trip':>11s} "
        f"{'per batch':>10s}"
    )
    _print_rows(out)
    b = out["batch"]
    ratio = b["task_over_dask_batch_overhead"]
    print(
        f"\nbatch size: {BATCH_RUNS} runs per task (studies.sweep.batch.BATCH_RUNS) = about "
        f"{b['task_s']:.2f} s of simulation at {b['serial_ms_per_run']:.1f} ms per run"
        + (f", {ratio:.0f} x the Dask per-batch overhead" if ratio else "")
        + "; long enough that the overhead is negligible, short enough that a 1000-cell sweep "
        "still makes ~100 tasks to balance over the workers and to checkpoint at."
    )
    if "serial_over_reference" in out:
        print(f"serial, batched path / reference path: {out['serial_over_reference']:.2f}x")
    for k in PARALLEL:
        e = out.get(k, {}).get("efficiency")
        if e is not None:
            verdict = "meets" if e >= TARGET_EFFICIENCY else "misses"
            print(
                f"{k}: parallel efficiency {100 * e:.0f} % ({verdict} the "
                f"{100 * TARGET_EFFICIENCY:.0f} % target)"
            )


if __name__ == "__main__":
    main()
