"""The MATLAB export: the file round-trips through scipy.io.loadmat and its blocks, composed as
the file says, are the Python controller."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.io

from lct_opt import load_gains, load_model, load_scenario, setup_controller
from lct_opt.controllers.lqr_dob import lqr_dob_gains
from lct_opt.loop.runs import wind_torque_batch
from lct_opt.loop.simulator import Simulator
from lct_opt.loop.structure import C_NAMES, YI
from lct_opt.studies.export_c import ExportError, record_run, sampled_at_rate
from lct_opt.studies.export_mat import export_mat


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("v15-a6")


def _load(path):
    """What MATLAB's ``load`` gives: structs with fields, every matrix 2-D."""
    return scipy.io.loadmat(path, struct_as_record=False, squeeze_me=False)


def _s(x):
    return x[0, 0]


def _ss(b):
    """A block's (A, B, C, D) as MATLAB's ``ss(b.A, b.B, b.C, b.D, Ts)`` would take them."""
    return tuple(np.asarray(getattr(b, k), dtype=float) for k in "ABCD")


def _step(mats, x, u):
    A, B, C, D = mats
    y = (C @ x if x.size else np.zeros(C.shape[0])) + D @ u
    return y, (A @ x + B @ u if x.size else x)


def mat_controller(doc, meas, r):
    """The composite controller rebuilt from the file alone, as its ``composition`` says:
    the P, H-inf, DOB observer, DOB filter and LQR-DOB blocks, switch and saturation.

    Returns the commands u_c (V) and, per step, |k_b u_b| + |k_f u_d| in fine tracking (V):
    the size of the terms whose sum (far smaller, near cancellation) is the command.
    """
    blocks, sw = _s(doc["blocks"]), _s(doc["switching"])
    P, H = _ss(_s(blocks.p)), _ss(_s(blocks.hinf))
    Ob, F, L = (_ss(_s(getattr(blocks, n))) for n in ("dob_observer", "dob_filter", "lqr_dob"))
    names = ("k_b", "k_f", "delta_h", "hysteresis", "U_COM", "bumpless")
    k_b, k_f, dh, hy, U, bl = (float(_s(getattr(sw, n))) for n in names)
    reset = np.asarray(sw.hinf_reset, dtype=float)
    xh, xo, xf, xl = (np.zeros(M[0].shape[0]) for M in (H, Ob, F, L))
    fine, us, terms = 0.0, [], []
    for y in meas:
        y = np.asarray(y, dtype=float)
        e = np.array([(r - y[0]) * (180.0 / math.pi)])
        u_p = float(_step(P, np.zeros(0), e)[0][0])
        u_b, xh_run = _step(H, xh, e)
        d_hat, xo = _step(Ob, xo, y)
        T_do, xf = _step(F, xf, d_hat)
        u_d, xl = _step(L, xl, -T_do)
        w = 1.0 if abs(e[0]) <= dh + hy * fine else 0.0
        u = w * (k_b * u_b[0] + k_f * u_d[0]) + (1 - w) * u_p
        us.append(min(max(u, -U), U))
        terms.append(w * (abs(k_b * u_b[0]) + abs(k_f * u_d[0])))
        xh = xh_run if w else bl * reset[:, 0] * (u_p - H[3][0, 0] * e[0])
        fine = w
    return np.array(us), np.array(terms)


def test_mat_blocks_reproduce_the_python_controller(model, scenario, tmp_path):
    """The blocks of the file, composed by its own recipe, give the commands of the Python
    controller (the CasADi step the C export and the simulator share) over a 12 s closed-loop
    run. In fine tracking the command (about 0.2 V) is the sum of an H-inf and an LQR-DOB term
    of up to thousands of volts, so the rounding of another arithmetic order scales with the
    terms: max |du_c| <= 1e-12 of the largest term sum |k_b u_b| + |k_f u_d|."""
    setup = setup_controller("hinf+lqrdob", load_gains())
    res = export_mat(setup, model, scenario, 1000.0, tmp_path / "k.mat", "default")
    doc = _load(res.path)
    at = sampled_at_rate(setup, model, scenario, 1000.0)
    meas, u_py = record_run(at.setup, at.inputs, model, scenario, 12.0)
    r = float(at.inputs.c[C_NAMES.index("r")])
    u_mat, terms = mat_controller(doc, meas, r)
    assert len(u_mat) == 12000
    assert np.max(terms) > 100 * np.max(np.abs(u_py[terms > 0]))  # the near-cancellation
    assert np.max(np.abs(u_mat - u_py)) <= 1e-12 * np.max(terms)
    assert float(doc["Ts"][0, 0]) == 1e-3 == res.Ts


def test_hinf_block_is_the_simulators_discretised_controller(model, scenario, tmp_path):
    """The .mat H-inf block driven by the compiled simulator's error gives the simulator's
    logged u_b to 1e-12 of its peak in fine tracking (thousands of volts: the gain passes 1e4
    V/deg); its matrices are the simulator's Tustin ones bit for bit."""
    setup = setup_controller("hinf+lqrdob", load_gains())
    res = export_mat(setup, model, scenario, 1000.0, tmp_path / "k.mat")
    b = _s(_s(_load(res.path)["blocks"]).hinf)
    A, B, C, D = _ss(b)
    Kd = setup.hinf.discretize(1e-3)
    for got, want in zip((A, B, C, D), (Kd.A, Kd.B, Kd.C, Kd.D), strict=True):
        np.testing.assert_array_equal(got, want)
    n = 8000
    sim = Simulator(setup.structure, scenario.dt, n)
    W = wind_torque_batch(scenario, model, [3])[0][:n]
    Y = sim.raw(setup.inputs(model, scenario), W)
    e = (np.deg2rad(scenario.step_deg) - Y[YI["theta_A"]]) * (180.0 / math.pi)
    fine = Y[YI["fine"]]
    assert fine[-1] == 1.0 and fine[0] == 0.0  # the run slews, then tracks finely
    x = np.zeros(A.shape[0])
    u_b = np.empty(n)
    for k in range(n):  # bumpless off: the state is held at 0 outside fine tracking
        u_b[k] = (C @ x)[0] + D[0, 0] * e[k]
        x = fine[k] * (A @ x + B[:, 0] * e[k])
    peak = np.max(np.abs(Y[YI["u_b"]][fine == 1.0]))
    assert np.max(np.abs(u_b - Y[YI["u_b"]])) <= 1e-12 * peak


@pytest.mark.parametrize("rate", [1000.0, 500.0])
def test_lqr_dob_gains_and_units_round_trip(rate, model, scenario, tmp_path):
    gains = load_gains()
    setup = setup_controller("hinf+lqrdob", gains)
    res = export_mat(setup, model, scenario, rate, tmp_path / "k.mat")
    doc = _load(res.path)
    Ts = 1.0 / rate
    assert float(doc["Ts"][0, 0]) == pytest.approx(Ts, rel=1e-15)
    lq = lqr_dob_gains(model.plant, gains.Q, gains.R, res.Ts, gains.feedforward_gain)
    s = _s(doc["lqr_dob"])
    np.testing.assert_array_equal(s.K1, lq.K1)
    assert float(s.K_r[0, 0]) == lq.K_r
    np.testing.assert_array_equal(s.Agd, lq.Agd)
    np.testing.assert_array_equal(s.Bgd, lq.Bgd)
    blk = _s(_s(doc["blocks"]).lqr_dob)
    np.testing.assert_array_equal(blk.C, -lq.K1)
    np.testing.assert_array_equal(blk.A, lq.Agd - lq.Bgd @ lq.K1)
    assert float(_s(blk.Ts)) == res.Ts
    units = _s(doc["units"])
    assert str(units.Ts[0]) == "s"
    gain_units = _s(units.gains)
    for name in _s(doc["gains"])._fieldnames:
        assert isinstance(getattr(gain_units, name)[0], str)  # every gain has its unit
    assert str(_s(units.switching).delta_h[0]) == "deg"
    assert [str(u[0]) for u in blk.StateUnit[0]] == ["A", "rad/s", "rad"]


def test_dob_blocks_follow_the_observer_update(model, scenario, tmp_path):
    """The observer and filter blocks are the exact discrete updates of seed Eq. 19-24: the
    observer's pole is exp(-L2/J_A Ts), the filter's exp(-Ts/lam), and a held disturbance
    estimate settles at unit DC gain through the filter."""
    gains = load_gains()
    setup = setup_controller("p+lqrdob", gains)
    res = export_mat(setup, model, scenario, 1000.0, tmp_path / "k.mat")
    blocks = _s(_load(res.path)["blocks"])
    assert not hasattr(blocks, "hinf")
    obs, filt = _s(blocks.dob_observer), _s(blocks.dob_filter)
    assert obs.A[0, 0] == pytest.approx(math.exp(-gains.L2 / model.plant.J_A * 1e-3), rel=1e-15)
    assert filt.A[0, 0] == pytest.approx(math.exp(-1e-3 / gains.lam), rel=1e-15)
    A, B, C, D = _ss(filt)
    assert (C @ np.linalg.solve(np.eye(1) - A, B) + D)[0, 0] == pytest.approx(1.0, rel=1e-14)


def test_refused_at_an_unstable_rate_writes_nothing(model, scenario, tmp_path):
    setup = setup_controller("p+lqrdob", load_gains())
    with pytest.raises(ExportError, match="200 Hz is unstable"):
        export_mat(setup, model, scenario, 200.0, tmp_path / "k.mat")
    assert list(tmp_path.iterdir()) == []


def test_p_controller_is_a_static_gain(model, scenario, tmp_path):
    setup = setup_controller("p", dataclasses.replace(load_gains(), K_p=42.0))
    res = export_mat(setup, model, scenario, 1000.0, tmp_path / "p.mat")
    b = _s(_s(_load(res.path)["blocks"]).p)
    assert b.A.shape == (0, 0) and b.B.shape == (0, 1) and b.C.shape == (1, 0)
    assert float(b.D[0, 0]) == 42.0
    assert [bl.name for bl in res.blocks] == ["p"]


def test_same_export_same_bytes(model, scenario, tmp_path):
    setup = setup_controller("hinf+lqrdob", load_gains())
    a = export_mat(setup, model, scenario, 1000.0, tmp_path / "a.mat", "default")
    b = export_mat(setup, model, scenario, 1000.0, tmp_path / "b.mat", "default")
    assert a.path.read_bytes() == b.path.read_bytes()
    assert _load(a.path)["__header__"].startswith(b"MATLAB 5.0 MAT-file, written by lct-opt")
