"""H-inf synthesis: one parametrised suite that both routes (SLICOT Riccati, LMI) must pass.

Mirrors lct_opt/synth/{weights,plant,analysis,riccati,lmi,lmi_df,result}.py. Every reference
value says where it comes from; nothing here depends on timing.
"""

from __future__ import annotations

import json
import math
from functools import cache

import numpy as np
import pytest

from lct_opt.io.errors import ConfigError, SynthesisError
from lct_opt.synth import (
    GeneralizedPlant,
    HinfWeights,
    LmiOptions,
    PlantOptions,
    RiccatiOptions,
    WeightSpec,
    build_generalized_plant,
    hinf_norm,
    load_controller,
    load_weights,
    loop_margins,
    plot_weights,
    reduce,
    solve_lmi,
    solve_riccati,
    synthesize,
)
from lct_opt.synth.analysis import StateSpaceData

ROUTES = ("riccati", "lmi")
"""The two routes of the shared suite (``h2hinf`` has its own tests, test_lmi_routes.py)."""

# ----------------------------------------------------------------------------- problems


def textbook_plant(a: float = 1.0) -> GeneralizedPlant:
    r"""The scalar DGKF problem with a closed-form optimal gamma.

    x' = a x + w1 + u,  z = [x; u],  y = x + w2  (D12 = [0; 1], D21 = [0, 1],
    D12' C1 = 0, B1 D21' = 0: the "normalised" case of Doyle, Glover, Khargonekar & Francis,
    IEEE TAC 34(8), 1989, Theorem 3).

    Derivation of the reference value. With c = 1 - gamma^-2 both Riccati equations read
    2 a X - c X^2 + 1 = 0, so X = Y = (a + sqrt(a^2 + c)) / c, which is stabilizing for every
    gamma > 1. The remaining condition rho(XY) = X^2 < gamma^2 is binding: X = gamma gives
    a + sqrt(a^2 + 1 - gamma^-2) = gamma - 1/gamma; squaring and multiplying by gamma^2,
    gamma^4 - 2a gamma^3 - 3 gamma^2 + 2a gamma + 2 = (gamma^2 - 2a gamma - 2)(gamma^2 - 1) = 0,
    whose largest root is gamma_opt = a + sqrt(a^2 + 2); for a = 1, 1 + sqrt(3).
    """
    A = np.array([[a]])
    B = np.array([[1.0, 0.0, 1.0]])
    C = np.array([[1.0], [0.0], [1.0]])
    D = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    return GeneralizedPlant(A, B, C, D, nw=2, nz=2, nu=1, ny=1, state_scales=np.ones(1))


TEXTBOOK_GAMMA = 1.0 + math.sqrt(3.0)  # closed form derived in textbook_plant's docstring


def mild_weights() -> HinfWeights:
    """The paper's weights with W2 = 1e-2 instead of 1e-6 (a less singular control weight)."""
    return HinfWeights.paper().replace(W2=WeightSpec.constant(1e-2, "test: less singular W2"))


PROBLEMS = {
    "textbook": lambda: textbook_plant(),
    "lct-paper": lambda: build_generalized_plant(HinfWeights.paper()),
    "lct-mild-W2": lambda: build_generalized_plant(mild_weights()),
}


KEEP_INTEGRATOR = PlantOptions(integrator_shift=0.0)
"""The LMI route designs on the true plant: the free integrator kept (no shift)."""

PROBLEMS_UNSHIFTED = {
    "textbook": lambda: textbook_plant(),
    "lct-paper": lambda: build_generalized_plant(HinfWeights.paper(), KEEP_INTEGRATOR),
    "lct-mild-W2": lambda: build_generalized_plant(mild_weights(), KEEP_INTEGRATOR),
}


@cache
def solved(route: str, problem: str):
    if route == "riccati":
        return solve_riccati(PROBLEMS[problem]())
    return solve_lmi(PROBLEMS_UNSHIFTED[problem]())


CASES = [(r, p) for p in PROBLEMS for r in ROUTES]


# ----------------------------------------------------------------------------- the suite


@pytest.mark.parametrize(("route", "problem"), CASES)
def test_closed_loop_stable(route: str, problem: str) -> None:
    res = solved(route, problem)
    assert res.stable
    assert np.all(res.closed_loop_poles.real < 0)


@pytest.mark.parametrize(("route", "problem"), CASES)
def test_recomputed_norm_within_gamma(route: str, problem: str) -> None:
    # hinf_norm is recomputed by lct_opt.synth.analysis (sweep + Hamiltonian test), not
    # reported by the solver.
    res = solved(route, problem)
    assert res.hinf_norm <= res.gamma * (1 + 1e-3)
    assert res.gamma_opt <= res.gamma * (1 + 1e-12)


@pytest.mark.parametrize("route", ROUTES)
def test_textbook_optimal_gamma(route: str) -> None:
    # Reference: gamma_opt = 1 + sqrt(3), derived in textbook_plant's docstring.
    res = solved(route, "textbook")
    assert res.gamma_opt == pytest.approx(TEXTBOOK_GAMMA, rel=1e-3)


@pytest.mark.parametrize("problem", ["lct-paper", "lct-mild-W2"])
def test_lmi_gamma_matches_riccati(problem: str) -> None:
    # Reference: the Riccati route (SLICOT SB10AD) on the same generalized plant.
    # gamma_opt is each route's optimum; gamma the level of the controller it returns (the
    # Riccati route backs off 2 % by default, the LMI route not at all).
    ric, lmi = solved("riccati", problem), solved("lmi", problem)
    assert lmi.gamma_opt == pytest.approx(ric.gamma_opt, rel=0.02)
    assert lmi.gamma == pytest.approx(ric.gamma_opt, rel=0.02)


@pytest.mark.parametrize(("route", "problem"), [c for c in CASES if c[1] != "textbook"])
def test_controller_stabilizes_unshifted_plant(route: str, problem: str) -> None:
    res = solved(route, problem)
    assert res.stable_true_plant
    assert res.gain_margin > 2.0 and res.phase_margin_deg > 30.0
    # W1 and W3 both pass 0 dB at 5 and 6 rad/s (seed §4.1): the loop crosses over there.
    assert 3.0 < res.crossover < 8.0


def test_lmi_paper_loop_poles_are_those_of_the_true_plant() -> None:
    # The LMI route designs on the unshifted plant, so its design loop is the true one: the
    # loop poles (7-state plant with the controller) are stable, and the slowest lies to the
    # left of the stability margin Re s <= -1e-4 rad/s that every closed-loop pole obeys.
    res = solved("lmi", "lct-paper")
    assert res.stable_true_plant and res.hinf_norm_true_plant == pytest.approx(res.hinf_norm)
    assert res.loop_poles.size == 7 + res.order
    assert res.loop_poles.real.max() <= -1e-4 * (1 - 1e-6)


def test_controller_maps_deg_to_volts() -> None:
    res = solved("riccati", "lct-paper")
    K = res.controller.ss
    assert K.ninputs == 1 and K.noutputs == 1
    assert list(K.input_labels) == ["e"] and list(K.output_labels) == ["u_c"]
    # DC gain in V/deg is of the order of the existing P gain, 50 V/deg (seed §4.1 keeps it).
    m = res.matrices()
    dc = float((m.C @ np.linalg.solve(-m.A, m.B) + m.D)[0, 0])
    assert 1.0 < dc < 1e3


def test_save_and_load_controller(tmp_path) -> None:
    res = solved("riccati", "lct-paper")
    out = res.save(tmp_path / "ctrl" / "hinf.json")
    assert [p.name for p in out.parent.iterdir()] == ["hinf.json"]  # no temp file left
    back = load_controller(out)
    m = res.matrices()
    for a, b in ((back.A, m.A), (back.B, m.B), (back.C, m.C), (back.D, m.D)):
        np.testing.assert_array_equal(a, b)
    assert back.metadata["input"]["unit"] == "deg" and back.metadata["output"]["unit"] == "V"
    assert back.metadata["gamma"] == res.gamma
    assert back.ss.nstates == res.order
    json.loads(res.to_json())


def test_load_controller_names_file_and_field(tmp_path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": 1, "A": [[0.0]], "B": [[1.0]], "C": [[1.0]]}))
    with pytest.raises(ConfigError) as err:
        load_controller(bad)
    assert "bad.json" in str(err.value) and "'D'" in str(err.value)


def test_reduce_keeps_slow_part_and_reports_loss() -> None:
    res = solved("riccati", "lct-paper")
    red = reduce(res, res.order - 1)
    assert red.order == res.order - 1
    assert red.kept_slow >= 1  # the W1 pole near -1e-3 rad/s is kept whole
    assert red.stable
    assert red.norm_loss == pytest.approx(red.hinf_norm / red.hinf_norm_full - 1.0)
    assert abs(red.norm_loss) < 1e-2
    with pytest.raises(SynthesisError, match="slow"):
        reduce(res, 0)


def test_synthesize_api_uses_the_shipped_weights() -> None:
    res = synthesize("riccati")
    assert res.weights is not None and res.weights.W1.lfg == 5000.0
    assert res.gamma == pytest.approx(solved("riccati", "lct-paper").gamma, rel=1e-9)
    with pytest.raises(ConfigError, match="method"):
        synthesize("mixsyn")


def test_riccati_backoff_one_keeps_sb10ad_controller() -> None:
    gp = textbook_plant()
    res = solve_riccati(gp, RiccatiOptions(backoff=1.0))
    assert res.options["controller_from"] == "sb10ad"
    assert res.gamma == res.gamma_opt


# ----------------------------------------------------------------------------- weights


def test_weight_asymptotes_and_crossover() -> None:
    # makeweight semantics: |W(0)| = LFG, |W(j wc)| = 1, |W(j inf)| = HFG (by construction).
    for spec in (HinfWeights.paper().W1, HinfWeights.paper().W3):
        mag = spec.magnitude(np.array([0.0, spec.crossover, 1e12]))
        assert mag[0] == pytest.approx(spec.lfg, rel=1e-12)
        assert mag[1] == pytest.approx(1.0, rel=1e-12)
        assert mag[2] == pytest.approx(spec.hfg, rel=1e-6)


def test_weight_needs_unit_level_between_asymptotes() -> None:
    with pytest.raises(ConfigError, match="LFG < 1 < HFG or HFG < 1 < LFG"):
        WeightSpec(5.0, 2.0, 1.0)


def test_weight_file_matches_the_paper() -> None:
    w = load_weights()
    assert w.W1.as_dict() == HinfWeights.paper().W1.as_dict()
    assert w.W2.lfg == 1e-6 and w.W2.is_constant
    assert w.W3.as_dict() == HinfWeights.paper().W3.as_dict()


def test_weight_file_errors_name_file_and_field(tmp_path) -> None:
    src = load_weights().path.read_text()  # type: ignore[union-attr]
    bad = tmp_path / "w.toml"
    bad.write_text(src.replace("hfg = 0.1 ", "hfg = -0.1 "))
    with pytest.raises(ConfigError) as err:
        load_weights(bad)
    assert "w.toml" in str(err.value) and "W1.hfg" in str(err.value)
    bad.write_text(src.replace("hfg = 0.1 ", "hfg = 3.0 "))
    with pytest.raises(ConfigError, match="W1.lfg/hfg"):
        load_weights(bad)


def test_plot_weights_writes_png(tmp_path) -> None:
    out = plot_weights(HinfWeights.paper(), tmp_path / "fig11.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ----------------------------------------------------------------------------- analysis


def test_hinf_norm_of_second_order_resonance() -> None:
    # Reference: 1/(s^2 + 2 zeta s + 1) peaks at 1 / (2 zeta sqrt(1 - zeta^2)) at
    # w = sqrt(1 - 2 zeta^2) (textbook resonance formula, zeta < 1/sqrt(2)).
    zeta = 0.1
    A = np.array([[0.0, 1.0], [-1.0, -2 * zeta]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    r = hinf_norm(A, B, C, np.zeros((1, 1)))
    assert r.value == pytest.approx(1 / (2 * zeta * math.sqrt(1 - zeta**2)), rel=1e-7)
    assert r.peak_frequency == pytest.approx(math.sqrt(1 - 2 * zeta**2), rel=1e-4)


def test_gain_margin_of_triple_lag() -> None:
    # Reference: L = 1/(s(s+1)(s+2)) crosses -180 deg at w = sqrt(2), where |L| = 1/6, so
    # GM = 6 exactly (Routh: s^3 + 3 s^2 + 2 s + k is marginal at k = 6).
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -2.0, -3.0]])
    L = StateSpaceData(
        A, np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1))
    )
    m = loop_margins(L)
    assert m.gain_margin == pytest.approx(6.0, rel=1e-8)
    assert m.phase_crossover == pytest.approx(math.sqrt(2.0), rel=1e-8)


def test_plant_output_in_degrees_and_integrator_shifted() -> None:
    gp = build_generalized_plant(HinfWeights.paper())
    Ap, _, Cp = gp.plant_true  # type: ignore[misc]
    assert np.abs(Cp).max() == pytest.approx(180.0 / math.pi)
    ev = np.linalg.eigvals(gp.A)
    assert np.min(np.abs(ev)) > 5e-4  # the free integrator moved to -1e-3 rad/s
    assert gp.conditioning["integrators_shifted"] == 1.0
    assert "state_scaling_ratio" in gp.conditioning
    with pytest.raises(ConfigError, match="integrator_shift"):
        PlantOptions(integrator_shift=1e-3)


def test_lmi_options_validate() -> None:
    with pytest.raises(ConfigError):
        LmiOptions(structure="nope")
