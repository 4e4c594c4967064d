"""Exact against simulated, scored where the run has settled.

References: the stationary RMS (lct_opt.analysis.stationary, itself tested against long
Monte Carlo runs in test_stationary.py) and the simulator; the gust scale of
``gust_scaling = "expected"`` (lct_opt.model.wind.sampled).
"""

from __future__ import annotations

import dataclasses

import pytest

from lct_opt.analysis.stationary import stationary_rms
from lct_opt.analysis.validation import (
    FINE_FRACTION,
    SETTLE_TAUS,
    compare_grid,
    settled_scenario,
)
from lct_opt.loop.setup import setup_controller
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario
from lct_opt.model.wind.sampled import sampled_wind


@pytest.fixture(scope="module")
def model():
    return load_model()


def _expected(name: str):
    return dataclasses.replace(load_scenario(name), gust_scaling="expected")


def test_a_longer_run_keeps_the_gust_statistics_and_the_exact_figure(model):
    sc = _expected("v15-a6")
    setup = setup_controller("hinf+lqrdob", model=model)
    tau = stationary_rms(setup, model, sc).ringing_time_constant_s
    longer = settled_scenario(sc, model.wind, 5.6, tau)
    assert longer is not None
    w0, w1 = longer.window
    assert w0 % 10.0 == 0.0 and w0 >= 5.6 + SETTLE_TAUS * tau and w1 - w0 == 10.0
    assert longer.horizon == w1 and longer.mean_speed == sc.mean_speed
    # the "expected" gust scale of the longer run is the 20 s scenario's, so is the figure
    a, b = sampled_wind(sc, model.wind), sampled_wind(longer, model.wind)
    assert b.scale == pytest.approx(a.scale, rel=1e-12)
    ex, ex_long = stationary_rms(setup, model, sc), stationary_rms(setup, model, longer)
    assert ex_long.rms_arcsec == pytest.approx(ex.rms_arcsec, rel=1e-12)
    # a loop that rings out inside the scenario's own window needs no longer run
    p_tau = stationary_rms(setup_controller("p", model=model), model, sc).ringing_time_constant_s
    assert settled_scenario(sc, model.wind, 0.0, p_tau) is None


def test_the_settled_window_agrees_where_the_scenarios_own_did_not(model):
    """H-inf+LQR-DOB rings at 13 Hz for tau = 4.3 s after its switch near 5.6 s: over the
    scenario's 10-20 s window the simulation is far above the stationary figure; over the
    later window the two agree."""
    setup = setup_controller("hinf+lqrdob", model=model)
    (cell,) = compare_grid([setup], model, [load_scenario("v10-a2")], list(range(100, 124)))
    assert cell.settled and cell.sim.window[0] >= 20.0 and cell.horizon_s == cell.sim.window[1]
    short = cell.scenario_window
    assert short is not None and short.window == (10.0, 20.0)
    assert short.z_score(cell.exact_quadratic) > 3.0
    assert abs(cell.sim.z_score(cell.exact_quadratic)) < 3.0
    row = cell.row()
    assert row["window_start_s"] == cell.sim.window[0] and row["settled"] is True


def test_a_loop_that_falls_back_to_p_is_not_settled(model):
    """H-inf alone at 20 m/s: its stationary bias (about 333 arcsec, `lct-opt analyze rms
    --scenario v20-a2 --controller hinf`) sits just under delta_h = 0.1 deg = 360 arcsec, so
    the gusts push |e| over it and the switch falls back to P for part of the window. The
    exact figure is the fine-tracking loop's: the cell must not count as settled."""
    setup = setup_controller("hinf", model=model)
    (cell,) = compare_grid([setup], model, [load_scenario("v20-a2")], list(range(100, 108)))
    assert cell.fine_fraction < FINE_FRACTION
    assert not cell.settled
    assert cell.row()["fine_fraction"] == cell.fine_fraction
    # at 10 m/s the bias is far below delta_h: fine tracking all window, and settled
    (low,) = compare_grid([setup], model, [load_scenario("v10-a2")], list(range(100, 108)))
    assert low.fine_fraction == 1.0 and low.settled
