"""Wind records: the written record reads back exactly, a torque column is replayed as
written, and a speed-only record gets the model's admittance before the torque law.

References: the admittance is Davenport's square-plate form chi^2(f) = 1/(1 + (2 f sqrt(A) /
vbar)^(4/3))^2 (spec/model.md, "Updates after the first build"); its stored fit is within
ADMITTANCE_ERROR_BOUND_DB (0.12 dB) of it (lct_opt.model.wind.admittance). The exact
discretisation is checked against scipy.signal.cont2discrete (zero-order hold), an
independent route.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.signal

from lct_opt.io.errors import ConfigError
from lct_opt.model import wind
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario

WIND = load_model().wind  # the shipped model: Davenport admittance
BARE = dataclasses.replace(WIND, admittance="none")
DT = 1e-3


def _grid(n: int) -> np.ndarray:
    return np.arange(n) * DT  # the simulator's grid (lct_opt.loop.runs.wind_torque_batch)


def _speed_record(v: np.ndarray) -> wind.WindRecord:
    return wind.WindRecord(t=_grid(v.size), values=v, kind="speed")


# ---------------------------------------------------------------------- the file format


def test_written_record_reads_back_to_the_last_bit(tmp_path):
    sc = load_scenario("v15-a6")
    real = wind.realize(sc, WIND, 7)
    p = wind.write_wind_record(tmp_path / "r.csv", real.t, real.v, real.T_d, ["a comment"])
    assert p.read_text().splitlines()[:2] == ["# a comment", "t_s,v_mps,torque"]
    rec = wind.load_wind_record(p)
    assert rec.kind == "torque" and rec.value_column == "torque"
    assert rec.time_column == "t_s" and rec.speed_column == "v_mps"
    assert np.array_equal(rec.t, real.t)
    assert np.array_equal(rec.values, real.T_d)
    assert np.array_equal(rec.speed, real.v)


def test_torque_column_is_replayed_exactly_on_a_shorter_grid(tmp_path):
    # A 30 s record replayed on a 20 s grid: every grid time is a record time, so the torque
    # is the written one bit for bit (no interpolation rounding), and the speed rides along.
    sc = load_scenario("v15-a6").with_horizon(30.0)
    real = wind.realize(sc, WIND, 2)
    p = wind.write_wind_record(tmp_path / "r.csv", real.t, real.v, real.T_d)
    rep = wind.replay_record(wind.load_wind_record(p), _grid(20000), WIND)
    assert rep.source == "torque" and rep.v_e is None
    assert np.array_equal(rep.T_d, real.T_d[:20000])
    assert np.array_equal(rep.v, real.v[:20000])
    assert rep.mean_speed == pytest.approx(float(np.mean(real.v[:20000])), rel=1e-15)


def test_three_column_file_with_a_short_row_names_the_fix(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("t_s,v_mps,torque\n0,15,100\n0.001,15\n")
    with pytest.raises(ConfigError) as info:
        wind.load_wind_record(p)
    e = info.value
    assert e.path == p and e.field == "torque"
    assert "line 3 has 2 fields, the header 3" in str(e) and "exactly 3 fields" in str(e)


# ------------------------------------------------------------- a speed record's admittance


def test_speed_record_without_admittance_is_the_quasi_steady_law():
    v = 15.0 + np.sin(np.arange(5000) * 0.01)
    rep = wind.replay_record(_speed_record(v), _grid(v.size), BARE)
    assert np.array_equal(rep.v_e, v)
    assert np.array_equal(rep.T_d, wind.wind_torque(v, BARE.k_T))


def test_constant_record_gives_a_constant_torque():
    # Started in steady state: a constant speed passes the admittance unchanged (unit DC
    # gain), so T = k_T v^2 at every step.
    v = np.full(3000, 12.5)
    rep = wind.replay_record(_speed_record(v), _grid(v.size), WIND)
    np.testing.assert_allclose(rep.T_d, WIND.k_T * 12.5**2, rtol=1e-14)
    assert rep.mean_speed == 12.5 and rep.admittance == "davenport"


def test_admittance_starts_in_steady_state_and_matches_scipy_zoh():
    # The filter output y_k = C x_k of the ZOH-discretised admittance, started at
    # x_0 = (I - Ad)^-1 Bd u_0, against scipy.signal.cont2discrete + dlsim from that state.
    filt = wind.admittance_filter("davenport", 15.0, WIND.admittance_area)
    rng = np.random.default_rng(5)
    u = 0.5 + rng.standard_normal(4000)
    y = wind.admittance_response(filt, u, DT)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((filt.A, filt.B, filt.C, 0.0), DT, "zoh")
    x0 = np.linalg.solve(np.eye(filt.order) - Ad, Bd[:, 0] * u[0])
    _, ref, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, DT), u, x0=x0)
    assert y[0] == pytest.approx(u[0], rel=1e-12)  # unit DC gain
    np.testing.assert_allclose(y, ref[:, 0], rtol=0, atol=1e-11 * np.max(np.abs(u)))


def test_speed_record_torque_spectrum_drops_as_chi_squared():
    # A broadband speed record (15 m/s + white noise of 0.1 m/s, small enough that the
    # v^2 term is 1e-5 of the linear one) through the model's admittance: the torque PSD
    # over the PSD without the admittance is |chi|^2. Welch on the same input both times,
    # 200 s at 1 kHz, segments of 8192. Tolerance 0.25 dB: the stored fit's bound (0.12 dB)
    # plus the estimator's bias (the filter's 1 s memory against 8 s segments); measured
    # deviations +0.018, -0.041, -0.003 and -0.062 dB at 1, 5, 13 and 50 Hz.
    rng = np.random.default_rng(13)
    v = 15.0 + 0.1 * rng.standard_normal(200_000)
    rec = _speed_record(v)
    with_adm = wind.replay_record(rec, rec.t, WIND)
    without = wind.replay_record(rec, rec.t, BARE)
    f, p1 = scipy.signal.welch(with_adm.T_d, fs=1 / DT, nperseg=8192)
    _, p0 = scipy.signal.welch(without.T_d, fs=1 / DT, nperseg=8192)
    chi2 = wind.davenport_admittance(f, with_adm.mean_speed, WIND.admittance_area)
    for f0 in (1.0, 5.0, 13.0, 50.0):
        band = (f > 0.9 * f0) & (f < 1.1 * f0)
        got = 10 * np.log10(np.mean(p1[band]) / np.mean(p0[band]))
        want = 10 * np.log10(np.mean(chi2[band]))
        assert got == pytest.approx(want, abs=0.25), f0
    # At 13 Hz (the reflector mode) the load drops by 32 dB: chi^2 = 5.9e-4 at 15 m/s (spec).
    band = (f > 12.0) & (f < 14.0)
    assert 10 * np.log10(np.mean(p1[band]) / np.mean(p0[band])) < -31.5


def test_speed_record_with_non_positive_mean_is_refused(tmp_path):
    p = tmp_path / "calm.csv"
    p.write_text(
        "t,wind_speed\n" + "".join(f"{k * 0.01!r},{(-1) ** k * 0.5}\n" for k in range(400))
    )
    rec = wind.load_wind_record(p)
    with pytest.raises(ConfigError) as info:
        wind.record_torque(rec, np.arange(300) * 0.01, WIND)
    e = info.value
    assert e.path == p and e.field == "wind_speed"
    assert "mean speed" in str(e) and 'kind = "none"' in str(e) and "torque column" in str(e)
    # without an admittance the quasi-steady law needs no mean speed
    T = wind.record_torque(rec, np.arange(300) * 0.01, BARE)
    assert np.array_equal(
        T, wind.wind_torque(wind.resample_record(rec, np.arange(300) * 0.01), BARE.k_T)
    )
