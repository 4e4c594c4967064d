"""The LQR-DOB Riccati equation: SLICOT's SB02MD (what lct-opt uses) against SciPy.

On the shipped actuator model (seed Eq. 25-26) with Q C_g^T C_g and scalar R, over the grid
Q in {1, 15, 100} x 30 values of R log-spaced over [1e3, 1e11] (the tuning specs' R range
and beyond):

(a) the median time of one solve, ``lct_opt.controllers.lqr_dob.solve_care`` against
    ``scipy.linalg.solve_continuous_are``, the two taking turns, and their ratio;
(b) the worst relative residual of each (``care_residual``: Frobenius norm of the ARE's
    left side over the sum of its terms' norms), the worst relative difference between the
    two solutions, and how often ``solve_care`` fell back to SciPy.

    python benchmarks/bench_riccati.py [--repeats 200] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import scipy.linalg

from lct_opt.controllers import lqr_dob
from lct_opt.model.params import load_model

Q_VALUES = (1.0, 15.0, 100.0)
"""Tracking weights, 1/(N m)^2 (15: the paper's, seed §4.2)."""

R_VALUES = tuple(np.logspace(3.0, 11.0, 30))
"""Command weights, 1/V^2."""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200, help="timed solves of each solver")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    A, B, C = lqr_dob.actuator_model(load_model().plant)
    CtC = C.T @ C

    def scipy_care(Qm: np.ndarray, R: float) -> np.ndarray:
        return scipy.linalg.solve_continuous_are(A, B, Qm, np.array([[R]]))

    fallbacks = 0
    orig = scipy.linalg.solve_continuous_are

    def counting(*a, **k):
        nonlocal fallbacks
        fallbacks += 1
        return orig(*a, **k)

    worst = {"slicot": 0.0, "scipy": 0.0, "difference": 0.0}
    scipy.linalg.solve_continuous_are = counting
    try:
        for Q in Q_VALUES:
            for R in R_VALUES:
                Qm = Q * CtC
                P = lqr_dob.solve_care(A, B, Qm, R)
                ref = orig(A, B, Qm, np.array([[R]]))
                worst["slicot"] = max(worst["slicot"], lqr_dob.care_residual(A, B, Qm, R, P))
                worst["scipy"] = max(worst["scipy"], lqr_dob.care_residual(A, B, Qm, R, ref))
                d = float(np.linalg.norm(P - ref) / np.linalg.norm(ref))
                worst["difference"] = max(worst["difference"], d)
    finally:
        scipy.linalg.solve_continuous_are = orig

    ts: dict[str, list[float]] = {"slicot": [], "scipy": []}
    for k in range(args.repeats):
        Qm = (15.0 + 1e-6 * k) * CtC
        R = R_VALUES[k % len(R_VALUES)]
        for name, fn in (("slicot", lqr_dob.solve_care), ("scipy", None)):
            t0 = time.perf_counter()
            if fn is None:
                scipy_care(Qm, R)
            else:
                fn(A, B, Qm, R)
            ts[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in ts.items()}
    out = {
        "grid": {
            "Q": list(Q_VALUES),
            "R": [float(r) for r in (R_VALUES[0], R_VALUES[-1])],
            "points": len(Q_VALUES) * len(R_VALUES),
        },
        "median_s": med,
        "scipy_over_slicot": med["scipy"] / med["slicot"],
        "worst_relative_residual": {"slicot": worst["slicot"], "scipy": worst["scipy"]},
        "worst_relative_difference": worst["difference"],
        "fallbacks_to_scipy": fallbacks,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    n = out["grid"]["points"]
    print(f"LQR-DOB Riccati equation, {n} (Q, R) points, medians of {args.repeats} solves")
    print(
        f"  lct-opt (SLICOT SB02MD)  {1e6 * med['slicot']:8.1f} us   worst residual "
        f"{worst['slicot']:.1e}"
    )
    print(
        f"  scipy.solve_continuous_are {1e6 * med['scipy']:6.1f} us   worst residual "
        f"{worst['scipy']:.1e}"
    )
    print(
        f"  SciPy / lct-opt: {out['scipy_over_slicot']:.1f}x; worst relative difference of the "
        f"solutions {worst['difference']:.1e}; fallbacks to SciPy {fallbacks} of {n}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
