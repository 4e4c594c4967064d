"""The robustness Monte Carlo and its spec: sampling, the 9-state true plant (in the
linear path and in the compiled simulator), the zero-spread identity with the nominal result,
determinism across executors, the spec errors.

Reference values: the issue's ranges (J_A +-20 %, K_RDC +-30 %, f2 +-10 %, zeta2 0.005-0.02,
K_DCM and K_b +-10 %, a 20-30 Hz mode), structural identities stated in each test, a NumPy
loop written out in the test, and the Monte Carlo design of tests/test_stationary.py. No test
is timing-based.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lct_opt.analysis.robust import robust_objective, run_robust
from lct_opt.analysis.robust_plants import (
    ExtraMode,
    close_loop,
    plant_with_extra_mode,
    sample_plants,
)
from lct_opt.analysis.robust_spec import PLANT_FIELDS, load_robust_spec
from lct_opt.analysis.stationary import stationary_error, stationary_rms
from lct_opt.analysis.validation import simulated_mean_square
from lct_opt.io.errors import ConfigError
from lct_opt.loop.inputs import DiscretePlant
from lct_opt.loop.linearize import discrete_loop
from lct_opt.loop.runs import simulate, wind_torque_batch
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.simulator import SimOptions, Simulator, linear_spectral_radius
from lct_opt.loop.structure import YI
from lct_opt.model.params import load_model
from lct_opt.model.plant import RAD2DEG
from lct_opt.model.scenario import Scenario, load_scenario
from lct_opt.model.wind.sampled import sampled_wind
from lct_opt.parallel.executors import ExecutorOptions
from lct_opt.report.robust import write_robust_report

Z_MAX = 4.0
"""z-value of the Monte Carlo tolerance (4 standard errors, as in tests/test_stationary.py)."""
MODE = ExtraMode(24.0, 0.005, 0.1)
"""A sampled extra mode at the spec's participation limit (phi = 0.1), lightly damped."""


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def spec():
    return load_robust_spec()


# ------------------------------------------------------------------------------- the spec


def test_shipped_spec_has_the_issues_ranges(spec):
    rel = {r.name: r.spread for r in spec.ranges if r.kind == "relative"}
    assert rel == {"J_A": 0.2, "K_RDC": 0.3, "f2": 0.1, "K_DCM": 0.1, "K_b": 0.1}
    z = spec.range_of("zeta2")
    assert (z.kind, z.low, z.high) == ("absolute", 0.005, 0.02)
    assert spec.extra_mode.enabled and spec.extra_mode.f_hz == (20.0, 30.0)


def _write(tmp_path, text: str):
    p = tmp_path / "spec.toml"
    p.write_text(
        '[meta]\nname = "t"\nschema = 1\n[sampling]\nsamples = 3\nseed = 1\n'
        "[evaluation]\nseeds = [0]\n" + text
    )
    return p


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("[ranges.J_Q]\nrelative = 0.1\n", "ranges.J_Q"),
        ("[ranges.J_A]\nrelative = 1.5\n", "ranges.J_A.relative"),
        ("[ranges.zeta2]\nlow = 0.02\nhigh = 0.01\n", "ranges.zeta2.high"),
        ("[ranges.J_A]\nrelative = 0.1\nlow = 1.0\nhigh = 2.0\n", "ranges.J_A.relative"),
        ("[ranges.J_A]\nrelativ = 0.1\n", "ranges.J_A.relativ"),
        (
            "[ranges]\n[extra_mode]\nf_hz = {low = 30.0, high = 20.0}\n"
            "zeta = {low = 0.01, high = 0.02}\nparticipation = {low = 0.0, high = 0.1}\n",
            "extra_mode.f_hz.high",
        ),
    ],
)
def test_spec_errors_name_file_and_field(tmp_path, text, field):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_robust_spec(p)
    assert exc.value.field == field
    assert str(p) in str(exc.value)


# ------------------------------------------------------------------------------- sampling


def test_samples_are_deterministic_prefix_stable_and_in_range(spec, model):
    a = sample_plants(spec, model.plant, 50)
    b = sample_plants(spec, model.plant, 20)
    assert a[:20] == b
    nom = model.plant
    for s in a:
        for r in spec.ranges:
            v, c = getattr(s.plant, r.name), getattr(nom, r.name)
            if r.kind == "relative":
                assert c * (1 - r.spread) <= v <= c * (1 + r.spread)
            else:
                assert r.low <= v <= r.high
        for n in PLANT_FIELDS:
            if spec.range_of(n) is None:
                assert getattr(s.plant, n) == getattr(nom, n)
        assert 20.0 <= s.extra_mode.f_hz <= 30.0
        assert 0.0 <= s.extra_mode.participation <= 0.1
    # the draws really spread over the ranges
    ja = np.array([s.plant.J_A for s in a]) / nom.J_A
    assert ja.min() < 0.85 and ja.max() > 1.15


def test_zero_spread_samples_are_the_nominal_plant(spec, model):
    for s in sample_plants(spec.without_spread(), model.plant, 5):
        assert s.plant == model.plant and s.extra_mode is None


# ------------------------------------------------------------------- the 9-state plant


def test_close_loop_reproduces_discrete_loop(model):
    setup = setup_controller("p+lqrdob")
    sc = load_scenario("v15-a6")
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), sc.dt)
    A, Bd, Ce = close_loop(loop, DiscretePlant(loop.Ad, loop.Bu, loop.Bw, loop.Cy, sc.dt))
    np.testing.assert_array_equal(A, loop.A)
    np.testing.assert_array_equal(Bd, loop.Bd)
    np.testing.assert_array_equal(Ce, loop.Ce)


@pytest.mark.parametrize("name", ["p", "p+lqrdob", "hinf+lqrdob"])
def test_extra_mode_without_participation_changes_nothing(model, name):
    # phi = 0: the extra mode is unobservable from theta_A and omega_A, so the loop keeps its
    # error statistics and adds only the mode's own (stable) eigenvalues.
    setup = setup_controller(name)
    sc = load_scenario("v15-a6")
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), sc.dt)
    w = sampled_wind(sc, model.wind)
    base = stationary_error(loop.A, loop.Bd, loop.Ce, w, sc.dt)
    A, Bd, Ce = close_loop(
        loop, plant_with_extra_mode(model.plant, ExtraMode(25.0, 0.01, 0.0), sc.dt)
    )
    r = stationary_error(A, Bd, Ce, w, sc.dt)
    assert r.std_arcsec == pytest.approx(base.std_arcsec, rel=1e-9)
    assert r.bias_arcsec == pytest.approx(base.bias_arcsec, rel=1e-9, abs=1e-9)
    # with participation the DC gain is unchanged (theta_3 = theta_1 at rest)
    A, Bd, Ce = close_loop(
        loop, plant_with_extra_mode(model.plant, ExtraMode(25.0, 0.01, 0.1), sc.dt)
    )
    dc = (Ce @ np.linalg.solve(np.eye(A.shape[0]) - A, Bd)).item()
    assert dc == pytest.approx(base.dc_gain_arcsec_per_Nm, rel=1e-8, abs=1e-14)


def test_extra_mode_shows_at_its_frequency(model):
    # The 9-state plant's transfer u_c -> theta_A has a resonance at the extra mode.
    mode = ExtraMode(24.0, 0.005, 0.1)
    pl = plant_with_extra_mode(model.plant, mode, 1e-3)
    ev = np.linalg.eigvals(pl.Ad)
    f = np.abs(np.angle(ev)) / (2 * math.pi * 1e-3)
    assert np.min(np.abs(f - 24.0)) < 0.01


# ------------------------------------------------ the 9-state plant in the simulator


def _sim9(name: str, sc: Scenario):
    """The 9-state setup of a controller and its compiled simulator on ``sc``."""
    setup = setup_controller(name).with_plant_states(9)
    return setup, Simulator(setup.structure, sc.dt, sc.n_steps)


@pytest.mark.parametrize("name", ["p", "p+lqrdob"])
def test_simulated_extra_mode_without_participation_is_the_7_state_plant(model, name):
    # phi = 0: theta_A, omega_A and theta_m do not see the mode, and the 7-state block of the
    # 9-state ZOH is the 7-state ZOH (block-triangular A) up to the rounding of expm.
    sc = load_scenario("v15-a6")
    setup7 = setup_controller(name)
    setup9, sim9 = _sim9(name, sc)
    W = wind_torque_batch(sc, model, [0])[0]
    Y7 = Simulator(setup7.structure, sc.dt, sc.n_steps).raw(setup7.inputs(model, sc), W)
    plant = plant_with_extra_mode(model.plant, ExtraMode(25.0, 0.01, 0.0), sc.dt)
    Y9 = sim9.raw(setup9.inputs(model, sc, plant_mats=plant), W)
    assert np.max(np.abs(Y9[YI["theta_A"]] - Y7[YI["theta_A"]])) <= 1e-12  # rad
    np.testing.assert_array_equal(Y9[YI["fine"]], Y7[YI["fine"]])


def test_simulated_9_state_p_loop_equals_numpy_loop(model):
    # The saturated P loop on the 9-state plant written out in NumPy:
    # u_k = sat(K_p (r - Cy[0] x_k) 180/pi), x_{k+1} = Ad x_k + Bu u_k + Bw T_k.
    sc = load_scenario("v15-a6")
    setup9, sim9 = _sim9("p", sc)
    plant = plant_with_extra_mode(model.plant, MODE, sc.dt)
    W = wind_torque_batch(sc, model, [0])[0]
    Y = sim9.raw(setup9.inputs(model, sc, plant_mats=plant), W)
    r, U = math.radians(sc.step_deg), model.plant.U_COM
    x, theta = np.zeros(9), np.empty(sc.n_steps)
    for k in range(sc.n_steps):
        theta[k] = plant.Cy[0] @ x
        u = min(max(model.K_p * (r - theta[k]) * RAD2DEG, -U), U)
        x = plant.Ad @ x + plant.Bu[:, 0] * u + plant.Bw[:, 0] * W[k]
    assert np.max(np.abs(Y[YI["theta_A"]] - theta)) <= 1e-9  # rad, as in test_simulator
    # and the mode is visible: the 7-state run differs by far more than that
    setup7 = setup_controller("p")
    Y7 = Simulator(setup7.structure, sc.dt, sc.n_steps).raw(setup7.inputs(model, sc), W)
    assert np.max(np.abs(Y[YI["theta_A"]] - Y7[YI["theta_A"]])) > 1e-7


@pytest.mark.parametrize("name", ["p", "p+lqrdob", "hinf+lqrdob"])
def test_9_state_spectral_radius_is_the_stationary_paths(model, name):
    # The simulator's linearisation (its own step on the 9-state plant) and the stationary
    # path's loop (close_loop on the linearised controller) are the same matrix.
    sc = load_scenario("v15-a6")
    setup7 = setup_controller(name)
    setup9 = setup7.with_plant_states(9)
    plant = plant_with_extra_mode(model.plant, MODE, sc.dt)
    inp9 = setup9.inputs(model, sc, plant_mats=plant)
    rho_sim = linear_spectral_radius(setup9.structure, inp9, sc.dt)
    loop9 = discrete_loop(setup9.structure, inp9, sc.dt)
    loop7 = discrete_loop(setup7.structure, setup7.inputs(model, sc), sc.dt)
    A, Bd, Ce = close_loop(loop7, plant)
    np.testing.assert_array_equal(loop9.A, A)
    np.testing.assert_array_equal(loop9.Ce, Ce)
    rho_cl = float(np.max(np.abs(np.linalg.eigvals(A))))
    assert rho_sim == pytest.approx(rho_cl, rel=1e-12)
    # The lightly damped mode is in: |exp(s dt)| of the mode itself, exp(-zeta w dt), sets
    # the radius here (above the 7-state loop's for P and P+LQR-DOB).
    w3 = 2 * math.pi * MODE.f_hz
    assert rho_sim >= math.exp(-MODE.zeta * w3 * sc.dt) - 1e-6
    assert rho_sim != linear_spectral_radius(setup7.structure, setup7.inputs(model, sc), sc.dt)


def test_9_state_monte_carlo_agrees_with_the_stationary_rms(model):
    # The design of tests/test_stationary.py (v = 15 m/s, a = 2 m/s, 80 s, window [20, 80] s,
    # gust_scaling "expected", 64 seeds, |z| < 4) on the 9-state plant. The mode moves the
    # stationary RMS by far less than the Monte Carlo error here (it is barely excited by
    # the wind), so this checks the simulated 9-state loop against its exact figure; the
    # deterministic tests above show the mode is in the simulation.
    sc = Scenario(
        "mc-v15-a2",
        15.0,
        2.0,
        seed=4242,
        horizon=80.0,
        window=(20.0, 80.0),
        gust_scaling="expected",
    )
    setup9 = setup_controller("p+lqrdob").with_plant_states(9)
    plant = plant_with_extra_mode(model.plant, MODE, sc.dt)
    loop = discrete_loop(setup9.structure, setup9.inputs(model, sc, plant_mats=plant), sc.dt)
    exact = stationary_error(loop.A, loop.Bd, loop.Ce, sampled_wind(sc, model.wind), sc.dt)
    res = simulate(
        setup9, sc, model, list(range(64)), options=SimOptions(keep_traces=False), plant_mats=plant
    )
    est = simulated_mean_square(
        [s.rms_arcsec for s in res.scores], sc.window, [s.diverged for s in res.scores]
    )
    assert est.n_diverged == 0
    assert abs(est.z_score(exact)) < Z_MAX, (exact.rms_arcsec, est.rms_arcsec, est.rms_std_error)


def test_plant_size_mismatches_are_refused(model):
    sc = load_scenario("v15-a6")
    setup7 = setup_controller("p+lqrdob")
    setup9, sim9 = _sim9("p+lqrdob", sc)
    plant = plant_with_extra_mode(model.plant, MODE, sc.dt)
    with pytest.raises(ValueError, match="plant_mats"):
        setup9.inputs(model, sc)  # a 9-state structure needs the plant's matrices
    with pytest.raises(ValueError, match="with_plant_states"):
        setup7.inputs(model, sc, plant_mats=plant)
    with pytest.raises(ValueError, match="discretise the plant at the loop's step"):
        setup9.inputs(model, sc, plant_mats=plant_with_extra_mode(model.plant, MODE, 2e-3))
    with pytest.raises(ValueError, match="9-state plant"):
        sim9.run(setup7.inputs(model, sc), np.zeros((1, sc.n_steps)), sc.window)
    with pytest.raises(ValueError, match="Cy"):
        DiscretePlant(plant.Ad, plant.Bu, plant.Bw, plant.Cy[:, :7], sc.dt)


# ----------------------------------------------------------------------- Monte Carlo


@pytest.mark.parametrize("name", ["p", "p+lqrdob", "hinf+lqrdob"])
def test_zero_spread_reproduces_the_nominal_result_bit_for_bit(spec, model, name):
    setup = setup_controller(name)
    res = run_robust(setup, model, spec.without_spread(), n_samples=3)
    for s in res.samples:
        assert s.sim_rms == res.nominal.sim_rms
        assert s.sim_diverged == res.nominal.sim_diverged
        assert s.stationary_rms == res.nominal.stationary_rms
    # and the nominal figures are the public API's
    sc = load_scenario(spec.scenarios[0])
    assert res.nominal.stationary_rms == stationary_rms(setup, model, sc).rms_arcsec
    st = res.stats("simulated")
    assert st.median == st.worst == st.nominal


def test_monte_carlo_simulates_the_extra_mode(spec, model):
    # With the mode's participation forced to 0 the simulated figures are the 7-state
    # plant's (to the rounding of the 9-state ZOH); with the shipped range they move.
    setup = setup_controller("p+lqrdob")
    off = dataclasses.replace(spec, extra_mode=dataclasses.replace(spec.extra_mode, enabled=False))
    phi0 = dataclasses.replace(
        spec, extra_mode=dataclasses.replace(spec.extra_mode, participation=(0.0, 0.0))
    )
    a = run_robust(setup, model, off, n_samples=2)
    b = run_robust(setup, model, phi0, n_samples=2)
    c = run_robust(setup, model, spec, n_samples=2)
    for sa, sb, sc_ in zip(a.samples, b.samples, c.samples, strict=True):
        assert not sa.sim_has_extra_mode and sb.sim_has_extra_mode and sc_.sim_has_extra_mode
        np.testing.assert_allclose(sb.sim_rms, sa.sim_rms, rtol=1e-9)
        assert sc_.sim_rms != sa.sim_rms
        assert sc_.stationary_rms_7 == sa.stationary_rms_7
    assert c.to_dict()["extra_mode_simulated"] is True


def test_same_numbers_serial_and_local_executor(spec, model):
    setup = setup_controller("p+lqrdob")
    sp = dataclasses.replace(spec, batch=2)
    a = run_robust(setup, model, sp, n_samples=4)
    b = run_robust(setup, model, sp, n_samples=4, executor=ExecutorOptions(kind="local", workers=2))
    assert a.samples == b.samples
    c = run_robust(setup, model, dataclasses.replace(spec, batch=3), n_samples=4)
    assert a.samples == c.samples


def test_statistics_and_objective(spec, model, tmp_path):
    setup = setup_controller("p+lqrdob")
    res = run_robust(setup, model, spec, n_samples=12)
    st = res.stats("stationary")
    vals = np.sort([s.metric("stationary") for s in res.samples])
    assert st.n == 12 and st.median <= st.p90 <= st.worst == vals[-1]
    assert st.median in vals and st.p90 in vals  # empirical quantiles are sample values
    assert 0.0 <= st.pass_rate <= st.stable_fraction <= 1.0
    obj = robust_objective(setup, model, spec, statistic="mean", n_samples=12)
    assert obj == pytest.approx(np.mean(vals), rel=1e-12)
    assert robust_objective(setup, model, spec, statistic="p90", n_samples=12) == st.p90
    files = write_robust_report([res], tmp_path)
    assert {p.name for p in files} >= {"robust.md", "robust_summary.csv", "robust_samples.csv"}
    assert len((tmp_path / "robust_samples.csv").read_text().splitlines()) == 13


def test_cli_robust_json(spec, model, capsys):
    import argparse
    import json

    from lct_opt.cli.analyze import register as add_analysis_commands

    ap = argparse.ArgumentParser(prog="lct-opt")
    add_analysis_commands(ap.add_subparsers(dest="command", required=True))
    args = ap.parse_args(["robust", "--controller", "p+lqrdob", "--samples", "3", "--json"])
    assert args.func(args) == 0
    doc = json.loads(capsys.readouterr().out)
    (res,) = doc["results"]
    want = run_robust(setup_controller("p+lqrdob"), model, spec, n_samples=3)
    assert res["stats"]["simulated"]["median"] == want.stats("simulated").median
    assert len(res["samples"]) == 3
