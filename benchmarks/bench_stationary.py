"""Exact stationary RMS against a Monte Carlo estimate of equal accuracy.

One controller on one scenario (default P+LQR-DOB on v15-a6, gust_scaling = "expected"):

(a) the exact stationary RMS, ``lct_opt.analysis.stationary.stationary_rms`` end to end
(loop inputs,
    linearisation, wind filter, Lyapunov solves), median over repeats after a warm-up call;
    the first (cold) call, which also estimates the expected gust amplitude once per wind and
    horizon (cached), is reported separately, and so is the Lyapunov core alone;
(b) the Monte Carlo: a pilot of ``--pilot`` seeds gives the spread of the per-seed window
    mean squares, hence the number of seeds n for which the standard error of the RMS,
    ``std(m_i) / (2 sqrt(n) mean(m))``, equals ``--accuracy`` (1 %) of the RMS; its cost is
    n x the per-run time, the median over the pilot of one run's wind realisation
    (``wind.realize_batch``) plus its compiled simulation (``Simulator.raw``).

The exact figure is the long-run limit; on the default 20 s scenario the Monte Carlo
estimates the window's value, which for P+LQR-DOB is the same to within its error (the
window starts 10 loop time constants after the switch). Targets: exact < 50 ms, speed-up
>= 100x.

Run from anywhere::

    python benchmarks/bench_stationary.py              # human-readable
    python benchmarks/bench_stationary.py --json       # the same numbers as JSON

BLAS threads: the loop matrices are small (up to 27 states), where OpenBLAS thread start-up
dominates on a loaded machine (measured here: 33 ms per call with the default threads, 4 ms
with one). The benchmark sets ``OPENBLAS_NUM_THREADS=1`` unless it is already set; set it
yourself to measure another configuration.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from lct_opt.analysis.stationary import stationary_error, stationary_rms
from lct_opt.loop.linearize import discrete_loop
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.simulator import SimOptions, Simulator
from lct_opt.loop.structure import CI, CONTROLLER_NAMES, YI
from lct_opt.model import wind
from lct_opt.model.params import load_model
from lct_opt.model.plant import RAD2ARCSEC
from lct_opt.model.scenario import load_scenario
from lct_opt.model.wind.sampled import sampled_wind

TARGET_EXACT_S = 50e-3
"""Target: exact stationary RMS in under 50 ms."""
TARGET_SPEEDUP = 100.0
"""Target: at least 100x faster than a Monte Carlo of equal accuracy."""


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run(controller: str, scenario: str, pilot: int, accuracy: float, repeats: int) -> dict:
    model = load_model()
    sc = dataclasses.replace(load_scenario(scenario), gust_scaling="expected")
    setup = setup_controller(controller)

    t0 = time.perf_counter()
    exact = stationary_rms(setup, model, sc)
    cold = time.perf_counter() - t0
    t_exact = _median_time(lambda: stationary_rms(setup, model, sc), repeats)
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), sc.dt)
    w = sampled_wind(sc, model.wind)
    t_core = _median_time(lambda: stationary_error(loop.A, loop.Bd, loop.Ce, w, sc.dt), repeats)

    sim = Simulator(setup.structure, sc.dt, sc.n_steps, SimOptions(keep_traces=False))
    inp = setup.inputs(model, sc)
    mask = sim.window_weights(sc.window) > 0
    r = inp.c[CI["r"]]
    sim.raw(inp, wind.realize_batch(sc, model.wind, [0])[:, 0])  # warm-up
    per_run, ms = [], []
    for seed in range(pilot):
        t1 = time.perf_counter()
        T_d = wind.realize_batch(sc, model.wind, [seed])[:, 0]
        Y = sim.raw(inp, T_d)
        per_run.append(time.perf_counter() - t1)
        e = (r - Y[YI["theta_A"]]) * RAD2ARCSEC
        ms.append(float(np.mean(e[mask] ** 2)))
    ms_arr = np.array(ms)
    mean_ms = float(np.mean(ms_arr))
    rel_se_one = float(np.std(ms_arr, ddof=1) / (2.0 * mean_ms))  # relative SE of RMS, n = 1
    n_needed = math.ceil((rel_se_one / accuracy) ** 2)
    t_run = statistics.median(per_run)
    t_mc = n_needed * t_run
    return {
        "controller": controller,
        "scenario": sc.name,
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "exact_rms_arcsec": exact.rms_arcsec,
        "exact_bias_arcsec": exact.bias_arcsec,
        "exact_std_arcsec": exact.std_arcsec,
        "exact_median_s": t_exact,
        "exact_cold_s": cold,
        "lyapunov_core_median_s": t_core,
        "pilot_seeds": pilot,
        "pilot_rms_arcsec": math.sqrt(mean_ms),
        "pilot_rms_std_error_arcsec": math.sqrt(mean_ms) * rel_se_one / math.sqrt(pilot),
        "accuracy": accuracy,
        "mc_seeds_needed": n_needed,
        "mc_per_run_median_s": t_run,
        "mc_equal_accuracy_s": t_mc,
        "speedup": t_mc / t_exact,
        "target_exact_s": TARGET_EXACT_S,
        "target_speedup": TARGET_SPEEDUP,
        "meets_targets": bool(t_exact < TARGET_EXACT_S and t_mc / t_exact >= TARGET_SPEEDUP),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="p+lqrdob", choices=CONTROLLER_NAMES)
    ap.add_argument("--scenario", default="v15-a6")
    ap.add_argument("--pilot", type=int, default=64, help="pilot Monte Carlo seeds")
    ap.add_argument("--accuracy", type=float, default=0.01, help="relative SE of the RMS")
    ap.add_argument("--repeats", type=int, default=30, help="timed repeats of the exact RMS")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = run(a.controller, a.scenario, a.pilot, a.accuracy, a.repeats)
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(
        f"{res['controller']} on {res['scenario']} (gust_scaling expected), "
        f"OPENBLAS_NUM_THREADS={res['blas_threads']}"
    )
    print(
        f"  exact stationary RMS {res['exact_rms_arcsec']:.4f} arcsec "
        f"(bias {res['exact_bias_arcsec']:+.4f}, std {res['exact_std_arcsec']:.4f})"
    )
    print(
        f"  exact: median {res['exact_median_s'] * 1e3:.2f} ms per call "
        f"(target < {TARGET_EXACT_S * 1e3:.0f} ms); cold first call "
        f"{res['exact_cold_s'] * 1e3:.0f} ms; Lyapunov core "
        f"{res['lyapunov_core_median_s'] * 1e3:.2f} ms"
    )
    print(
        f"  pilot MC ({res['pilot_seeds']} seeds): RMS {res['pilot_rms_arcsec']:.4f} "
        f"+- {res['pilot_rms_std_error_arcsec']:.4f} arcsec"
    )
    print(
        f"  MC of equal accuracy ({res['accuracy']:.0%} of the RMS): "
        f"{res['mc_seeds_needed']} seeds x {res['mc_per_run_median_s'] * 1e3:.2f} ms "
        f"= {res['mc_equal_accuracy_s']:.2f} s"
    )
    print(
        f"  speed-up {res['speedup']:.0f}x (target >= {TARGET_SPEEDUP:.0f}x): "
        f"{'met' if res['meets_targets'] else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
