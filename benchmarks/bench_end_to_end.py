"""End-to-end cost of a closed-loop run: the batched path against the kernel and the reference.

Measured in one run, side by side, on the 20 s H-inf+LQR-DOB run of v15-a6 unless noted
(medians of interleaved repeats: the timed functions take turns within each repeat, so a
change in the machine's load hits them alike; the CPU time of the calling thread is given
beside the wall time because the two cores here are shared with other work):

(a) per run, in batches of 64 seeds: ``simulate`` end to end (loop inputs, wind, simulation,
    scores) on the batched path and on the reference path (``simulate_reference``); the
    kernels alone on a torque already made (the reference ``lct_sim`` one run per call, the
    batched kernel 64 runs per call, and its scalar variant one run per call); the wind
    alone (batched pre-pass, reference NumPy/SciPy) and NumPy's draws alone (the floor:
    the random numbers must not change, so NumPy draws them);
(b) the linear phase as a modal recursion (``linear_phase.py``, a prototype): its cost and
    its error against the kernel over the same steps, and how far the loop can be
    block-diagonalised with a bounded condition number;
(c) sweep throughput (``bench_sweep.py``'s workload, serial), batched against reference;
(d) the marginal cost of one more run through ``lct-opt simulate --runs N``, batched against
    ``--reference``, from the process wall times at several N;
(e) a scaling table: cost against the horizon, the seeds and the sweep cells, with the
    fitted line (constant + slope) and its worst relative residual;
(f) the RMS and its gradient (``Simulator.objective``) against one simulation, as
    ``bench_tuning.py`` measures them.

Run::

    python benchmarks/bench_end_to_end.py            # table
    python benchmarks/bench_end_to_end.py --json     # the same numbers as JSON
    python benchmarks/bench_end_to_end.py --quick    # fewer repeats, smaller tables
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_sweep  # noqa: E402
from linear_phase import ModalKernel, block_sizes  # noqa: E402

from lct_opt.loop import runs  # noqa: E402
from lct_opt.loop.codegen import SI  # noqa: E402
from lct_opt.loop.lanes import LaneTorque  # noqa: E402
from lct_opt.loop.scoring import window_steps  # noqa: E402
from lct_opt.loop.setup import setup_controller  # noqa: E402
from lct_opt.loop.simulator import SimOptions, Simulator  # noqa: E402
from lct_opt.loop.structure import YI  # noqa: E402
from lct_opt.model import wind  # noqa: E402
from lct_opt.model.params import load_model  # noqa: E402
from lct_opt.model.scenario import Scenario, load_scenario  # noqa: E402

CONTROLLER = "hinf+lqrdob"
SCENARIO = "v15-a6"
BATCH = 64
OPTS = SimOptions(keep_traces=False)
TARGETS = {
    "e2e_over_kernel_max": 1.3,
    "batched_over_single_kernel_min": 2.0,
    "e2e_per_run_max_s": 0.5e-3,
    "sweep_ratio_min": 2.5,
    "sweep_reference_runs_per_s_per_core": 135.0,
}


def interleaved(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, dict]:
    """Median wall and thread-CPU time of each function, s, the functions taking turns."""
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    names = list(fns)
    for r in range(repeats):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            t0, c0 = time.perf_counter(), time.thread_time()
            fns[name]()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.thread_time() - c0)
    return {
        k: {"wall_s": statistics.median(wall[k]), "cpu_s": statistics.median(cpu[k])} for k in fns
    }


def _draws(sc: Scenario, seeds: list[int], n: int) -> None:
    z0, e = np.empty(n), np.empty((sc.n_steps - 1, n))
    for s in seeds:
        wind.draw_noise(wind.run_rng(sc, s), z0, e)


def per_run(model, repeats: int) -> dict:
    """(a): medians per run of each part and path, and the ratios the targets are set on."""
    sc = load_scenario(SCENARIO)
    setup = setup_controller(CONTROLLER, model=model)
    seeds = list(range(BATCH))
    sim = Simulator(setup.structure, sc.dt, sc.n_steps, OPTS)
    inp = setup.inputs(model, sc)
    lanes = runs.wind_torque_lanes(sc, model, seeds)
    T = lanes.rows()
    singles = [LaneTorque.from_rows(T[i : i + 1]) for i in range(BATCH)]
    steps = window_steps(sim.window_weights(sc.window))
    kernel = sim._kernel()
    assert kernel is not None, "no compiler: the batched kernel is not available"
    n_filter = wind.gust_plan(sc, model.wind).filter.Ad.shape[0]
    fns = {
        "e2e_batched": lambda: runs.simulate(setup, sc, model, seeds, options=OPTS),
        "e2e_reference": lambda: runs.simulate_reference(setup, sc, model, seeds, options=OPTS),
        "kernel_reference": lambda: [sim.raw(inp, T[i]) for i in range(BATCH)],
        "kernel_batched": lambda: kernel.run(inp, lanes, steps, 30.0),
        "kernel_single": lambda: [kernel.run(inp, one, steps, 30.0) for one in singles],
        "wind_batched": lambda: runs.wind_torque_lanes(sc, model, seeds),
        "wind_reference": lambda: runs.wind_torque_batch_reference(sc, model, seeds),
        "draws": lambda: _draws(sc, seeds, n_filter),
    }
    for fn in fns.values():
        fn()  # warm: compiled objects loaded, caches filled
    med = interleaved(fns, repeats)
    per = {k: {u: v / BATCH for u, v in d.items()} for k, d in med.items()}
    res = runs.simulate(setup, sc, model, seeds, options=OPTS)
    return {
        "controller": CONTROLLER,
        "scenario": SCENARIO,
        "batch": BATCH,
        "vectorized": kernel.vectorized,
        "per_run": per,
        "breakdown_per_run_s": {k: v / BATCH for k, v in res.wall_breakdown.items()},
        "ratios": _ratios(per),
    }


def _ratios(per: dict) -> dict:
    out = {}
    for unit in ("wall_s", "cpu_s"):
        e2e = per["e2e_batched"][unit]
        out[unit] = {
            "e2e_batched_over_kernel_reference": e2e / per["kernel_reference"][unit],
            "e2e_batched_over_kernel_batched": e2e / per["kernel_batched"][unit],
            "kernel_single_over_batched": per["kernel_single"][unit] / per["kernel_batched"][unit],
            "kernel_reference_over_batched": per["kernel_reference"][unit]
            / per["kernel_batched"][unit],
            "e2e_reference_over_batched": per["e2e_reference"][unit] / e2e,
            "wind_reference_over_batched": per["wind_reference"][unit] / per["wind_batched"][unit],
            "e2e_batched_minus_draws_s": e2e - per["draws"][unit],
            "draws_share_of_e2e": per["draws"][unit] / e2e,
        }
    return out


def linear_phase(model, repeats: int) -> dict:
    """(b): the diagonal modal recursion against the kernel over the linear stretch."""
    sc = load_scenario(SCENARIO)
    setup = setup_controller(CONTROLLER, model=model)
    seeds = list(range(BATCH))
    sim = Simulator(setup.structure, sc.dt, sc.n_steps, OPTS)
    inp = setup.inputs(model, sc)
    kernel = sim._kernel()
    lanes = runs.wind_torque_lanes(sc, model, seeds)
    T = lanes.rows()
    k0, k1 = window_steps(sim.window_weights(sc.window))
    full = kernel.run(inp, lanes, (k0, k1), 30.0, traces=True)
    assert full.Y is not None
    sat = full.Y[:, YI["sat"]] > 0.5
    last_sat = max((int(np.flatnonzero(row)[-1]) if row.any() else 0) for row in sat)
    ks = max(last_sat, int(full.events[:, SI["k_switch"]].max())) + 2  # linear from here
    head = kernel.run(inp, LaneTorque.from_rows(T[:, :ks]), (0, 0), 30.0)
    modal = ModalKernel(setup.structure, inp, sc.dt)
    rest = LaneTorque.from_rows(T[:, ks:])
    win = (k0 - ks, k1 - ks)
    sums, first = modal.run(head.s_end, T[:, ks:], win)
    rms_kernel = np.sqrt(np.mean(full.ew**2, axis=1))
    rms_modal = np.sqrt(sums / (k1 - k0))
    med = interleaved(
        {
            "kernel": lambda: kernel.run(inp, rest, win, 30.0),
            "modal": lambda: modal.run(head.s_end, T[:, ks:], win),
        },
        repeats,
    )
    sizes, cond = block_sizes(modal.loop.A, 1e4)
    return {
        "linear_from_step": ks,
        "linear_steps": int(T.shape[1] - ks),
        "handbacks": int(np.sum(first >= 0)),
        "diagonal_cond": modal.modal.cond,
        "diagonal_max_rel_rms_error": float(np.max(np.abs(rms_modal - rms_kernel) / rms_kernel)),
        "per_run": {k: {u: v / BATCH for u, v in d.items()} for k, d in med.items()},
        "kernel_over_modal_cpu": med["kernel"]["cpu_s"] / med["modal"]["cpu_s"],
        "well_conditioned_blocks": sizes,
        "well_conditioned_cond": cond,
        "well_conditioned_macs_per_step": int(sum(k * k for k in sizes)),
        "diagonal_macs_per_step": int(sum(k * k for k in modal.modal.kinds)),
        "n_states": len(modal.loop.idx),
    }


def sweep(repeats: int, quick: bool) -> dict:
    """(c): bench_sweep's workload, serial, batched against the reference path."""
    from lct_opt.parallel.executors import Executor

    with tempfile.TemporaryDirectory(prefix="bench_e2e_") as d:
        tmp = Path(d)
        spec = bench_sweep._spec(tmp, 4, 3, 4) if quick else bench_sweep._spec(tmp, 8, 6, 4)
        ex = Executor()
        walls: dict[str, list[float]] = {"batched": [], "reference": []}
        count = 0
        try:
            for r in range(repeats + 1):
                for name in walls:
                    bench_sweep._use_reference_path(name == "reference")  # in-process worker
                    got = bench_sweep._sweep_once(ex, spec, tmp / f"{name}-{count}", "serial", 1)
                    count += 1
                    if r:  # the first round warms up
                        walls[name].append(got["wall_s"])
        finally:
            bench_sweep._use_reference_path(False)
    n = spec.n_runs
    out = {
        k: {"wall_s": statistics.median(v), "runs_per_s": n / statistics.median(v)}
        for k, v in walls.items()
    }
    out["runs"] = n
    out["ratio"] = out["batched"]["runs_per_s"] / out["reference"]["runs_per_s"]
    return out


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _cli_seconds(n: int, reference: bool) -> tuple[float, float, float]:
    """Process wall time, process CPU time and the reported ``wall_s`` of one command, s."""
    cmd = [sys.executable, "-m", "lct_opt", "simulate", "--controller", CONTROLLER]
    cmd += ["--runs", str(n), "--json"] + (["--reference"] if reference else [])
    t0, c0 = time.perf_counter(), _child_cpu()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True, env=dict(os.environ))
    wall, cpu = time.perf_counter() - t0, _child_cpu() - c0
    return wall, cpu, float(json.loads(proc.stdout)["wall_s"])


def cli_marginal(ns: list[int], repeats: int) -> dict:
    """(d): process wall time of ``lct-opt simulate --runs N`` and its fitted slope."""
    rows: dict[str, dict[int, list[tuple[float, float, float]]]] = {
        "batched": {n: [] for n in ns},
        "reference": {n: [] for n in ns},
    }
    for _ in range(repeats):
        for n in ns:
            for path in rows:
                rows[path][n].append(_cli_seconds(n, path == "reference"))
    out: dict = {}
    for path, by_n in rows.items():
        wall, cpu, rep = ([statistics.median(m[i] for m in by_n[n]) for n in ns] for i in range(3))
        slope, const = np.polyfit(ns, wall, 1)
        cslope, cconst = np.polyfit(ns, cpu, 1)
        out[path] = {
            "process_wall_s": dict(zip(ns, wall, strict=True)),
            "process_cpu_s": dict(zip(ns, cpu, strict=True)),
            "reported_wall_s": dict(zip(ns, rep, strict=True)),
            "marginal_s_per_run": float(slope),
            "fixed_s": float(const),
            "marginal_cpu_s_per_run": float(cslope),
            "fixed_cpu_s": float(cconst),
        }
    for unit in ("marginal_s_per_run", "marginal_cpu_s_per_run"):
        out[f"ratio_reference_over_batched_{unit}"] = out["reference"][unit] / out["batched"][unit]
    return out


def _fit(xs: list[float], ys: list[float]) -> dict:
    y = np.asarray(ys)
    slope, const = np.polyfit(xs, y, 1, w=1.0 / y)
    pred = const + slope * np.asarray(xs)
    resid = float(np.max(np.abs(pred - ys) / np.asarray(ys)))
    return {"constant_s": float(const), "slope_s": float(slope), "max_rel_residual": resid}


def scaling(model, repeats: int, quick: bool) -> dict:
    """(e): batched end-to-end cost against horizon, seeds and sweep cells, with fits.

    Each table's sizes take turns within every repeat (so the machine's load drifts over
    all of them alike); the lines are fitted to wall and CPU time by least squares on
    the relative error (weights 1/y), so small and large sizes count alike.
    """
    base = load_scenario(SCENARIO)
    setup = setup_controller(CONTROLLER, model=model)
    horizons = [10.0, 20.0, 50.0] if quick else [10.0, 20.0, 50.0, 100.0, 200.0]
    seeds_n = [1, 4, 16, 64] if quick else [1, 4, 16, 64, 256, 1024]
    cells_n = [1, 4, 16] if quick else [1, 4, 16, 64]

    def sim(sc: Scenario, seeds: list[int]) -> Callable[[], object]:
        return lambda: runs.simulate(setup, sc, model, seeds, options=OPTS)

    winds = [(float(v), float(a)) for v in np.linspace(6, 24, 8) for a in np.linspace(1, 11, 8)]

    def cells(C: int) -> Callable[[], object]:
        scs = [base.with_wind(v, a) for v, a in winds[:C]]
        fns = [sim(sc, [4 * i + j for j in range(4)]) for i, sc in enumerate(scs)]
        return lambda: [f() for f in fns]

    tables = {
        "horizon": {
            H: sim(replace(base, horizon=H, window=(H / 2, H)), list(range(16))) for H in horizons
        },
        "seeds": {S: sim(base, list(range(S))) for S in seeds_n},
        "cells": {C: cells(C) for C in cells_n},
    }
    out: dict = {"fits": {}}
    for name, fns in tables.items():
        for fn in fns.values():
            fn()  # warm
        med = interleaved({str(k): f for k, f in fns.items()}, repeats)
        per = 16 if name == "horizon" else 1  # the horizon table is per run
        xs = list(fns)
        out[name] = {x: {u: v / per for u, v in med[str(x)].items()} for x in xs}
        out["fits"][name] = {
            u: _fit([float(x) for x in xs], [out[name][x][u] for x in xs])
            for u in ("wall_s", "cpu_s")
        }
    return out


def gradient(model, repeats: int) -> dict:
    """(f): RMS + gradient (compiled adjoint) against one simulation, as bench_tuning."""
    sc = load_scenario(SCENARIO)
    setup = setup_controller(CONTROLLER, model=model)
    sim = Simulator(setup.structure, sc.dt, sc.n_steps, OPTS)
    inp = setup.inputs(model, sc)
    inp_s = setup.inputs(model, sc, smooth_eps=0.05)
    W = runs.wind_torque_batch(sc, model, [0])
    sim.raw(inp, W[0])
    sim.objective(inp_s, W[0], sc.window)
    med = interleaved(
        {
            "sim_reference": lambda: sim.raw(inp, W[0]),
            "sim_batched_one": lambda: sim.run(inp, W, sc.window),
            "rms_and_gradient": lambda: sim.objective(inp_s, W[0], sc.window),
        },
        repeats,
    )
    return {
        "median_s": {k: v["wall_s"] for k, v in med.items()},
        "median_cpu_s": {k: v["cpu_s"] for k, v in med.items()},
        "gradient_over_sim": med["rms_and_gradient"]["wall_s"] / med["sim_reference"]["wall_s"],
        "gradient_over_sim_cpu": med["rms_and_gradient"]["cpu_s"] / med["sim_reference"]["cpu_s"],
    }


def _ms(x: float) -> str:
    return f"{x * 1e3:8.3f}"


def report(res: dict) -> str:
    """Human-readable tables of the measurements."""
    return "\n".join(_report_per_run(res) + _report_rest(res))


def _report_per_run(res: dict) -> list[str]:
    a, L = res["per_run"], []
    p, rw, rc = a["per_run"], a["ratios"]["wall_s"], a["ratios"]["cpu_s"]
    L += [
        f"(a) {a['controller']} on {a['scenario']}, 20 s, batches of {a['batch']}; medians of "
        f"{res['repeats']} interleaved repeats, per run (ms); kernel vectorised: {a['vectorized']}",
        f"  {'':34s} {'wall':>8s} {'cpu':>8s}",
    ]
    labels = {
        "e2e_batched": "end to end, batched (simulate)",
        "e2e_reference": "end to end, reference",
        "kernel_reference": "kernel: reference lct_sim, 1/call",
        "kernel_batched": "kernel: batched, 64/call",
        "kernel_single": "kernel: batched code, 1/call",
        "wind_batched": "wind: compiled pre-pass",
        "wind_reference": "wind: reference (NumPy/SciPy)",
        "draws": "NumPy draws alone (the floor)",
    }
    for k, lab in labels.items():
        L.append(f"  {lab:34s} {_ms(p[k]['wall_s'])} {_ms(p[k]['cpu_s'])}")
    L.append(
        "  breakdown of wall_s (ms/run): "
        + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in a["breakdown_per_run_s"].items())
    )
    t = TARGETS
    L += [
        "  ratios (wall | cpu):",
        f"    end to end / reference kernel    {rw['e2e_batched_over_kernel_reference']:6.2f} | "
        f"{rc['e2e_batched_over_kernel_reference']:6.2f}   (target <= {t['e2e_over_kernel_max']})",
        f"    end to end / batched kernel      {rw['e2e_batched_over_kernel_batched']:6.2f} | "
        f"{rc['e2e_batched_over_kernel_batched']:6.2f}",
        f"    single-run / batched kernel      {rw['kernel_single_over_batched']:6.2f} | "
        f"{rc['kernel_single_over_batched']:6.2f}   "
        f"(target >= {t['batched_over_single_kernel_min']})",
        f"    reference / batched kernel       {rw['kernel_reference_over_batched']:6.2f} | "
        f"{rc['kernel_reference_over_batched']:6.2f}",
        f"    reference / batched end to end   {rw['e2e_reference_over_batched']:6.2f} | "
        f"{rc['e2e_reference_over_batched']:6.2f}",
        f"    reference / batched wind         {rw['wind_reference_over_batched']:6.2f} | "
        f"{rc['wind_reference_over_batched']:6.2f}",
        f"    end to end per run {p['e2e_batched']['wall_s'] * 1e3:.3f} ms wall, "
        f"{p['e2e_batched']['cpu_s'] * 1e3:.3f} ms cpu "
        f"(target < {t['e2e_per_run_max_s'] * 1e3:g} ms); "
        f"without the draws {rw['e2e_batched_minus_draws_s'] * 1e3:.3f} | "
        f"{rc['e2e_batched_minus_draws_s'] * 1e3:.3f} ms; draws are "
        f"{100 * rc['draws_share_of_e2e']:.0f} % of it (cpu)",
    ]
    return L


def _report_rest(res: dict) -> list[str]:
    t, L = TARGETS, []
    b = res["linear_phase"]
    L += [
        "",
        f"(b) linear phase from step {b['linear_from_step']} ({b['linear_steps']} steps), "
        f"{b['n_states']} states, {BATCH} runs:",
        f"    diagonal modal recursion: cond(W) = {b['diagonal_cond']:.3g}, max rel. RMS error "
        f"{b['diagonal_max_rel_rms_error']:.2e} (spec 1e-9), hand-backs {b['handbacks']}",
        "    per run over those steps (cpu ms): kernel "
        f"{b['per_run']['kernel']['cpu_s'] * 1e3:.3f}, modal "
        f"{b['per_run']['modal']['cpu_s'] * 1e3:.3f} "
        f"(kernel/modal {b['kernel_over_modal_cpu']:.2f})",
        f"    block-diagonal with cond <= 1e4: blocks {b['well_conditioned_blocks']} (cond "
        f"{b['well_conditioned_cond']:.3g}), {b['well_conditioned_macs_per_step']} MACs/step "
        f"against {b['diagonal_macs_per_step']} for the diagonal form",
    ]
    c = res["sweep"]
    ref_core = c["reference"]["runs_per_s"]
    L += [
        "",
        f"(c) sweep, serial, {c['runs']} runs: batched {c['batched']['runs_per_s']:.1f} runs/s, "
        f"reference {ref_core:.1f} runs/s: {c['ratio']:.2f}x (target >= {t['sweep_ratio_min']}x); "
        f"against the issue's {t['sweep_reference_runs_per_s_per_core']:g} runs/s: "
        f"{c['batched']['runs_per_s'] / t['sweep_reference_runs_per_s_per_core']:.2f}x",
    ]
    return L + _report_tables(res)


def _report_tables(res: dict) -> list[str]:
    d, L = res["cli"], []
    L += ["", "(d) lct-opt simulate --runs N: process wall s / cpu s (reported wall_s):"]
    for path in ("batched", "reference"):
        r = d[path]
        cells = ", ".join(
            f"N={n}: {w:.2f}/{r['process_cpu_s'][n]:.2f} ({r['reported_wall_s'][n]:.3f})"
            for n, w in r["process_wall_s"].items()
        )
        L.append(
            f"    {path:9s} {cells}; marginal {r['marginal_s_per_run'] * 1e3:.2f} ms/run wall, "
            f"{r['marginal_cpu_s_per_run'] * 1e3:.2f} cpu; fixed {r['fixed_s']:.2f} s wall, "
            f"{r['fixed_cpu_s']:.2f} cpu"
        )
    L.append(
        "    marginal cost, reference / batched: "
        f"{d['ratio_reference_over_batched_marginal_s_per_run']:.2f}x wall, "
        f"{d['ratio_reference_over_batched_marginal_cpu_s_per_run']:.2f}x cpu"
    )
    e = res["scaling"]
    L += ["", "(e) scaling, batched, end to end (wall / cpu):"]
    units = {"horizon": ("ms per run, 16 runs", 1e3), "seeds": ("s", 1.0), "cells": ("s", 1.0)}
    heads = {"horizon": "horizon (s)", "seeds": "seeds (20 s)", "cells": "cells of 4 seeds"}
    for name, (unit, f) in units.items():
        cells = ", ".join(
            f"{x:g}: {v['wall_s'] * f:.3f}/{v['cpu_s'] * f:.3f}" for x, v in e[name].items()
        )
        L.append(f"    {heads[name]:17s} [{unit}] {cells}")
    per = {"horizon": "simulated s", "seeds": "seed", "cells": "cell"}
    for name, fits in e["fits"].items():
        for u, fit in fits.items():
            L.append(
                f"    fit {name:8s} {u[:-2]:4s} constant {fit['constant_s'] * 1e3:9.3f} ms, "
                f"slope {fit['slope_s'] * 1e3:8.4f} ms per {per[name]}, "
                f"max rel. residual {100 * fit['max_rel_residual']:.1f} %"
            )
    g = res["gradient"]
    L += [
        "",
        "(f) RMS + gradient (compiled adjoint) / one simulation (reference lct_sim): "
        f"{g['gradient_over_sim']:.2f}x wall, {g['gradient_over_sim_cpu']:.2f}x cpu ("
        + ", ".join(f"{k} {v * 1e3:.2f} ms" for k, v in g["median_s"].items())
        + " wall)",
    ]
    return L


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="fewer repeats, smaller tables")
    ap.add_argument("--repeats", type=int, default=None, help="repeats of each measurement")
    args = ap.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 7)
    model = load_model()
    load0 = os.getloadavg()[0]
    res: dict = {"repeats": repeats}
    res["per_run"] = per_run(model, repeats)
    res["linear_phase"] = linear_phase(model, repeats)
    res["sweep"] = sweep(max(1, repeats // 3), args.quick)
    ns = [1, 16, 64] if args.quick else [1, 16, 64, 256]
    res["cli"] = cli_marginal(ns, max(1, repeats // 3))
    res["scaling"] = scaling(model, max(1, repeats // 2), args.quick)
    res["gradient"] = gradient(model, repeats)
    res["load_average_1min"] = [load0, os.getloadavg()[0]]
    if args.json:
        print(json.dumps(res, indent=2, default=str))
    else:
        print(report(res))
        print(
            f"\n1-min load average {load0:.1f} before, "
            f"{res['load_average_1min'][1]:.1f} after (2 cores)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
