"""The batched path (wind pre-pass, multi-seed kernel, in-kernel scores) against the reference.

The reference is the code path the simulator had before the batched kernel, kept as
``simulate_reference`` / ``Simulator.run_reference``: NumPy and SciPy realise the wind, one
compiled horizon call per run, NumPy scores the traces. The tolerance on the RMS, 1e-9
relative, is the one the batched path is specified to (issue "End-to-end speed"); the
torque must be the reference's to the last bit, since NumPy still draws the same numbers.
No test here times anything.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import pytest

from lct_opt.controllers.gains import GainSet
from lct_opt.loop.batch import BatchKernel
from lct_opt.loop.compiled import find_compiler
from lct_opt.loop.lanes import VECTOR_LANES, LaneTorque, lane_groups
from lct_opt.loop.runs import simulate, simulate_reference, wind_torque_batch
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.simulator import SimOptions, Simulator
from lct_opt.loop.structure import Sampling
from lct_opt.loop.windpass import torque_lanes
from lct_opt.model import wind
from lct_opt.model.params import ModelData, load_model
from lct_opt.model.scenario import Scenario, load_scenario

CONTROLLERS = ("p", "hinf", "p+lqrdob", "hinf+lqrdob")
SEEDS = [3, 0, 11, 7, 5]
"""Five runs: one full group of 4 vector lanes and one run on the scalar kernel."""
RTOL_RMS = 1e-9
"""Relative tolerance on the RMS, mean and max |e| (the batched path's specification)."""

SAMPLED = {"every": 2, "delay": 1, "bits_A": 24, "bits_m": 20, "diff_velocity": True}
"""A 500 Hz controller at the 1 ms plant step, one period of delay, 24- and 20-bit encoders,
differenced rate: every sampled-data option at once."""


@pytest.fixture(scope="module")
def model() -> ModelData:
    return load_model()


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("v15-a6")


def _assert_same_scores(got, want) -> None:
    """Scores of two results of the same runs: verdicts and events exact, numbers to RTOL."""
    assert len(got.scores) == len(want.scores)
    for a, b in zip(got.scores, want.scores, strict=True):
        assert a.diverged == b.diverged
        assert a.t_diverged == b.t_diverged and a.reason == b.reason
        assert a.t_switch == b.t_switch
        assert a.sat_fraction == pytest.approx(b.sat_fraction, rel=0, abs=1e-12)
        for name in ("rms_arcsec", "mean_arcsec", "max_abs_arcsec", "peak_u"):
            x, y = getattr(a, name), getattr(b, name)
            if math.isnan(y):
                assert math.isnan(x), name
            else:
                assert x == pytest.approx(y, rel=RTOL_RMS, abs=0.0), name
    assert got.linear_spectral_radius == want.linear_spectral_radius


@pytest.mark.parametrize("sampled", [False, True], ids=["ideal", "sampled"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_batched_equals_reference(controller, sampled, model, scenario):
    smp = Sampling(**SAMPLED) if sampled else None
    setup = setup_controller(controller, GainSet(), sampling=smp, model=model)
    opts = SimOptions(keep_traces=True)
    got = simulate(setup, scenario, model, SEEDS, options=opts)
    want = simulate_reference(setup, scenario, model, SEEDS, options=opts)
    assert Simulator(setup.structure, scenario.dt, scenario.n_steps).batched
    _assert_same_scores(got, want)
    np.testing.assert_array_equal(got.T_d, want.T_d)  # the same random numbers, same torque
    scale = np.max(np.abs(want.e_arcsec))
    np.testing.assert_allclose(got.e_arcsec, want.e_arcsec, rtol=0, atol=RTOL_RMS * scale)
    np.testing.assert_array_equal(got.fine, want.fine)
    np.testing.assert_array_equal(got.sat, want.sat)
    assert got.labels == want.labels and got.meta == want.meta


def test_diverging_runs_keep_their_verdicts(model, scenario):
    # P with K_p = 2000 V/deg (40 times the default, far above the gain margin of about 7.7,
    # spec) limit-cycles: only the stability check flags it. P+LQR-DOB with k_b = 50 leaves
    # the 30 deg bound after the switch. Both beside a stable run in one batch.
    cases = [("p", GainSet(K_p=2000.0)), ("p+lqrdob", GainSet(k_b=50.0)), ("p", GainSet())]
    for controller, gains in cases:
        setup = setup_controller(controller, gains)
        got = simulate(setup, scenario, model, SEEDS[:2])
        want = simulate_reference(setup, scenario, model, SEEDS[:2])
        _assert_same_scores(got, want)
        assert all(s.diverged for s in got.scores) == (gains != GainSet())


def test_per_run_inputs_in_one_batch(model, scenario):
    # A batch whose runs have their own loops (a stable and an unstable P): each run is
    # judged with its own loop wherever it sits, as on the reference path.
    setup = setup_controller("p")
    good = setup.inputs(model, scenario)
    bad = dataclasses.replace(setup, gains=GainSet(K_p=2000.0)).inputs(model, scenario)
    T = wind_torque_batch(scenario, model, SEEDS)
    sim = Simulator(setup.structure, scenario.dt, scenario.n_steps, SimOptions(keep_traces=False))
    order = [good, bad, good, good, bad]
    got = sim.run(order, T, scenario.window)
    want = sim.run_reference(order, T, scenario.window)
    _assert_same_scores(got, want)
    assert [s.diverged for s in got.scores] == [inp is bad for inp in order]


def test_lanes_are_independent_of_the_batch(model, scenario):
    # A run's numbers do not depend on the lanes beside it or on the kernel (vector or
    # scalar) that ran it: seed 5 alone (scalar kernel) and fifth of five (scalar, after a
    # vector group) and first of four (vector kernel).
    setup = setup_controller("hinf+lqrdob")
    alone = simulate(setup, scenario, model, [5]).scores[0]
    fifth = simulate(setup, scenario, model, SEEDS).scores[4]
    first = simulate(setup, scenario, model, [5, 0, 1, 2]).scores[0]
    assert alone == fifth == first


# ------------------------------------------------------------------ the wind pre-pass


@pytest.mark.parametrize("n_runs", [1, 4, 5, 9])
def test_wind_prepass_is_the_reference_torque(n_runs, model):
    for name in ("v10-a2", "v15-a6", "v20-a10"):
        sc = load_scenario(name)
        seeds = list(range(2, 2 + n_runs))
        lanes = torque_lanes(sc, model.wind, seeds)
        assert lanes is not None
        want = wind.realize_batch(sc, model.wind, seeds).T
        np.testing.assert_array_equal(lanes.rows(), want)


def test_wind_prepass_other_winds(model, scenario):
    # Without the admittance (the whole gust acts), with the expected-amplitude scaling, and
    # with no gust at all: each as the reference realises it, to the last bit.
    bare = dataclasses.replace(model.wind, admittance="none")
    seeds = [0, 1, 2, 3, 4]
    cases = [
        (scenario, bare),
        (dataclasses.replace(scenario, gust_scaling="expected"), model.wind),
        (dataclasses.replace(scenario, gust_amplitude=0.0), model.wind),
    ]
    for sc, wp in cases:
        lanes = torque_lanes(sc, wp, seeds)
        assert lanes is not None
        np.testing.assert_array_equal(lanes.rows(), wind.realize_batch(sc, wp, seeds).T)


def test_wind_prepass_refuses_a_negative_seed(model, scenario):
    from lct_opt.io.errors import ConfigError

    with pytest.raises(ConfigError, match="run_seed"):
        torque_lanes(scenario, model.wind, [0, -1])


def test_draw_noise_is_the_reference_stream(scenario):
    # draw_noise fills in place the stream standard_normal(n), standard_normal((N-1, n)).
    n, N = 11, 50
    rng_a, rng_b = wind.run_rng(scenario, 4), wind.run_rng(scenario, 4)
    z0, e = np.empty(n), np.empty((N - 1, n))
    wind.draw_noise(rng_a, z0, e)
    np.testing.assert_array_equal(z0, rng_b.standard_normal(n))
    np.testing.assert_array_equal(e, rng_b.standard_normal((N - 1, n)))


# ------------------------------------------------------------------ layout and build


@pytest.mark.parametrize("n_runs", [1, 3, 4, 6, 8, 13])
def test_lane_layout_round_trip(n_runs):
    rows = np.arange(n_runs * 7, dtype=float).reshape(n_runs, 7)
    lanes = LaneTorque.from_rows(rows)
    np.testing.assert_array_equal(lanes.rows(), rows)
    full, rest = divmod(n_runs, VECTOR_LANES)
    want = [(VECTOR_LANES, full, 0)] if full else []
    want += [(1, rest, full * VECTOR_LANES)] if rest else []
    assert lane_groups(n_runs) == want


def test_kernel_is_vectorised():
    # gcc's -fopt-info-vec report of the build says every lane loop of the 4-lane kernel
    # was vectorised (a regression check on the generated code's shape: no control flow
    # and no narrow booleans in the lane loop).
    cc = find_compiler()
    if cc is None or "gcc" not in Path(cc).name:
        pytest.skip("the vectorisation report is gcc's")
    for controller in CONTROLLERS:
        st = setup_controller(controller).structure
        for structure in (st, st.with_sampling(Sampling(**SAMPLED))):
            kernel = BatchKernel(structure, 1e-3)
            assert kernel.vectorized, (controller, kernel.vector_report[:500])


def test_wall_time_covers_the_whole_call(model, scenario):
    # An accounting invariant (not a timing): the parts add up to at most the whole, and the
    # whole is at most what the caller saw.
    setup = setup_controller("p+lqrdob")
    t0 = time.perf_counter()
    res = simulate(setup, scenario, model, SEEDS, options=SimOptions(keep_traces=False))
    outside = time.perf_counter() - t0
    parts = res.wall_breakdown
    assert set(parts) == {"setup", "wind", "kernel", "scoring"}
    assert all(v >= 0.0 for v in parts.values())
    assert sum(parts.values()) <= res.wall_s * (1 + 1e-9) <= outside
    summary = res.summary()
    assert summary["wall_s"] == res.wall_s and summary["wall_breakdown_s"] == parts


def test_cli_reference_path_gives_the_same_scores(capsys):
    # `lct-opt simulate --reference` runs the reference path; the scores it prints are the
    # batched path's to RTOL (the wall times differ, and only the batched one covers the
    # whole call, with its breakdown).
    import json

    from lct_opt.cli import main as cli_main

    args = ["simulate", "--controller", "p+lqrdob", "--runs", "5", "--json"]
    assert cli_main.main(args) == 0
    got = json.loads(capsys.readouterr().out)
    assert cli_main.main([*args, "--reference"]) == 0
    want = json.loads(capsys.readouterr().out)
    for a, b in zip(got["runs"], want["runs"], strict=True):
        assert a["rms_arcsec"] == pytest.approx(b["rms_arcsec"], rel=RTOL_RMS, abs=0.0)
        assert a["t_switch"] == b["t_switch"] and a["diverged"] == b["diverged"]
    assert set(got["wall_breakdown_s"]) == {"setup", "wind", "kernel", "scoring"}
