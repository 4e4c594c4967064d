"""Tests of lct_opt.robust and lct_opt.robust_spec: sampling, the 9-state true plant, the
zero-spread identity with the nominal result, determinism across executors, the spec errors.

Reference values: the issue's ranges (J_A +-20 %, K_RDC +-30 %, f2 +-10 %, zeta2 0.005-0.02,
K_DCM and K_b +-10 %, a 20-30 Hz mode) and structural identities stated in each test. No test
is timing-based.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lct_opt.errors import ConfigError
from lct_opt.executors import ExecutorOptions
from lct_opt.experiment import setup_controller
from lct_opt.linearize import discrete_loop
from lct_opt.params import load_model
from lct_opt.robust import (
    DiscretePlant,
    ExtraMode,
    close_loop,
    plant_with_extra_mode,
    robust_objective,
    run_robust,
    sample_plants,
    write_robust_report,
)
from lct_opt.robust_spec import PLANT_FIELDS, load_robust_spec
from lct_opt.scenario import load_scenario
from lct_opt.stationary import sampled_wind, stationary_error, stationary_rms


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

    from lct_opt.cli_analysis import add_analysis_commands

    ap = argparse.ArgumentParser(prog="lct-opt")
    add_analysis_commands(ap.add_subparsers(dest="command", required=True))
    args = ap.parse_args(["robust", "--controller", "p+lqrdob", "--samples", "3", "--json"])
    assert args.func(args) == 0
    doc = json.loads(capsys.readouterr().out)
    (res,) = doc["results"]
    want = run_robust(setup_controller("p+lqrdob"), model, spec, n_samples=3)
    assert res["stats"]["simulated"]["median"] == want.stats("simulated").median
    assert len(res["samples"]) == 3
