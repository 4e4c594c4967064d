"""Time the two H-inf routes on the paper's weights (seed §4.1): median of several runs each.

Run: ``python benchmarks/bench_synth.py [--runs N]``. Targets on the 2-core machine:
Riccati < 1 s, LMI < 30 s. Each time is the wall time of a full ``synthesize`` call (plant
construction, solver, and the independent verification of the result).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from lct_opt.synth import synthesize

TARGETS_S = {"riccati": 1.0, "lmi": 30.0}


def bench(method: str, runs: int) -> tuple[float, float, float, object]:
    walls, solves = [], []
    res = None
    for _ in range(runs):
        t0 = time.perf_counter()
        res = synthesize(method)
        walls.append(time.perf_counter() - t0)
        solves.append(res.solve_time_s)
    return statistics.median(walls), statistics.median(solves), min(walls), res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    out = {}
    for method in ("riccati", "lmi"):
        med, solve, best, res = bench(method, args.runs)
        out[method] = (med, res)
        ok = "ok" if med < TARGETS_S[method] else "SLOW"
        print(
            f"{method:8s} median wall {med:8.3f} s (min {best:.3f} s, solver {solve:.3f} s, "
            f"target {TARGETS_S[method]:g} s: {ok})  gamma_opt {res.gamma_opt:.6f}  "
            f"gamma {res.gamma:.6f}  hinf_norm {res.hinf_norm:.6f}  "
            f"GM {res.gain_margin:.3g}  PM {res.phase_margin_deg:.3g} deg  "
            f"wc {res.crossover:.3g} rad/s  stable(unshifted plant) {res.stable_true_plant}"
        )
    (tr, rr), (tl, rl) = out["riccati"], out["lmi"]
    print(
        f"time ratio lmi/riccati {tl / tr:.1f}; gamma_opt ratio lmi/riccati "
        f"{rl.gamma_opt / rr.gamma_opt:.5f}; gamma ratio {rl.gamma / rr.gamma:.5f}"
    )
    return 0 if all(out[m][0] < TARGETS_S[m] for m in out) else 1


if __name__ == "__main__":
    sys.exit(main())
