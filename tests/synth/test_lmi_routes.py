"""The LMI routes of the LCT loop: pole regions, H2/H-inf, the gain bound, the wind shaping.

Mirrors lct_opt/synth/{region,disturbance,lmi_plant,lmi_multi,routes}.py. Every check is
against an independent recomputation (eigenvalues, a frequency sweep, the stationary
analysis, a matrix exponential) or an analytic fact stated where it is used; nothing here
depends on timing.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
import scipy.linalg
from test_hinf import textbook_plant  # same folder (pytest puts it on sys.path)

from lct_opt.io.errors import ConfigError, SynthesisError
from lct_opt.model.params import load_model
from lct_opt.model.plant import RAD2DEG, build_plant
from lct_opt.model.scenario import load_scenario
from lct_opt.synth import (
    GainBound,
    HinfWeights,
    LmiDesign,
    LmiOptions,
    PoleRegion,
    SynthesisOptions,
    TorqueDisturbance,
    WeightSpec,
    h2hinf_route,
    solve_lmi,
    synthesize,
    torque_disturbance_model,
)
from lct_opt.synth.region import move_weight_pole
from lct_opt.synth.weights import load_weights

# ----------------------------------------------------------------------------- regions


def test_region_parse_and_membership() -> None:
    r = PoleRegion.parse("alpha=0.5, radius=100,sector=45")
    assert (r.alpha, r.radius, r.sector_deg) == (0.5, 100.0, 45.0)
    # by the definitions: Re s <= -0.5, |s| <= 100, |Im s| <= tan(45 deg) (-Re s)
    assert r.contains(np.array([-1.0 + 0.9j, -50.0, -0.5]))
    assert not r.contains(np.array([-0.4]))
    assert not r.contains(np.array([-1.0 + 1.2j]))
    assert not r.contains(np.array([-101.0]))
    with pytest.raises(ConfigError, match="pole_region"):
        PoleRegion.parse("beta=1")
    with pytest.raises(ConfigError, match="empty"):
        PoleRegion(alpha=5.0, radius=1.0)


def test_region_characteristic_matrices_describe_the_region() -> None:
    # Chilali & Gahinet: s lies in the region iff L + M s + M^T conj(s) < 0 for every part.
    r = PoleRegion(alpha=0.5, radius=10.0, sector_deg=60.0)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-12, 2, 400) + 1j * rng.uniform(-12, 12, 400)
    for s in pts:
        inside = all(
            np.linalg.eigvalsh(L + M * s + M.T * np.conj(s)).max() < 0
            for L, M in r.characteristic()
        )
        margin = r.violation(np.array([s]))
        if abs(margin) > 1e-9:
            assert inside == (margin < 0), s


def test_moved_weight_pole_keeps_crossover_and_far_asymptote() -> None:
    # makeweight: |W(j wc)| = 1 by construction; the low-pass W1 keeps HFG, the high-pass W3
    # keeps LFG, and the new pole is the one asked for.
    w = HinfWeights.paper()
    region = PoleRegion(alpha=0.5, radius=2000.0)
    w1 = move_weight_pole(w.W1, region)
    w3 = move_weight_pole(w.W3, region)
    assert w1.pole == pytest.approx(0.55, rel=1e-12)  # 10 % inside Re s <= -0.5
    assert w3.pole == pytest.approx(2000.0 / 1.1, rel=1e-12)
    assert w1.hfg == w.W1.hfg and w3.lfg == w.W3.lfg
    for spec in (w1, w3):
        assert spec.magnitude(np.array([spec.crossover]))[0] == pytest.approx(1.0, rel=1e-12)
    assert move_weight_pole(w.W2, region) is w.W2
    assert move_weight_pole(WeightSpec(5000.0, 0.1, 5.0), PoleRegion()) == WeightSpec(
        5000.0, 0.1, 5.0
    )


@pytest.mark.parametrize("spec", ["alpha=3", "radius=5", "sector=30", "alpha=2,radius=4,sector=20"])
def test_textbook_poles_in_region(spec: str) -> None:
    # Eigenvalues of the recomputed closed loop, not the solver's certificate.
    region = PoleRegion.parse(spec)
    res = solve_lmi(textbook_plant(), LmiOptions(region=region))
    assert res.stable and region.contains(res.closed_loop_poles, rtol=1e-6)
    assert res.hinf_norm <= res.gamma * (1 + 1e-3)
    # a region can only cost: never below the unconstrained optimum 1 + sqrt(3)
    assert res.gamma >= (1 + math.sqrt(3.0)) * (1 - 1e-3)


# ----------------------------------------------------------------------------- the LCT loop


@cache
def lct(method: str, region: str = "", gain: str = ""):
    opts = SynthesisOptions(
        region=PoleRegion.parse(region) if region else PoleRegion(),
        gain_bound=GainBound.parse(gain) if gain else None,
    )
    return synthesize(method, options=opts)


def test_lmi_stabilises_true_plant_within_two_percent_of_riccati() -> None:
    # Reference: gamma_opt of the Riccati route (SLICOT SB10AD) on the paper's weights.
    ric, res = lct("riccati"), lct("lmi")
    assert res.stable_true_plant and res.method == "lmi-general"
    assert res.gamma <= 1.02 * ric.gamma_opt
    assert res.hinf_norm <= res.gamma * (1 + 1e-3)


def test_lmi_half_plane_region_on_the_true_loop() -> None:
    res = lct("lmi", "alpha=0.5")
    poles = res.loop_poles  # the unshifted 7-state plant with the controller
    assert res.stable_true_plant
    assert poles.real.max() <= -0.5 * (1 - 1e-6)
    assert any("W1: pole moved" in n for n in res.notes)
    # the figures use the given weights: the recomputed norm, not the design level
    assert res.hinf_norm >= lct("lmi").hinf_norm * (1 - 1e-3)


def _loop_gain_ks(K, w: np.ndarray) -> np.ndarray:
    """|K S| on the true plant at w (rad/s), by direct evaluation of the transfer functions."""
    pm = build_plant(load_model().plant)
    out = []
    for wk in w:
        s = 1j * wk
        P = (pm.C * RAD2DEG @ np.linalg.solve(s * np.eye(7) - pm.A, pm.B))[0, 0]
        k = (K.C @ np.linalg.solve(s * np.eye(K.order) - K.A, K.B) + K.D)[0, 0]
        out.append(abs(k / (1 + k * P)))
    return np.array(out)


def test_gain_bound_holds_on_a_frequency_sweep() -> None:
    res = lct("lmi", gain="2000@300")
    w = np.geomspace(1.0, 1e6, 400)
    ks = _loop_gain_ks(res.controller, w)
    bound = 2000.0 * np.abs(1 + 300.0 / (1j * w))  # |W_n K S| <= 1, W_n = s / (k (s + w_g))
    assert np.all(ks <= bound * (1 + 1e-3))
    assert res.stable_true_plant
    # without it the controller's gain there is far above (tens of kV/deg): it binds
    free = _loop_gain_ks(lct("lmi").controller, np.array([1e4]))[0]
    assert free > 5 * 2000.0


def _first_order_torque(td: TorqueDisturbance, corner_hz: float = 0.5) -> TorqueDisturbance:
    """A first-order stand-in for the scenario's torque model, of the same standard deviation.

    The shipped wind torque has 11 states (gust filter and admittance); the mixed SDP on it
    takes many minutes. The bounds checked below hold for any torque model, so the fast test
    uses this one state (x' = -a x + sigma sqrt(2 a) w has stationary std sigma).
    """
    a = 2.0 * math.pi * corner_hz
    s = td.torque_std
    return TorqueDisturbance(
        np.array([[-a]]),
        np.array([[s * math.sqrt(2.0 * a)]]),
        np.array([[1.0]]),
        td.mean_torque,
        "first-order",
    )


def test_h2hinf_bounds_hold_on_a_first_order_wind() -> None:
    m, sc = load_model(), load_scenario("v15-a6")
    td = _first_order_torque(torque_disturbance_model(sc, m))
    assert td.torque_std == pytest.approx(torque_disturbance_model(sc, m).torque_std, rel=1e-9)
    ric = synthesize("riccati")
    gmax = 1.2 * ric.gamma_opt
    res = h2hinf_route(
        load_weights(None),
        build_plant(m.plant),
        LmiDesign(disturbance=td, gamma_max=gmax),
        SynthesisOptions().lmi,
    )
    assert res.gamma == pytest.approx(gmax, rel=1e-12)
    assert res.stable_true_plant
    # the SDP's certificate bounds the recomputed continuous H2 norm; the H-inf bound holds
    assert res.h2_norm_continuous <= res.h2_bound * (1 + 1e-3)
    assert res.hinf_norm <= gmax * (1 + 1e-3)


@pytest.mark.slow
def test_h2hinf_bounds_and_independent_h2() -> None:
    # On the shipped 11-state wind torque (about 18 min here): run with ``pytest -m slow``.
    from lct_opt.studies.lmi import h2hinf_design

    res = h2hinf_design(SynthesisOptions())
    ric = synthesize("riccati", options=SynthesisOptions())
    assert res.gamma_max == pytest.approx(1.2 * ric.gamma_opt, rel=1e-12)
    assert res.stable_true_plant
    assert res.h2_norm <= res.h2_bound * (1 + 1e-3)
    assert res.hinf_norm <= res.gamma_max * (1 + 1e-3)
    # The stationary analysis samples the loop at 1 ms (Tustin controller, torque held over
    # the step); the continuous H2 norm of the design loop must agree closely.
    assert res.h2_norm == pytest.approx(res.h2_norm_continuous, rel=1e-2)


def test_riccati_refuses_lmi_requests() -> None:
    from lct_opt.cli.main import main

    assert main(["synth", "--method", "riccati", "--pole-region", "alpha=1"]) == 2


def test_infeasible_fixed_pole_names_the_fix() -> None:
    # The gust filter's slowest pole (about -1.6e-3 rad/s at 15 m/s) is no controller's to
    # move: a half-plane beyond it is refused before any SDP.
    with pytest.raises(SynthesisError, match="wind-torque model"):
        synthesize("h2hinf", options=SynthesisOptions(region=PoleRegion(alpha=0.5)))


# ----------------------------------------------------------------------------- the wind


def test_torque_model_resamples_to_the_stationary_wind() -> None:
    # The continuous model sampled again at dt gives the stationary analysis's sampled wind:
    # A_d = expm(A dt) and Q_d = int_0^dt e^{A t} B B^T e^{A^T t} dt (Van Loan).
    from lct_opt.model.wind.sampled import sampled_wind

    m, sc = load_model(), load_scenario("v15-a6")
    td = torque_disturbance_model(sc, m)
    sw = sampled_wind(sc, m.wind, "linear")
    dt = sc.dt
    np.testing.assert_allclose(scipy.linalg.expm(td.A * dt), sw.Ad, rtol=0, atol=1e-12)
    n = td.order
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -td.A * dt, td.B @ td.B.T * dt, td.A.T * dt
    E = scipy.linalg.expm(M)
    Qd = E[n:, n:].T @ E[:n, n:]
    np.testing.assert_allclose(Qd, sw.Qd, rtol=1e-6, atol=1e-12 * np.abs(sw.Qd).max())
    # linearised torque: std = 2 k_T vbar sigma_gust
    expected = 2 * m.wind.k_T * sc.mean_speed * sw.gust_std
    assert td.torque_std == pytest.approx(expected, rel=1e-9)


def test_cli_prints_region_poles_and_gamma(tmp_path, capsys) -> None:
    import json

    from lct_opt.cli.main import main

    out = tmp_path / "k.json"
    argv = ["synth", "--method", "lmi", "--pole-region", "alpha=0.5", "--json", "--out", str(out)]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    poles = np.array([complex(re, im) for re, im in doc["closed_loop_poles"]])
    assert PoleRegion(alpha=0.5).contains(poles) and doc["stable_true_plant"]
    assert doc["hinf_norm"] == pytest.approx(lct("lmi", "alpha=0.5").hinf_norm, rel=1e-9)
    assert doc["h2_norm"] is None  # strict JSON: no H2 figures outside h2hinf
    assert out.is_file()
