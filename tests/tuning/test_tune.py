"""Tuning: exact gradients, improvement on held-out wind, export round trip, resume, specs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from lct_opt.controllers.gains import load_gains
from lct_opt.io.errors import ConfigError
from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import setup_controller
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario
from lct_opt.tuning.gainfile import load_gainset
from lct_opt.tuning.objective import TuningObjective
from lct_opt.tuning.optimizers import tune
from lct_opt.tuning.run import TuneJob, run_job
from lct_opt.tuning.spec import load_tuning_spec

SPEC = """
[tune]
controller = "p+lqrdob"
train_seeds = [0, 1]
heldout_seeds = [100, 101, 102]

[params.L2]
lower = 8.0e4
upper = 9.6e6

[params.lam]
lower = 5.0e-4
upper = 0.2

[params.R]
lower = 2.0e4
upper = 1.0e12

[params.k_b]
lower = 0.2
upper = 4.0

[params.k_f]
lower = 0.0
upper = 1.5

[params.delta_h]
lower = 0.01
upper = 0.5

[params.Q]
lower = 1.0
upper = 100.0

[optimizer]
method = "two-stage"
global_evals = 36
popsize = 6
ipopt_iter = 4
seed = 3
"""


@pytest.fixture(scope="module")
def model():
    return load_model(calibration=False)  # physical wind constants: independent of calibrate


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> object:
    p = tmp_path_factory.mktemp("spec") / "spec.toml"
    p.write_text(SPEC)
    return load_tuning_spec(p)


def _objective(spec, model, seeds=None):
    return TuningObjective(spec, [load_scenario("v15-a6")], model, load_gains(), seeds=seeds)


def _check_gradient_against_central_differences(obj, eps: float) -> None:
    """Every tuned parameter's exact derivative against Richardson central differences."""
    u0 = obj.start()
    F, J = obj.value_and_jacobian(u0, eps)
    assert np.isfinite(F).all()

    def central(j: int, h: float) -> float:
        up, um = u0.copy(), u0.copy()
        up[j] += h
        um[j] -= h
        return (obj.value_and_jacobian(up, eps)[0][0] - obj.value_and_jacobian(um, eps)[0][0]) / (
            2 * h
        )

    for j, name in enumerate(obj.spec.names):
        fd = (4 * central(j, 5e-4) - central(j, 1e-3)) / 3
        assert abs(J[0, j] - fd) <= 1e-4 * abs(fd), (name, J[0, j], fd)


def test_gradient_matches_central_differences(spec, model):
    """All seven tuned parameters (L2, lam, R, k_b, k_f, delta_h, Q) at once, smoothed switch.

    Reference: Richardson-extrapolated central differences of the same smoothed objective
    (steps 1e-3 and 5e-4 in the unit box, truncation error O(h^4)); smaller steps drown in
    the simulation's roundoff (about 1e-11 arcsec on the objective). The default gains sit
    away from the switch's discontinuities.
    """
    _check_gradient_against_central_differences(_objective(spec, model), spec.optimizer.smooth_eps)


def test_gradient_of_a_sampled_data_loop_matches_central_differences(spec, model, tmp_path):
    """The same check with the controller at 500 Hz and one period of measurement delay.

    The adjoint sweep then crosses blocks in which the controller updates every second plant
    step and a delay line carries the measurements; the reference is as above.
    """
    p = tmp_path / "sampled.toml"
    p.write_text(SPEC + "\n[sampling]\nrate_hz = 500.0\ndelay = 1\n")
    sampled = load_tuning_spec(p)
    obj = _objective(sampled, model)
    assert obj.setup.structure.sampling.every == 2 and obj.setup.structure.sampling.delay == 1
    _check_gradient_against_central_differences(obj, sampled.optimizer.smooth_eps)


def test_tuning_improves_heldout_rms(spec, model):
    """A reduced tuning problem beats the shipped default gain set on unseen wind."""
    small = dataclasses.replace(spec, params=spec.params[:2])  # L2 and lam only
    obj = _objective(small, model)
    held = _objective(small, model, seeds=small.heldout_seeds)
    res = tune(obj, held)
    base, tuned = res.baseline_heldout, res.heldout
    # Default gain set on the physical wind constants: 1.1 to 1.5 arcsec held-out on v15-a6
    # with these seeds (measured by this test; the calibrated model gives larger numbers).
    assert 0.8 < base < 2.0
    assert tuned < 0.9 * base, (tuned, base)
    assert res.objective <= res.baseline_objective


def test_export_round_trip_bit_exact(spec, model, tmp_path):
    small = dataclasses.replace(
        spec,
        params=spec.params[:2],
        optimizer=dataclasses.replace(spec.optimizer, global_evals=12, ipopt_iter=2),
    )
    res, _, path = run_job(
        TuneJob("v15-a6", [load_scenario("v15-a6")]),
        small,
        model,
        load_gains(),
        tmp_path,
        show_progress=False,
    )
    gs = load_gainset(path, model)
    assert gs.controller == "p+lqrdob"
    setup = setup_controller(gs.controller, gs.gains, gs.hinf)
    for which, seeds in (("train", gs.train_seeds), ("heldout", gs.heldout_seeds)):
        out = simulate(setup, load_scenario("v15-a6"), model, list(seeds))
        got = tuple(s.rms_arcsec for s in out.scores)
        assert got == gs.recorded("v15-a6", which)  # to the last bit
    assert list(gs.recorded("v15-a6", "train")) == res.train_rms["v15-a6"]
    # The file is strict JSON without run-dependent facts or absolute paths.
    text = path.read_text()
    assert "wall_s" not in text and "NaN" not in text and str(tmp_path) not in text


def test_gainset_refuses_other_model(spec, model, tmp_path):
    small = dataclasses.replace(
        spec,
        params=spec.params[:1],
        optimizer=dataclasses.replace(spec.optimizer, method="ipopt", ipopt_iter=1),
    )
    _, _, path = run_job(
        TuneJob("v15-a6", [load_scenario("v15-a6")]),
        small,
        model,
        load_gains(),
        tmp_path,
        show_progress=False,
    )
    other = model.replace(plant=model.plant.replace(J_A=170000.0))
    with pytest.raises(ConfigError, match="another model file.*--force"):
        load_gainset(path, other)
    assert load_gainset(path, other, force=True).gains.L2 > 0
    # The same model file with another calibration is named as such.
    cal = tmp_path / "cal.toml"
    cal.write_text("[calibrated]\nk_T = 50.0\nL_u = 1500.0\n")
    recal = load_model(calibration=cal)
    with pytest.raises(ConfigError, match="same model file with another calibration"):
        load_gainset(path, recal)


class _Stop(Exception):
    pass


def test_resume_equals_uninterrupted(spec, model, tmp_path):
    small = dataclasses.replace(spec, params=spec.params[:3])
    full = tune(_objective(small, model), _objective(small, model, small.heldout_seeds))

    ck = tmp_path / "run.ckpt"
    calls = {"n": 0}

    def interrupt(info):
        calls["n"] += 1
        if info["stage"] == "cma" and calls["n"] == 3:
            raise _Stop

    with pytest.raises(_Stop):
        tune(
            _objective(small, model),
            _objective(small, model, small.heldout_seeds),
            checkpoint=ck,
            progress=interrupt,
        )
    assert ck.exists()
    resumed = tune(
        _objective(small, model),
        _objective(small, model, small.heldout_seeds),
        checkpoint=ck,
        resume=True,
    )
    assert resumed.gains == full.gains
    assert resumed.objective == full.objective
    assert not ck.exists()


@pytest.mark.parametrize(
    ("edit", "field", "hint"),
    [
        (("[params.L2]", "[params.L3]"), "params.L3", "unknown parameter"),
        (
            ("lower = 8.0e4\nupper = 9.6e6", "lower = 9.6e6\nupper = 8.0e4"),
            "params.L2.upper",
            "bounds reversed",
        ),
        (("lower = 5.0e-4", "lower = -5.0e-4"), "params.lam.lower", "negative time constant"),
        (("train_seeds = [0, 1]", "train_seeds = [0, 100]"), "tune.heldout_seeds", "shares"),
        (('method = "two-stage"', 'method = "newton"'), "optimizer.method", "one of"),
    ],
)
def test_bad_spec_names_the_field(tmp_path: Path, edit, field, hint):
    old, new = edit
    assert old in SPEC
    p = tmp_path / "bad.toml"
    p.write_text(SPEC.replace(old, new))
    with pytest.raises(ConfigError) as err:
        load_tuning_spec(p)
    msg = str(err.value)
    assert str(p) in msg and f"'{field}'" in msg and hint in msg and "Fix:" in msg


def test_min_max_over_scenarios_improves_the_worst_case(spec, model):
    """--robust: one gain set for several winds, by min-max (epigraph form in IPOPT)."""
    small = dataclasses.replace(
        spec,
        objective="worst",
        params=spec.params[:5],
        train_seeds=(0,),
        heldout_seeds=(9,),
        optimizer=dataclasses.replace(spec.optimizer, global_evals=24, ipopt_iter=3, ipopt_evals=4),
    )
    scs = [load_scenario("v10-a2"), load_scenario("v20-a10")]
    obj = TuningObjective(small, scs, model, load_gains())
    res = tune(obj, TuningObjective(small, scs, model, load_gains(), seeds=(9,)))
    assert res.objective < res.baseline_objective
    worst = max(np.mean(v) for v in res.train_rms.values())
    assert res.objective == pytest.approx(worst, rel=1e-12)  # the objective is the worst case


def test_stationary_objective_tunes_and_reports_simulated_numbers(spec, model):
    """objective = "stationary": the exact stationary RMS drives the search; the reported
    training and held-out figures are still simulated (seeds 0, 1 and 100-102)."""
    small = dataclasses.replace(
        spec,
        objective="stationary",
        params=spec.params[:2],
        optimizer=dataclasses.replace(spec.optimizer, global_evals=24),
    )
    obj = _objective(small, model)
    exact = obj.evaluate(obj.start()).value
    simulated = obj.evaluate_gains(obj.base, simulated=True).value
    assert exact != simulated  # two different measures of the same gain set
    res = tune(obj, _objective(small, model, seeds=small.heldout_seeds))
    assert res.stages[-1]["status"].startswith("skipped")
    assert res.heldout < res.baseline_heldout
    assert set(res.train_rms["v15-a6"]) and len(res.train_rms["v15-a6"]) == 2


def test_robust_objective_evaluates(spec, model):
    small = dataclasses.replace(spec, objective="robust-mean", params=spec.params[:2])
    obj = _objective(small, model)
    ev = obj.evaluate(obj.start())
    assert np.isfinite(ev.value) and not ev.diverged
    # The mean over sampled plants differs from the nominal exact RMS.
    nominal = _objective(dataclasses.replace(small, objective="stationary"), model)
    assert ev.value != nominal.evaluate(nominal.start()).value
