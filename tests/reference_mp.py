"""High-precision reference of the discrete loops' frequency response (mpmath, 50 digits).

For the frequency tests, and as a check anyone can run::

    python tests/reference_mp.py

which prints, for each of the four controllers at its modulus-margin frequency, |1 + L| as
lct-opt computes it, as python-control evaluates the same loop, and in 50-digit arithmetic,
with the relative errors of the first two.
"""

from __future__ import annotations

import mpmath
import numpy as np

DIGITS = 50
"""Significant decimal digits of the reference evaluation."""


def response_mp(A, B, C, D, z) -> mpmath.matrix:
    """``C (zI - A)^-1 B + D`` in mpmath's working precision, from float matrices."""
    n = A.shape[0]
    out = mpmath.matrix(D.tolist())
    if n == 0:
        return out
    M = mpmath.mpc(z) * mpmath.eye(n) - mpmath.matrix(A.tolist())
    X = mpmath.matrix(n, B.shape[1])
    for k in range(B.shape[1]):
        col = mpmath.lu_solve(M, mpmath.matrix(B[:, k].tolist()))
        for i in range(n):
            X[i, k] = col[i]
    return mpmath.matrix(C.tolist()) * X + out


def return_difference_mp(loop, omega: float, dt: float) -> float:
    """|1 + L(e^{j omega dt})| with L = -K P of a ``lct_opt.loop.linearize`` loop, 50 digits."""
    with mpmath.workdps(DIGITS):
        z = mpmath.exp(1j * mpmath.mpf(omega) * mpmath.mpf(dt))
        P = response_mp(loop.Ad, loop.Bu, loop.Cy, np.zeros((3, 1)), z)
        K = response_mp(loop.Ac, loop.Bc, loop.Cc, loop.Dc, z)
        return float(abs(1 - (K * P)[0, 0]))


def main() -> None:
    import control

    from lct_opt.analysis.frequency import analyze_controller
    from lct_opt.loop.linearize import discrete_loop
    from lct_opt.loop.setup import setup_controller
    from lct_opt.loop.structure import CONTROLLER_NAMES
    from lct_opt.model.params import load_model
    from lct_opt.model.scenario import Scenario

    dt = 1e-3
    model = load_model()
    print(
        f"{'controller':12s} {'omega rad/s':>12s} {'lct-opt':>18s} {'python-control':>18s} "
        f"{'50 digits':>18s} {'err lct-opt':>11s} {'err control':>11s}"
    )
    for name in CONTROLLER_NAMES:
        setup = setup_controller(name)
        m = analyze_controller(setup, model, dt).margins
        loop = discrete_loop(setup.structure, setup.inputs(model, Scenario("f", 0, 0, 0)), dt)
        P = control.ss(loop.Ad, loop.Bu, loop.Cy, np.zeros((3, 1)), dt)
        K = control.ss(loop.Ac, loop.Bc, loop.Cc, loop.Dc, dt)
        L = -(K * P) if loop.Ac.size else -(control.ss([], [], [], loop.Dc, dt) * P)
        w = m.modulus_frequency
        pc = float(abs(1 + L(np.exp(1j * w * dt))))
        ref = return_difference_mp(loop, w, dt)
        print(
            f"{name:12s} {w:12.4f} {m.modulus_margin:18.15f} {pc:18.15f} {ref:18.15f} "
            f"{abs(m.modulus_margin / ref - 1):11.1e} {abs(pc / ref - 1):11.1e}"
        )


if __name__ == "__main__":
    main()
