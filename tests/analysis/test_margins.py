"""Delay and disk margins of discrete loops, against analytic truth and python-control.

References: the discrete integrator loop L(z) = k dt / (z - 1) in closed form (derivation in
the first test); python-control 0.10.2 for closed-loop poles with an added delay
(``control.feedback``, ``control.poles``) and for the balanced disk margin
(``control.disk_margins`` with skew 0, a grid minimum of 1/|S - 1/2|); the disk-margin
inequalities of Seiler, Packard and Gahinet, "An introduction to disk margins", IEEE
Control Systems 40(5), 2020: a disk margin guarantees at most the classical margins.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from lct_opt.analysis.frequency import analyze_controller
from lct_opt.analysis.margins import delay_margin, loop_margins
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.structure import CONTROLLER_NAMES
from lct_opt.model.params import load_model

DT = 1e-3
"""Step, s."""


def _grid(n: int = 20000) -> np.ndarray:
    return np.geomspace(1e-2, math.pi / DT * (1 - 1e-9), n)


def _integrator(k: float):
    """L(e^{j w dt}) of L(z) = k dt / (z - 1), as loop_margins takes it."""

    def L(w: np.ndarray) -> np.ndarray:
        return k * DT / (np.exp(1j * w * DT) - 1.0)

    return L


def test_delay_margin_of_the_discrete_integrator_is_analytic():
    # |e^{jx} - 1| = 2 sin(x/2) and arg(e^{jx} - 1) = (pi + x)/2 for x = w dt in (0, pi):
    # |L| = 1 at w_c = (2/dt) asin(k dt/2), where arg L = -(pi + w_c dt)/2, so
    # PM = pi/2 - w_c dt/2 and the delay margin is tau = (pi/2 - w_c dt/2) / w_c.
    k = 40.0
    w_c = 2.0 / DT * math.asin(k * DT / 2.0)
    tau = (math.pi / 2.0 - w_c * DT / 2.0) / w_c
    m = loop_margins(_integrator(k), DT, _grid())
    assert m.gain_crossovers == pytest.approx((w_c,), rel=1e-12)
    pm = math.degrees(math.pi / 2 - w_c * DT / 2)
    assert m.first_phase_margin == pytest.approx(pm, rel=1e-10)
    assert m.delay_margin == pytest.approx(tau, rel=1e-10)
    assert m.delay_margin_frequency == pytest.approx(w_c, rel=1e-12)


def test_delay_margin_separates_stable_from_unstable_sample_delays():
    """With N whole steps of extra delay the loop is stable for N dt below the margin and
    unstable above it (closed-loop poles by python-control)."""
    k = 40.0
    m = loop_margins(_integrator(k), DT, _grid())
    n = m.delay_margin / DT
    assert 0.1 < n - math.floor(n) < 0.9  # the margin lies well between two whole steps
    z = control.tf([1, 0], [1], DT)
    L = control.tf([k * DT], [1, -1], DT)
    for N, stable in ((math.floor(n), True), (math.floor(n) + 1, False)):
        cl = control.feedback(L * z ** (-N), 1)
        assert bool(np.max(np.abs(control.poles(cl))) < 1.0) is stable, N


def test_delay_margin_wraps_negative_phase_margins():
    # A crossing at 10 rad/s with PM = -30 deg needs 330 deg more lag; one at 100 rad/s
    # with PM = +45 deg needs 45 deg: pi/4 / 100 s is the smaller.
    tau, w = delay_margin([-30.0, 45.0], [10.0, 100.0])
    assert tau == pytest.approx(math.radians(45.0) / 100.0, rel=1e-15)
    assert w == 100.0
    tau0, w0 = delay_margin([], [])
    assert tau0 == math.inf and math.isnan(w0)


@pytest.mark.parametrize("k", [40.0, 400.0])
def test_disk_margin_matches_python_control(k):
    # A second-order discrete loop: the integrator with a real pole, so |S - 1/2| peaks
    # inside the band.
    L_tf = control.tf([k * DT], [1, -1], DT) * control.tf([0.2], [1, -0.8], DT)
    w = _grid(40000)

    def L(x: np.ndarray) -> np.ndarray:
        return np.asarray(L_tf(np.exp(1j * x * DT)), dtype=complex)

    m = loop_margins(L, DT, w)
    dm, dgm_db, dpm = control.disk_margins(L_tf, w, skew=0.0)
    # ours is the grid minimum refined between grid points: never above python-control's
    # grid minimum, and within the grid's resolution of it
    assert m.disk_margin <= dm * (1 + 1e-12)
    assert m.disk_margin == pytest.approx(dm, rel=1e-6)
    assert m.disk_gain_margin_db == pytest.approx(dgm_db, rel=1e-5)
    assert m.disk_phase_margin == pytest.approx(dpm, rel=1e-5)


@pytest.fixture(scope="module")
def loops():
    model = load_model()
    return {n: analyze_controller(setup_controller(n), model, DT).margins for n in CONTROLLER_NAMES}


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_disk_margins_guarantee_no_more_than_the_classical_ones(loops, name):
    m = loops[name]
    # a gain change inside the disk is a simultaneous change with zero phase: it can not
    # exceed the classical gain margin at any phase crossover (either side of 1)
    for gm in m.gain_margins:
        assert m.disk_gain_margin <= max(gm, 1.0 / gm) * (1 + 1e-9)
    for pm in m.phase_margins:
        assert m.disk_phase_margin <= abs(pm) + 1e-9
    # |S - 1/2| <= |S| + 1/2 gives a lower bound from the modulus margin
    assert m.disk_margin >= 1.0 / (1.0 / m.modulus_margin + 0.5) * (1 - 1e-12)
    # the delay margin is one of the crossings' own
    taus = [
        math.radians(pm % 360.0) / w
        for pm, w in zip(m.phase_margins, m.gain_crossovers, strict=True)
    ]
    assert m.delay_margin == pytest.approx(min(taus), rel=1e-15)
