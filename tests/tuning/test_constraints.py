"""Hard constraints of a tuning: the table, exact derivatives, feasibility, reports, failures.

References: finite differences of the same functions (central, in the optimiser's unit box);
:func:`lct_opt.analysis.frequency.analyze_controller` for the nominal margins (what
``lct-opt analyze freq`` prints); the white-noise model of quantisation (variance q^2/12,
q = 2 pi / 2^B), whose RMS through a linear loop scales exactly as 2^-B.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lct_opt.controllers.gains import GainSet
from lct_opt.io.errors import ConfigError
from lct_opt.loop.setup import ControllerSetup, setup_controller
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario
from lct_opt.tuning.constraint_report import InfeasibleError
from lct_opt.tuning.constraint_spec import ConstraintBound, ConstraintsSpec
from lct_opt.tuning.constraints import ConstraintSet
from lct_opt.tuning.gainfile import load_gainset
from lct_opt.tuning.objective import INFEASIBLE_COST, TuningObjective
from lct_opt.tuning.run import tune
from lct_opt.tuning.smooth import make_layout, smooth_rows
from lct_opt.tuning.spec import load_tuning_spec

SMALL = """
[tune]
controller = "hinf+lqrdob"
objective = "stationary"
train_seeds = [0]
heldout_seeds = [100]

[params.L2]
lower = 8.0e4
upper = 9.6e6
[params.lam]
lower = 5.0e-4
upper = 0.2
[params.k_b]
lower = 0.2
upper = 4.0
scale = "linear"

[constraints]
plants = 0

[constraints.modulus_margin]
min = 0.5

[optimizer]
method = "two-stage"
global_evals = 36
popsize = 6
ipopt_iter = 20
ipopt_evals = 30
seed = 3
"""

GAINS = GainSet(L2=6e5, lam=0.01, R=1e7, k_b=0.8, k_f=0.9)


@pytest.fixture(scope="module")
def model():
    return load_model(calibration=False)  # physical wind constants: independent of calibrate


def _spec(tmp_path: Path, text: str, name: str = "spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return load_tuning_spec(p)


@pytest.fixture(scope="module")
def tuned(tmp_path_factory, model):
    """A small constrained tuning (nominal modulus margin >= 0.5) and its free twin."""
    d = tmp_path_factory.mktemp("tuned")
    spec = _spec(d, SMALL)
    sc = load_scenario("v15-a6")
    gs, res = tune(sc, spec, model)
    free = dataclasses.replace(
        spec,
        constraints=dataclasses.replace(
            spec.constraints, bounds=(ConstraintBound("stability", 0.0, None),)
        ),
    )
    _, res_free = tune(sc, free, model)
    return gs, res, res_free, gs.write(d / "v15-a6.json")


# ------------------------------------------------------------------------ the spec table


def test_constraints_table_reads_bounds_and_defaults(tmp_path):
    spec = _spec(
        tmp_path,
        SMALL.replace("[constraints.modulus_margin]\nmin = 0.5", "")
        + """
[constraints.phase_margin]
min = 30.0
ensemble = false

[constraints.encoder]
bits = 20
max = 0.5
""",
    )
    c = spec.constraints
    assert c.bound("modulus_margin").nominal == 0.5  # the default m
    assert c.bound("phase_margin").ensemble is None  # nominal plant only
    assert c.bound("stability") is not None  # always checked
    assert c.encoder_bits == 20 and c.bound("encoder").nominal == 0.5


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        ("[constraints.modulus_margin]\nmin = 1.5", "constraints.modulus_margin.min"),
        ("[constraints.modulus_margin]\nmin = 0.5\nensemble = 'yes'", "ensemble"),
        ("[constraints.encoder]\nbits = 4\nmax = 1.0", "constraints.encoder.bits"),
        ("[constraints.encoder]\nbits = 20", "constraints.encoder.max"),
        ("[constraints.modulus_margin]\nmin = 0.5\ntypo = 1", "constraints.modulus_margin.typo"),
    ],
)
def test_constraints_table_names_the_bad_field(tmp_path, edit, field):
    text = SMALL.replace("[constraints.modulus_margin]\nmin = 0.5", edit)
    with pytest.raises(ConfigError) as err:
        _spec(tmp_path, text)
    assert field in str(err.value)


def test_ensemble_seed_must_differ_from_the_monte_carlo(model):
    cs = ConstraintsSpec(bounds=(ConstraintBound("stability", 0.0, 0.0),), plants=2, seed=20250)
    with pytest.raises(ConfigError, match="Monte Carlo seed"):
        ConstraintSet(cs, model, 1e-3)


# ------------------------------------------------------------------------ derivatives


@pytest.fixture(scope="module")
def every_constraint(model):
    spec = ConstraintsSpec(
        bounds=(
            ConstraintBound("modulus_margin", 0.5, 0.4),
            ConstraintBound("gain_margin", 6.0, 6.0),
            ConstraintBound("phase_margin", 30.0, None),
            ConstraintBound("stability", 1e-4, 1e-4),
            ConstraintBound("controller_gain", 1e3, None),
            ConstraintBound("encoder", 0.5, 0.5),
        ),
        encoder_bits=20,
        motor_bits=16,
        plants=2,
        corner_modes=1,
        seed=7,
    )
    return ConstraintSet(spec, model, 1e-3)


@pytest.mark.parametrize("controller", ["hinf+lqrdob", "p+lqrdob"])
def test_constraint_derivatives_equal_finite_differences(every_constraint, model, controller):
    """Every row's exact Jacobian against central differences, Richardson-extrapolated from
    relative steps 1e-2 and 5e-3 (truncation O(h^4)).

    Tolerance: 1e-4 of the difference plus 1e-5 of the column's largest entry. Smaller steps
    meet round-off: some real modes of these loops crowd together near z = 1, and their
    eigenvalues carry errors near 1e-12. The slowest decay-rate row of the H-inf loop is the
    shifted integrator at -1e-3 rad/s, whose rate does not move (its difference is round-off).
    """
    cs = every_constraint
    s = setup_controller(controller, GAINS, model=model)
    names = ("L2", "lam", "R", "k_b", "k_f")
    lin = cs.linearize(s, names)
    layout = make_layout(cs)
    g, J = smooth_rows(cs, lin, layout)
    assert g.shape == (layout.size,) and J.shape == (layout.size, len(names))

    def central(n: str, rel: float) -> np.ndarray:
        v = getattr(GAINS, n)
        rows = []
        for sgn in (1, -1):
            gs = ControllerSetup(
                s.name, GAINS.replace(**{n: v * (1 + sgn * rel)}), s.structure, s.hinf
            )
            rows.append(smooth_rows(cs, cs.linearize(gs), layout)[0])
        return (rows[0] - rows[1]) / (2 * rel * v)

    for i, n in enumerate(names):
        fd = (4.0 * central(n, 5e-3) - central(n, 1e-2)) / 3.0
        tol = 1e-4 * np.abs(fd) + 1e-5 * np.max(np.abs(J[:, i]))
        bad = np.abs(J[:, i] - fd) > tol
        assert not bad.any(), (n, [layout.labels[k] for k in np.flatnonzero(bad)])


def test_stationary_gradient_equals_finite_differences(model):
    spec = load_tuning_spec("paper_protocol")
    scs = [load_scenario("v15-a6"), load_scenario("v20-a10")]
    obj = TuningObjective(spec, scs, model, GAINS)
    u = obj.start()
    F, J = obj.stationary_value_and_jacobian(u)
    # the value is the analysis module's exact stationary RMS
    assert np.mean(F) == pytest.approx(obj.evaluate(u).value, rel=1e-12)

    def central(i: int, h: float) -> np.ndarray:
        e = np.zeros_like(u)
        e[i] = h
        up = obj.stationary_value_and_jacobian(u + e)[0]
        return (up - obj.stationary_value_and_jacobian(u - e)[0]) / (2 * h)

    for i in range(u.size):  # Richardson from unit-box steps 1e-3 and 5e-4
        fd = (4.0 * central(i, 5e-4) - central(i, 1e-3)) / 3.0
        # atol: the doubling's relative accuracy (~1e-10 of an O(1) RMS) over a 5e-4 step
        np.testing.assert_allclose(J[:, i], fd, rtol=2e-5, atol=1e-6)


def test_quantisation_rms_scales_as_two_to_minus_bits(model):
    s = setup_controller("hinf+lqrdob", GAINS, model=model)
    rms = []
    for bits in (18, 20):
        spec = ConstraintsSpec(
            bounds=(ConstraintBound("stability", 0.0, None),), plants=0, encoder_bits=bits
        )
        cs = ConstraintSet(spec, model, 1e-3)
        rms.append(cs.noise_rms(cs.linearize(s)))
    assert rms[0] / rms[1] == pytest.approx(4.0, rel=1e-9)


def test_refined_nominal_margin_is_what_analyze_freq_reports(every_constraint, model):
    from lct_opt.analysis.frequency import analyze_controller

    s = setup_controller("hinf+lqrdob", GAINS, model=model)
    rep = every_constraint.final_report(s)
    want = analyze_controller(s, model, 1e-3).margins.modulus_margin
    assert rep.plants[0].modulus_margin == want
    fast = every_constraint.evaluate(s).plants[0].modulus_margin
    assert fast == pytest.approx(want, rel=1e-6)  # the optimiser's refined grid minimum


# ------------------------------------------------------------------------ tuning


def test_active_constraint_is_reported_active(tuned):
    """The free twin ends below m = 0.5; the constrained set sits on the bound."""
    gs, res, res_free, _ = tuned
    free_mm = res_free.constraints.plants[0].modulus_margin
    assert free_mm < 0.5
    check = res.constraints.check("modulus_margin")
    assert check.holds and check.active
    assert 0.0 <= check.relative_slack <= 0.01
    assert "modulus_margin" in res.constraints.active
    assert res.stages[-1]["multipliers"]["modulus_margin"] > 0  # IPOPT's multiplier
    assert (
        res.constraints.check("stability").holds and not res.constraints.check("stability").active
    )


def test_constraint_report_in_the_gain_set_provenance(tuned, model):
    gs, res, _, path = tuned
    back = load_gainset(path, model)
    doc = back.provenance.constraints
    assert doc["report"]["active"] == ["modulus_margin"]
    assert doc["ensemble"]["seed"] == 1 and doc["ensemble"]["plants"] == []
    assert back.provenance.constraints == gs.provenance.constraints
    from lct_opt.analysis.frequency import analyze_controller

    setup = setup_controller(back.controller, back.gains, back.feedback, model=model)
    assert analyze_controller(setup, model, back.dt).margins.modulus_margin >= 0.5


def test_infeasible_constraint_ends_with_no_feasible_point(tmp_path, model):
    """0.001 arcsec of quantisation noise from an 8-bit encoder: infeasible by construction."""
    text = SMALL + "\n[constraints.encoder]\nbits = 8\nmax = 0.001\n"
    spec = _spec(tmp_path, text.replace("global_evals = 36", "global_evals = 12"))
    with pytest.raises(InfeasibleError, match="no feasible point") as err:
        tune(load_scenario("v15-a6"), spec, model)
    assert "encoder <= 0.001 arcsec" in str(err.value)
    assert not err.value.report.feasible


def test_cli_exit_code_of_an_infeasible_spec(tmp_path, capsys):
    from lct_opt.cli import main as cli_main
    from lct_opt.cli.common import EXIT_INFEASIBLE

    text = SMALL + "\n[constraints.encoder]\nbits = 8\nmax = 0.001\n"
    p = tmp_path / "infeasible.toml"
    p.write_text(text.replace("global_evals = 36", "global_evals = 12"))
    args = ["tune", "--spec", str(p), "--out", str(tmp_path / "o"), "--calibration", "none"]
    assert cli_main.main([*args, "--json"]) == EXIT_INFEASIBLE == 5
    err = capsys.readouterr().err
    assert "no feasible point" in err and "encoder" in err
    assert not (tmp_path / "o" / "v15-a6.json").exists()


def test_failed_synthesis_is_an_infeasible_point(tmp_path, model):
    """A synthesis past its time limit is ranked, not raised; when every one fails, the run
    ends with a clear error naming the synthesis."""
    text = (
        (
            SMALL.replace(
                "[constraints]", "[params.W1_crossover]\nlower = 2.0\nupper = 10.0\n\n[constraints]"
            )
            + "\n[hinf]\ntime_limit_s = 0.001\n"
        )
        .replace("global_evals = 36", "global_evals = 6")
        .replace("popsize = 6", "popsize = 3")
    )
    spec = _spec(tmp_path, text)
    obj = TuningObjective(spec, [load_scenario("v15-a6")], model, GainSet())
    ev = obj.evaluate(obj.start())
    assert ev.value >= INFEASIBLE_COST and not ev.feasible
    assert "time limit" in ev.constraints.synthesis_error
    with pytest.raises(InfeasibleError, match="synthesis"):
        tune(load_scenario("v15-a6"), spec, model)


def test_cotuned_weights_resynthesise_and_cache(tmp_path, model):
    text = (
        SMALL.replace(
            "[constraints]", "[params.W1_crossover]\nlower = 2.0\nupper = 10.0\n\n[constraints]"
        )
        + "\n[hinf]\nresolution = 4\n"
    )
    spec = _spec(tmp_path, text)
    obj = TuningObjective(spec, [load_scenario("v15-a6")], model, GainSet())
    u = obj.start()
    u[-1] = 0.5  # W1 0 dB at sqrt(20) rad/s, snapped to the grid of quarters
    a = obj.hinf_for(obj.candidate(u))
    u2 = u.copy()
    u2[-1] = 0.51  # the same grid cell: the cached controller
    b = obj.hinf_for(obj.candidate(u2))
    assert a is b and obj.candidate(u2).weights["W1_crossover"] == pytest.approx(math.sqrt(20.0))
    assert not np.allclose(a.A, obj.setup.hinf.A)  # not the paper's weights' controller
