"""Timing of constrained tuning (issue: deployable gain sets), beside the free tuning it extends.

Measures, on this machine, in one run:

(a) one candidate of the global stage: the hard constraints on the nominal plant and the
    38-plant ensemble (32 drawn, 6 corner plants) plus the stationary objective
    (``TuningObjective.evaluate``), against the stationary objective alone (the same spec
    without ``[constraints]``);
(b) one scenario's constrained tuning with the shipped ``dob_cpc_constrained`` spec (H-inf
    weights co-tuned), from an empty synthesis cache, and the same spec without its
    constraints (``--no-constraints``), taking turns; medians over ``--repeats``;
(c) with ``--all``: the nine scenarios in turn, as ``lct-opt tune --all`` runs them (one
    process: the synthesis cache is shared between scenarios), once.

Targets (issue): (b) under 3 minutes; (c) under 20 minutes.

    python benchmarks/bench_constrained.py [--repeats 3] [--all] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time
from pathlib import Path

from lct_opt.controllers.gains import load_gains
from lct_opt.model.params import load_model
from lct_opt.model.scenario import list_scenarios, load_scenario
from lct_opt.tuning import hinf_cotune
from lct_opt.tuning.objective import TuningObjective
from lct_opt.tuning.run import TuneJob, run_job
from lct_opt.tuning.spec import load_tuning_spec

SPEC = "dob_cpc_constrained"


def candidate_times(model, repeats: int) -> dict[str, float]:
    """(a): median seconds per candidate, constrained and free, at distinct points."""
    spec = load_tuning_spec(SPEC)
    free = dataclasses.replace(spec, constraints=None)
    sc = [load_scenario("v15-a6")]
    objs = {
        "constrained": TuningObjective(spec, sc, model, load_gains()),
        "free": TuningObjective(free, sc, model, load_gains()),
    }
    u0 = objs["free"].start()
    for o in objs.values():
        o.evaluate(u0)  # synthesise the start's controller once, warm every cache
    ts: dict[str, list[float]] = {k: [] for k in objs}
    for k in range(repeats):
        u = u0.copy()
        u[:5] = u0[:5] + 1e-3 * (k + 1)  # gains move, the weights' grid cell stays
        for name, o in objs.items():
            t0 = time.perf_counter()
            o.evaluate(u)
            ts[name].append(time.perf_counter() - t0)
    return {name: statistics.median(v) for name, v in ts.items()}


def tune_times(model, repeats: int) -> dict[str, object]:
    """(b): one scenario's tuning, constrained (cold synthesis cache) and free, in turn."""
    spec = load_tuning_spec(SPEC)
    specs = {"constrained": spec, "free": dataclasses.replace(spec, constraints=None)}
    job = TuneJob("v15-a6", [load_scenario("v15-a6")])
    ts: dict[str, list[float]] = {k: [] for k in specs}
    syn: list[dict] = []
    for _ in range(repeats):
        for name, sp in specs.items():
            hinf_cotune._CACHE.clear()
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                res, _, _ = run_job(job, sp, model, load_gains(), Path(d), show_progress=False)
                ts[name].append(time.perf_counter() - t0)
            if name == "constrained":
                # the cache was cleared before the run: its size is the run's syntheses
                syn.append(
                    {**res.cotuned.get("synthesis", {}), "syntheses": len(hinf_cotune._CACHE)}
                )
    med = {name: statistics.median(v) for name, v in ts.items()}
    return {
        "median_s": med,
        "all_s": ts,
        "ratio": med["constrained"] / med["free"],
        "synthesis": syn,
    }


def all_nine(model) -> dict[str, object]:
    """(c): the nine scenarios in one process, cold cache at the start."""
    spec = load_tuning_spec(SPEC)
    hinf_cotune._CACHE.clear()
    per: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as d:
        t_all = time.perf_counter()
        for name in list_scenarios():
            t0 = time.perf_counter()
            run_job(
                TuneJob(name, [load_scenario(name)]),
                spec,
                model,
                load_gains(),
                Path(d),
                show_progress=False,
            )
            per[name] = time.perf_counter() - t0
        total = time.perf_counter() - t_all
    return {"per_scenario_s": per, "total_s": total, "median_s": statistics.median(per.values())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--all", action="store_true", help="also tune the nine scenarios")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)  # as the command line runs
    model = load_model()
    out: dict[str, object] = {"candidate_s": candidate_times(model, max(args.repeats, 5))}
    out["one_scenario"] = tune_times(model, args.repeats)
    if args.all:
        out["nine_scenarios"] = all_nine(model)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    c = out["candidate_s"]
    ratio = c["constrained"] / c["free"]
    print(
        f"(a) candidate: constrained {c['constrained'] * 1e3:.1f} ms, "
        f"free {c['free'] * 1e3:.1f} ms, ratio {ratio:.1f}"
    )
    one = out["one_scenario"]
    med = one["median_s"]
    print(
        f"(b) one scenario: constrained {med['constrained']:.1f} s (target < 180 s), "
        f"free {med['free']:.1f} s, ratio {one['ratio']:.2f}; all {one['all_s']}"
    )
    print(f"    syntheses per constrained run: {one['synthesis']}")
    if args.all:
        n = out["nine_scenarios"]
        print(
            f"(c) nine scenarios: {n['total_s']:.1f} s (target < 1200 s), "
            f"median {n['median_s']:.1f} s per scenario"
        )


if __name__ == "__main__":
    main()
