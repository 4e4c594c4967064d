"""The DOB-CPC chain (seed §3): observer rate, offset removal, tracking and switching."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from lct_opt import GainSet, load_model, load_scenario, setup_controller, simulate
from lct_opt.controllers import csp_block, dob_block, lqr_dob_block, lqr_dob_gains

DT = 1e-3


@pytest.fixture(scope="module")
def model():
    return load_model(calibration=False)


def test_dob_estimate_converges_at_rate_L_Bn(model):
    """On the nominal rigid antenna, d_hat -> T_d with d(d_hat)/dt = L B_n (T_d - d_hat).

    Reference: seed Eq. 19-20 with the sign resolved as in the model spec; L B_n = L2/J_A.
    The rigid antenna is integrated exactly (ZOH, constant T_d, zero reducer torque); the
    observer runs at 0.1 ms so its own zero-order hold of the measured rate (an O(dt)
    effect) stays below the 1 % tolerance on the rate.
    """
    dt = 1e-4
    p = model.plant
    L1, L2, T_d = 0.0, 20.0 * p.J_A, 5000.0  # a = 20 rad/s; L1 cancels in continuous time
    a = L2 / p.J_A
    z, T_do = ca.SX.sym("z"), ca.SX.sym("T_do")
    th, om, thm = ca.SX.sym("th"), ca.SX.sym("om"), ca.SX.sym("thm")
    d_hat, _, z1, _ = dob_block(z, T_do, th, om, thm, L1, L2, 0.002, p.J_A, p.D1, p.K_RDC, p.N, dt)
    f = ca.Function("dob", [z, T_do, th, om, thm], [d_hat, z1])
    # Rigid antenna with the motor angle following it, so the reducer carries no torque.
    A = np.array([[0.0, 1.0], [0.0, -p.D1 / p.J_A]])
    M = np.zeros((3, 3))
    M[:2, :2], M[1, 2] = A * dt, dt / p.J_A
    E = __import__("scipy").linalg.expm(M)
    x, zk, est = np.zeros(2), 0.0, []
    for _ in range(20000):
        dh, zk = (float(v) for v in f(zk, 0.0, x[0], x[1], p.N * x[0]))
        est.append(dh)
        x = E[:2, :2] @ x + E[:2, 2] * T_d
    est = np.array(est)
    assert abs(est[-1] - T_d) < 1e-9 * T_d  # converged after 2 s (40 time constants)
    err = T_d - est
    k = np.arange(500, 4000)  # 0.05 to 0.4 s
    rate = -np.polyfit(k * dt, np.log(err[k]), 1)[0]
    assert rate == pytest.approx(a, rel=1e-2)


def test_lqr_dob_removes_the_steady_offset(model):
    """P alone leaves e = -R_a T/(N K_DCM K_amp K_p) deg (hand formula, spec DC relations);
    P+LQR-DOB drives it below 1e-3 arcsec."""
    sc = load_scenario("v15-a6").with_wind(0.0, 0.0)
    T = 7000.0
    p = model.plant
    hand = -p.R_a * T / (p.N * p.K_DCM * p.K_amp * model.K_p) * 3600.0
    out = {}
    for name in ("p", "p+lqrdob"):
        setup = setup_controller(name, GainSet())
        inp = setup.inputs(model, sc)
        from lct_opt.loop.simulator import Simulator

        sim = Simulator(setup.structure, sc.dt, sc.n_steps)
        res = sim.run(inp, np.full((1, sc.n_steps), T), sc.window)
        out[name] = res.e_arcsec[0, -1]
    assert out["p"] == pytest.approx(hand, rel=1e-6)
    assert abs(out["p+lqrdob"]) < 1e-3


@pytest.mark.parametrize("ff", ["dc", "costate"])
def test_lqr_dob_tracks_a_step(model, ff):
    """The internal actuator model's torque C_g x_g tracks a step r: exactly with the "dc"
    gain; with the spec's costate gain the ratio is q/(1+q), q = (Q/R) G(0)^2, from the
    return-difference identity at s = 0 (G(0) = N K_DCM K_amp / R_a = 1.2e5 N m/V)."""
    Q, R = 15.0, 1e9
    g = lqr_dob_gains(model.plant, Q, R, DT, ff)
    xg, r = np.zeros((3, 1)), 1000.0
    for _ in range(20000):
        u, xg = lqr_dob_block(xg, r, g.K1, g.K_r, g.Agd, g.Bgd)
    torque = float((g.C_g @ xg)[0, 0])
    p = model.plant
    G0 = p.N * p.K_DCM * p.K_amp / p.R_a
    q = Q / R * G0**2
    expected = r if ff == "dc" else r * q / (1 + q)
    assert torque == pytest.approx(expected, rel=1e-9)
    assert g.dc_ratio == pytest.approx(expected / r, rel=1e-9)


def test_csp_switches_when_error_first_enters_delta_h(model):
    sc = load_scenario("v15-a6")
    g = GainSet()
    res = simulate(setup_controller("p+lqrdob", g), sc, model, [0])
    e_deg = np.abs(res.e_arcsec[0]) / 3600.0
    k = int(np.argmax(e_deg <= g.delta_h))
    fine = res.fine[0]
    assert fine[k] == 1.0 and np.all(fine[:k] == 0.0)
    assert res.scores[0].t_switch == pytest.approx(k * sc.dt)


def test_hysteresis_prevents_chatter():
    e = ca.SX.sym("e")
    m = ca.SX.sym("m")
    f = {}
    for band in (0.0, 0.05):
        u, w = csp_block(e, m, 1.0, 2.0, 0.1, band)
        f[band] = ca.Function("csp", [e, m], [w])
    t = np.arange(2000) * DT
    e_seq = 0.1 + 0.02 * np.sin(2 * math.pi * 7 * t)  # wanders across delta_h = 0.1 deg
    e_seq[0] = 1.0
    counts = {}
    for band, fn in f.items():
        mode, modes = 0.0, []
        for ek in e_seq:
            mode = float(fn(ek, mode))
            modes.append(mode)
        counts[band] = int(np.sum(np.abs(np.diff(modes)) > 0))
    assert counts[0.0] > 20  # Eq. 34 chatters at 7 Hz
    assert counts[0.05] == 1  # switches once and holds
