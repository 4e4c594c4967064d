"""Timing of the tuning objective and the tuner, beside one plain simulation.

Measures, on this machine, in one run:

(a) one compiled 20 s closed-loop simulation of the tuned controller (``Simulator.raw``);
(b) the RMS and its exact gradient with respect to all seven DOB-CPC parameters
    (L2, lam, Q, R, k_b, k_f, delta_h) from the compiled reverse-mode function, with the
    implicit-function derivatives of the ARE for Q and R included (``value_and_jacobian``
    with one seed), and the exact evaluation of the same seed (``evaluate``);
(c) one scenario's two-stage tuning with the shipped spec (``tuning/dob_cpc.toml``);
(d) with ``--all``: the nine scenarios in turn, as ``lct-opt tune --all`` runs them.

Targets (issue): (b)/(a) at most 4; (c) under 60 s; (d) under 10 minutes.

    python benchmarks/bench_tuning.py [--controller hinf+lqrdob] [--all] [--json]

Medians over repeats, the timed functions taking turns within each repeat (the machines
are shared and noisy; the ratios are what to compare).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from lct_opt.controllers.gains import load_gains
from lct_opt.loop.runs import wind_torque_batch
from lct_opt.model.params import load_model
from lct_opt.model.scenario import list_scenarios, load_scenario
from lct_opt.tuning.objective import TuningObjective
from lct_opt.tuning.run import TuneJob, run_job
from lct_opt.tuning.spec import ParamSpec, load_tuning_spec


def interleaved_medians(fns: dict, repeats: int) -> dict[str, float]:
    """Median wall time of each ``fn(k)``, k = 0 .. repeats - 1, s.

    The functions take turns within each repeat, so a change in the machine's load during
    the run affects all of them alike and their ratios stay meaningful.
    """
    ts: dict[str, list[float]] = {name: [] for name in fns}
    for k in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn(k)
            ts[name].append(time.perf_counter() - t0)
    return {name: statistics.median(v) for name, v in ts.items()}


def points(u0: np.ndarray, repeats: int, first: int = 1) -> list[np.ndarray]:
    """Distinct unit-box points near ``u0``, one per repeat, as an optimiser visits them:
    nothing computed for one point (the LQR gains) is reused for the next."""
    step = 1e-4 * np.linspace(1.0, 2.0, u0.size)
    return [np.clip(u0 + (first + k) * step, 0.0, 1.0) for k in range(repeats)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default=None, help="default: the spec's controller")
    ap.add_argument("--scenario", default="v15-a6")
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--all", action="store_true", help="also time the nine-scenario tuning")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    model = load_model()
    base = load_gains()
    spec = load_tuning_spec()
    if args.controller:
        spec = dataclasses.replace(spec, controller=args.controller)
    seven = spec.params + tuple(
        p for p in (ParamSpec("Q", 1.0, 100.0, "log"),) if p.name not in spec.names
    )
    spec7 = dataclasses.replace(spec, params=seven)
    sc = load_scenario(args.scenario)
    obj = TuningObjective(spec7, [sc], model, base, seeds=(0,))
    sim = obj.sims[0]
    u0 = obj.start()
    inp = obj.setup.inputs(model, sc)
    W = wind_torque_batch(sc, model, [0])[0]
    eps = spec.optimizer.smooth_eps
    sim.raw(inp, W)
    obj.value_and_jacobian(u0, eps)

    inp_s = obj.setup.inputs(model, sc, smooth_eps=eps)
    us = points(u0, args.repeats)
    us_eval = points(u0, args.repeats, first=args.repeats + 1)  # not visited yet
    t = interleaved_medians(
        {
            "sim": lambda k: sim.raw(inp, W),
            "grad_core": lambda k: sim.objective(inp_s, W, sc.window),
            "grad": lambda k: obj.value_and_jacobian(us[k], eps),
            "eval": lambda k: obj.evaluate(us_eval[k]),
        },
        args.repeats,
    )
    t_sim, t_grad_core, t_grad, t_eval = t["sim"], t["grad_core"], t["grad"], t["eval"]

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res, _ = run_job(TuneJob(sc.name, [sc]), spec, model, base, Path(tmp), show_progress=False)
        t_tune = time.perf_counter() - t0
        t_all = None
        if args.all:
            t0 = time.perf_counter()
            for name in list_scenarios():
                run_job(
                    TuneJob(name, [load_scenario(name)]),
                    spec,
                    model,
                    base,
                    Path(tmp),
                    show_progress=False,
                )
            t_all = time.perf_counter() - t0

    out = {
        "controller": spec.controller,
        "scenario": sc.name,
        "tuned_parameters_for_gradient": list(spec7.names),
        "sim_s": t_sim,
        "rms_and_gradient_compiled_s": t_grad_core,
        "rms_and_gradient_full_s": t_grad,
        "exact_evaluation_s": t_eval,
        "ratio_gradient_compiled_over_sim": t_grad_core / t_sim,
        "ratio_gradient_full_over_sim": t_grad / t_sim,
        "tune_one_scenario_s": t_tune,
        "tune_one_heldout_default": res.baseline_heldout,
        "tune_one_heldout_tuned": res.heldout,
        "tune_all_s": t_all,
        "targets": {"gradient_ratio_max": 4.0, "tune_one_s_max": 60.0, "tune_all_s_max": 600.0},
    }
    out["pass"] = bool(
        out["ratio_gradient_full_over_sim"] <= 4.0
        and t_tune < 60.0
        and (t_all is None or t_all < 600.0)
    )
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"controller {spec.controller} on {sc.name}; medians over {args.repeats} repeats")
    print(f"  one 20 s simulation                     {t_sim * 1e3:8.2f} ms")
    print(
        f"  RMS + gradient (7 params), compiled     {t_grad_core * 1e3:8.2f} ms  "
        f"= {t_grad_core / t_sim:.2f} x simulation"
    )
    print(
        f"  RMS + gradient incl. ARE sensitivities  {t_grad * 1e3:8.2f} ms  "
        f"= {t_grad / t_sim:.2f} x simulation   (target <= 4)"
    )
    print(f"  exact evaluation (scores, stability)    {t_eval * 1e3:8.2f} ms")
    print(
        f"  two-stage tuning of {sc.name}            {t_tune:8.1f} s    (target < 60 s); "
        f"held-out {res.baseline_heldout:.3f} -> {res.heldout:.3f} arcsec"
    )
    if t_all is not None:
        print(f"  tuning all nine scenarios               {t_all:8.1f} s    (target < 600 s)")
    print("PASS" if out["pass"] else "FAIL", "against the targets")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
