"""The exact stationary RMS against analytic truth, an independent
frequency-domain integral and long Monte Carlo simulations of the same linear regime.

Reference values name their source: a hand formula in a comment, the model spec
(/work/shared/spec/model.md, "spec"), or an independent computation written out in the test.
No test is timing-based.

Monte Carlo design (the agreement tests). The scenario is custom: v = 15 m/s, horizon 80 s,
scoring window [20, 80] s (the step transient ends near 5 s; the P and P+LQR-DOB loops have
slowest time constants of 0.32 s and 0.50 s, so the window starts more than 30 of them after
it), gust_scaling = "expected" (the stationary scaling), 64 seeds (0..63). Each seed gives one
window mean square m_i; the runs are independent (independent seeds, the gust filter starts
in its stationary distribution), so mean(m_i) estimates the stationary mean square
bias^2 + std^2 without bias, with standard error SE = std(m_i, ddof=1)/sqrt(64). The spread
across seeds carries the time correlation inside each window (dominated by the gust's
120 s-scale low frequencies), so no correlation model is needed. The tolerance is
|mean(m_i) - exact| < 4 SE (z = 4). For H-inf+LQR-DOB the window is [40, 80] s and 32 seeds: its
closed loop has a 13 Hz mode with a 4.3 s time constant that the switch excites (8 time
constants before the window); its slowest mode, the H-inf integrator shifted to -1e-3 rad/s
(1000 s), carries a negligible part of the error.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lct_opt.analysis.lyapunov import LYAPUNOV_METHODS, discrete_lyapunov
from lct_opt.analysis.stationary import (
    UNSTABLE_COST,
    stationary_error,
    stationary_objective,
    stationary_rms,
)
from lct_opt.analysis.validation import compare_with_simulation
from lct_opt.controllers.gains import GainSet
from lct_opt.loop.linearize import discrete_loop
from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.simulator import SimOptions
from lct_opt.loop.structure import CONTROLLER_NAMES
from lct_opt.model import wind
from lct_opt.model.params import load_model
from lct_opt.model.plant import build_plant
from lct_opt.model.scenario import Scenario, load_scenario
from lct_opt.model.wind.sampled import sampled_wind

Z_MAX = 4.0
"""z-value of the Monte Carlo tolerance (4 standard errors)."""
MC_SEEDS = list(range(64))
"""Seeds of the Monte Carlo agreement tests."""


@pytest.fixture(scope="module")
def model():
    return load_model()


def mc_scenario(amplitude: float, window: tuple[float, float] = (20.0, 80.0)) -> Scenario:
    """The long linear-regime scenario of the module docstring."""
    return Scenario(
        f"mc-v15-a{amplitude:g}",
        15.0,
        amplitude,
        seed=4242,
        horizon=80.0,
        window=window,
        gust_scaling="expected",
    )


# ------------------------------------------------------------------------ analytic truth


def test_p_dc_gain_equals_hand_formula(model):
    # Hand formula (lct_opt.model.plant.PlantModel.p_offset_deg_per_torque, from the spec's steady
    # state): at rest the reducer carries -T_d, so I = -T_d/(N K_DCM), u_c = R_a I / K_amp and
    # e = u_c / K_p deg. The discrete DC gain of a ZOH loop equals the continuous one.
    sc = load_scenario("v15-a6")
    res = stationary_rms(setup_controller("p"), model, sc)
    hand = build_plant(model.plant).p_offset_deg_per_torque(model.K_p) * 3600.0
    assert res.dc_gain_arcsec_per_Nm == pytest.approx(hand, rel=1e-9)
    assert res.bias_arcsec == pytest.approx(hand * model.wind.k_T * 15.0**2, rel=1e-9)


def test_dob_feedforward_removes_the_bias(model):
    # With the nominal plant the DOB estimate converges to T_d (d(d_hat)/dt = a (T_d - d_hat))
    # and the LQR-DOB "dc" gain makes the actuator torque cancel it: zero steady error.
    sc = load_scenario("v20-a10")
    p = stationary_rms(setup_controller("p"), model, sc)
    for name in ("p+lqrdob", "hinf+lqrdob"):
        r = stationary_rms(setup_controller(name), model, sc)
        assert abs(r.bias_arcsec) < 1e-9 * abs(p.bias_arcsec)


def test_torque_moments_through_a_one_step_delay(model):
    # A "loop" e_{k+1} = T_k (A = 0, B_d = C_e = 1) makes the error the torque itself, so
    # bias and variance are the torque's moments. For dv = s C x, x ~ N(0, P) Gaussian:
    # E[T] = k_T (vbar^2 + sigma^2) and, dv^2 being uncorrelated with dv (odd moments),
    # Var T = (2 k_T vbar)^2 sigma^2 + k_T^2 Var(dv^2) with Var(dv^2) = 2 sigma^4 (Isserlis).
    sc = load_scenario("v15-a10")
    one = np.ones((1, 1))
    kT, vbar = model.wind.k_T, sc.mean_speed
    for torque in ("linear", "quadratic"):
        w = sampled_wind(sc, model.wind, torque)
        r = stationary_error(np.zeros((1, 1)), one, one, w, sc.dt)
        s2 = w.gust_std**2
        quad = torque == "quadratic"
        assert r.bias_arcsec == pytest.approx(kT * (vbar**2 + (s2 if quad else 0.0)), rel=1e-12)
        assert r.std_linear_arcsec**2 == pytest.approx((2 * kT * vbar) ** 2 * s2, rel=1e-9)
        want_q = kT**2 * 2.0 * s2**2 if quad else 0.0
        assert r.std_quadratic_arcsec**2 == pytest.approx(want_q, rel=1e-9, abs=0.0)


def test_scale_is_the_wind_modules_expected_scale(model):
    # The simulator's wind for gust_scaling = "expected" (lct_opt.model.wind.realize) uses
    # the same scale as the stationary analysis, to the last bit.
    sc = dataclasses.replace(load_scenario("v10-a6"), gust_scaling="expected")
    assert sampled_wind(sc, model.wind).scale == wind.realize(sc, model.wind, 0).scale


def test_gust_variance_equals_the_filter_variance(model):
    # C_e P C_e^T of the wind-load filter is the unscaled variance of the effective gust (the
    # admittance-filtered speed the torque law sees); the analysis must report s sqrt of it.
    sc = load_scenario("v20-a2")
    w = sampled_wind(sc, model.wind)
    filt = wind.gust_filter(sc.mean_speed, model.wind)
    var = float((filt.C_e @ filt.stationary_covariance() @ filt.C_e.T)[0, 0])
    assert w.gust_std == pytest.approx(w.scale * math.sqrt(var), rel=1e-12)
    # Without an admittance it is the Davenport filter's own variance.
    bare = dataclasses.replace(model.wind, admittance="none")
    dav = wind.davenport_filter(sc.mean_speed, model.wind.L_u, model.wind.kappa)
    w0 = sampled_wind(sc, bare)
    assert w0.gust_std == pytest.approx(w0.scale * math.sqrt(dav.variance), rel=1e-12)
    assert w.gust_std < 0.99 * w0.gust_std


def test_zero_gust_is_pure_bias_and_matches_a_constant_torque_run(model):
    # No gust: the torque is the constant k_T vbar^2 and the window error of the P loop is the
    # steady offset (its transient, tau = 0.32 s, has decayed by e^-15 at t = 10 s).
    sc = Scenario("const", 15.0, 0.0, seed=1)
    setup = setup_controller("p")
    r = stationary_rms(setup, model, sc)
    assert r.std_arcsec == 0.0
    res = simulate(setup, sc, model, [0], options=SimOptions(keep_traces=False))
    assert res.scores[0].rms_arcsec == pytest.approx(abs(r.bias_arcsec), rel=1e-6)
    assert res.scores[0].mean_arcsec == pytest.approx(r.bias_arcsec, rel=1e-6)


# ------------------------------------------------------ against the frequency-domain integral


def _frequency_integral_variance(loop, w) -> float:
    """sigma^2 = (1/pi) int_0^pi |H(e^{j th})|^2 S_T(th) d th, written out independently.

    H = C_e (zI - A)^-1 B_d is the loop (arcsec per N m); the torque spectrum of the sampled
    gust is S_T = g1^2 c Q_f c^H with c = C_f (zI - A_f)^-1 (per sample, two-sided). The
    integrand peaks near th = 1e-6 (the gust's low frequencies), so it is integrated in
    ln th from 1e-13 to pi (200001 points, trapezoid); below 1e-13 the integrand is flat and
    is added as a rectangle.
    """
    th = np.geomspace(1e-13, np.pi, 200001)
    z = np.exp(1j * th)
    n, nf = loop.A.shape[0], w.Ad.shape[0]
    H = np.empty(th.size, dtype=complex)
    S = np.empty(th.size)
    for k0 in range(0, th.size, 5000):
        zz = z[k0 : k0 + 5000]
        Mh = zz[:, None, None] * np.eye(n) - loop.A
        H[k0 : k0 + 5000] = (
            loop.Ce @ np.linalg.solve(Mh, np.broadcast_to(loop.Bd, (zz.size, n, 1)))
        )[:, 0, 0]
        Mf = zz[:, None, None] * np.eye(nf) - w.Ad
        c = np.linalg.solve(np.swapaxes(Mf, 1, 2), np.broadcast_to(w.C.T, (zz.size, nf, 1)))
        c = c[:, :, 0]  # c^T: solves Mf^T c^T = C^T
        S[k0 : k0 + 5000] = w.g1**2 * np.real(np.einsum("ki,ij,kj->k", c, w.Qd, c.conj()))
    f = np.abs(H) ** 2 * S
    integral = np.trapezoid(f * th, np.log(th)) + f[0] * th[0]
    return float(integral / np.pi)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_lyapunov_matches_frequency_integral(model, name):
    sc = load_scenario("v15-a6")
    setup = setup_controller(name)
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), sc.dt)
    w = sampled_wind(sc, model.wind)
    r = stationary_rms(setup, model, sc)
    assert r.stable
    assert r.std_arcsec**2 == pytest.approx(_frequency_integral_variance(loop, w), rel=1e-8)


@pytest.mark.parametrize("name", ["p", "p+lqrdob"])
def test_doubling_agrees_with_scipy_away_from_the_unit_circle(model, name):
    # For the P and P+LQR-DOB loops (spectral radius <= 0.998) scipy's bilinear solver is
    # accurate; the two routes must agree. (On the H-inf loops, radius 1 - 1e-6, scipy loses
    # about six digits: see lct_opt.analysis.lyapunov.discrete_lyapunov.)
    sc = load_scenario("v15-a6")
    setup = setup_controller(name)
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), sc.dt)
    w = sampled_wind(sc, model.wind)
    n, nf = loop.A.shape[0], w.n_filter
    F = np.block([[loop.A, loop.Bd @ (w.g1 * w.C)], [np.zeros((nf, n)), w.Ad]])
    W = np.zeros_like(F)
    W[n:, n:] = w.Qd
    H = np.hstack([loop.Ce, np.zeros((1, nf))])
    v = [(H @ discrete_lyapunov(F, W, m) @ H.T).item() for m in LYAPUNOV_METHODS]
    assert v[0] == pytest.approx(v[1], rel=1e-9)
    # and the gust block is the wind module's stationary covariance P
    Pi = discrete_lyapunov(F, W)
    np.testing.assert_allclose(Pi[n:, n:], w.P, rtol=1e-9, atol=1e-12 * np.max(np.abs(w.P)))


def test_lyapunov_is_invariant_to_the_state_units(model):
    # Changing the units of the loop's states (a diagonal similarity) must not change the
    # error variance (an unscaled solve is off by tens of per cent for P+LQR-DOB).
    sc = load_scenario("v15-a6")
    setup = setup_controller("p+lqrdob")
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), sc.dt)
    w = sampled_wind(sc, model.wind)
    base = stationary_error(loop.A, loop.Bd, loop.Ce, w, sc.dt)
    d = np.geomspace(1e-6, 1e6, loop.A.shape[0])[np.random.default_rng(3).permutation(12)]
    A2 = loop.A * d[None, :] / d[:, None]
    r = stationary_error(A2, loop.Bd / d[:, None], loop.Ce * d[None, :], w, sc.dt)
    assert r.std_arcsec == pytest.approx(base.std_arcsec, rel=1e-8)


# --------------------------------------------------------------------- against Monte Carlo


@pytest.mark.parametrize("name", ["p", "p+lqrdob"])
def test_exact_rms_agrees_with_long_monte_carlo_small_gusts(model, name):
    # a = 2 m/s: the dv^2 term is negligible. Quantified: the exact mean squares with and
    # without it differ by less than one Monte Carlo standard error, so the linearised torque
    # is tested at the Monte Carlo's resolution.
    sc = mc_scenario(2.0)
    setup = setup_controller(name)
    exact, est = compare_with_simulation(setup, model, sc, MC_SEEDS)
    quad = stationary_rms(setup, model, sc, torque="quadratic")
    assert est.n_diverged == 0
    assert abs(quad.mean_square - exact.mean_square) < est.std_error
    assert abs(est.z_score(exact)) < Z_MAX, (exact.rms_arcsec, est.rms_arcsec, est.rms_std_error)


@pytest.mark.parametrize("name", ["p", "p+lqrdob"])
def test_quadratic_torque_agrees_with_monte_carlo_large_gusts(model, name):
    # a = 10 m/s (gust std about a quarter of vbar = 15 m/s): the dv^2 term shifts the mean
    # square by about two and a half standard errors; the quadratic model is exact while
    # v > 0, whose probability of failing, P(v < 0), is below 1e-4 here.
    sc = mc_scenario(10.0)
    setup = setup_controller(name)
    exact, est = compare_with_simulation(setup, model, sc, MC_SEEDS, torque="quadratic")
    assert exact.reverse_probability < 1e-4
    assert est.n_diverged == 0
    assert abs(est.z_score(exact)) < Z_MAX, (exact.rms_arcsec, est.rms_arcsec, est.rms_std_error)


def test_hinf_dob_agrees_once_its_13hz_mode_has_settled(model):
    # On the shipped 20 s scenarios the 13 Hz ringing of this loop after the switch (tau =
    # 4.3 s) is still in the [10, 20] s window, and the simulation exceeds the stationary
    # value (results table); with the window from 40 s the two agree.
    sc = mc_scenario(2.0, window=(40.0, 80.0))
    setup = setup_controller("hinf+lqrdob")
    exact, est = compare_with_simulation(setup, model, sc, MC_SEEDS[:32])
    assert est.n_diverged == 0
    assert abs(est.z_score(exact)) < Z_MAX, (exact.rms_arcsec, est.rms_arcsec, est.rms_std_error)


# ------------------------------------------------------------------------------ objective


def test_stationary_objective_is_the_mean_and_penalises_instability(model):
    scs = [load_scenario("v10-a2"), load_scenario("v20-a10")]
    setup = setup_controller("p+lqrdob")
    each = [stationary_rms(setup, model, sc).rms_arcsec for sc in scs]
    assert stationary_objective(setup, model, scs) == pytest.approx(np.mean(each), rel=1e-12)
    # DOB bandwidth 30 rad/s closes the feedforward through the 13 Hz mode (see
    # tuning/default_gains.toml): linearly unstable.
    bad = setup_controller("p+lqrdob", GainSet(L2=30.0 * model.plant.J_A))
    assert stationary_objective(bad, model, scs) == UNSTABLE_COST
    assert not stationary_rms(bad, model, scs[0]).stable


def _cli(argv: list[str]) -> int:
    import argparse

    from lct_opt.cli.analyze import register as add_analysis_commands

    ap = argparse.ArgumentParser(prog="lct-opt")
    add_analysis_commands(ap.add_subparsers(dest="command", required=True))
    args = ap.parse_args(argv)
    return args.func(args)


def test_cli_analyze_rms_prints_one_json_object(model, capsys):
    import json

    code = _cli(["analyze", "rms", "--controller", "p", "--scenario", "v15-a6", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0
    want = stationary_rms(setup_controller("p"), model, load_scenario("v15-a6"))
    assert doc["rms_arcsec"] == want.rms_arcsec
    assert doc["bias_arcsec"] == want.bias_arcsec and doc["std_arcsec"] == want.std_arcsec
