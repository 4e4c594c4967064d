"""Time each LMI problem of the LCT loop against the Riccati route: median of several runs.

Run: ``python benchmarks/bench_lmi.py [--runs N] [--only LABEL ...]``. Target on the 2-core
machine: every LMI problem under 60 s. Each time is the wall time of a full ``synthesize``
call (plant construction, every SDP pass, the independent verification; for ``h2hinf`` also
the Riccati optimum that sets gamma_max and the stationary analysis's H2 norm). The baseline
is the Riccati route on the same weights.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from lct_opt.synth import GainBound, PoleRegion, SynthesisOptions, synthesize

TARGET_S = 60.0

PROBLEMS: dict[str, tuple[str, SynthesisOptions]] = {
    "riccati (baseline)": ("riccati", SynthesisOptions()),
    "lmi": ("lmi", SynthesisOptions()),
    "lmi alpha=0.5": ("lmi", SynthesisOptions(region=PoleRegion(alpha=0.5))),
    "lmi radius=2000": ("lmi", SynthesisOptions(region=PoleRegion(radius=2000.0))),
    "lmi alpha=0.5,radius=2000": (
        "lmi",
        SynthesisOptions(region=PoleRegion(alpha=0.5, radius=2000.0)),
    ),
    "lmi sector=89": ("lmi", SynthesisOptions(region=PoleRegion(sector_deg=89.0))),
    "lmi gain 2000@300": ("lmi", SynthesisOptions(gain_bound=GainBound(300.0, 2000.0))),
    "h2hinf": ("h2hinf", SynthesisOptions()),
}


def bench(method: str, opts: SynthesisOptions, runs: int) -> tuple[float, float, object]:
    walls = []
    res = None
    for _ in range(runs):
        t0 = time.perf_counter()
        res = synthesize(method, options=opts)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), min(walls), res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--only", nargs="*", default=None, help="labels to run (default: all)")
    args = ap.parse_args(argv)
    labels = args.only or list(PROBLEMS)
    base = None
    slow = []
    for label in labels:
        method, opts = PROBLEMS[label]
        med, best, res = bench(method, opts, args.runs)
        if method == "riccati":
            base = med
        elif med >= TARGET_S:
            slow.append(label)
        ratio = f"  x{med / base:.0f} the Riccati route" if base and method != "riccati" else ""
        h2 = f"  h2 {res.h2_norm:.4f} (bound {res.h2_bound:.4g})" if method == "h2hinf" else ""
        print(
            f"{label:28s} median wall {med:7.2f} s (min {best:.2f} s){ratio}  "
            f"gamma {res.gamma:.5f}  hinf_norm {res.hinf_norm:.5f}  "
            f"stable(true plant) {res.stable_true_plant}{h2}",
            flush=True,
        )
    print(f"target: every LMI problem under {TARGET_S:g} s: {'ok' if not slow else slow}")
    return 0 if not slow else 1


if __name__ == "__main__":
    sys.exit(main())
