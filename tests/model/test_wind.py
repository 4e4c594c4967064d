"""The wind model: spectrum, fit, discretisation, Eq. 35 scaling, determinism, replay."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

from lct_opt.io.errors import ConfigError
from lct_opt.model import wind
from lct_opt.model.params import load_model
from lct_opt.model.scenario import list_scenarios, load_scenario

SCENARIOS = list_scenarios()
WIND = load_model().wind
BARE = dataclasses.replace(WIND, admittance="none")  # the whole gust acts (first build)
BARE_30 = dataclasses.replace(BARE, k_T_override=30.0)  # k_T = 30 N m s^2/m^2, no admittance
KAPPA = 0.005  # spec/model.md, "Wind": kappa = 0.005
L_U = 1200.0  # spec/model.md, "Wind": L_u = 1200 m


def test_nine_seed_scenarios_are_shipped():
    # seed §4.1: mean speeds 10, 15, 20 m/s x gust amplitudes 2, 6, 10 m/s.
    winds = {(load_scenario(s).mean_speed, load_scenario(s).gust_amplitude) for s in SCENARIOS}
    assert winds == {(v, a) for v in (10.0, 15.0, 20.0) for a in (2.0, 6.0, 10.0)}


# ------------------------------------------------------------------------- spectrum


def test_davenport_psd_integrates_to_closed_form():
    # Analytic: with df/f = dx/x, int_0^inf S_v df = 4 kappa vbar^2 int_0^inf x/(1+x^2)^(4/3) dx
    # = 4 kappa vbar^2 * 3/2 = 6 kappa vbar^2.
    vbar = 15.0
    total, _ = scipy.integrate.quad(
        lambda u: (lambda f: f * wind.davenport_psd(f, vbar, L_U, KAPPA))(math.exp(u)),
        -40.0,
        40.0,
        limit=500,
        epsabs=0.0,
        epsrel=1e-10,
    )
    assert total == pytest.approx(6 * KAPPA * vbar**2, rel=1e-8)
    assert wind.davenport_band_variance(0.0, math.inf, vbar, L_U, KAPPA) == pytest.approx(
        6 * KAPPA * vbar**2, rel=1e-14
    )
    band, _ = scipy.integrate.quad(
        lambda f: wind.davenport_psd(f, vbar, L_U, KAPPA), 0.1, 2.0, epsabs=0.0, epsrel=1e-11
    )
    assert wind.davenport_band_variance(0.1, 2.0, vbar, L_U, KAPPA) == pytest.approx(band, rel=1e-9)


def test_davenport_psd_asymptotes():
    # From the formula: S_v ~ 4 kappa L_u^2 f for x << 1 (independent of vbar), and
    # S_v ~ 4 kappa vbar^2 x^(-2/3) / f for x >> 1.
    vbar = 10.0
    f = 1e-9
    assert wind.davenport_psd(f, vbar, L_U, KAPPA) == pytest.approx(
        4 * KAPPA * L_U**2 * f, rel=1e-9
    )
    f = 1e6
    x = L_U * f / vbar
    assert wind.davenport_psd(f, vbar, L_U, KAPPA) == pytest.approx(
        4 * KAPPA * vbar**2 * x ** (-2 / 3) / f, rel=1e-9
    )


# ----------------------------------------------------------------------------- fit


def test_stored_fit_equals_a_fresh_refit():
    fresh = wind.refit_davenport()
    stored = wind.DAVENPORT_FIT
    assert len(stored.poles) == wind.FIT_ORDER
    np.testing.assert_allclose(fresh.gain, stored.gain, rtol=1e-7)
    np.testing.assert_allclose(fresh.poles, stored.poles, rtol=1e-7)
    np.testing.assert_allclose(fresh.zeros, stored.zeros, rtol=1e-7)
    x = np.geomspace(*stored.x_range, 501)
    np.testing.assert_allclose(fresh.response_db(x), stored.response_db(x), atol=1e-7)


def test_fit_is_stable_and_minimum_phase():
    fit = wind.DAVENPORT_FIT
    assert all(p > 0 for p in fit.poles) and all(z > 0 for z in fit.zeros)
    filt = wind.davenport_filter(15.0, L_U, KAPPA)
    assert np.all(np.linalg.eigvals(filt.A).real < 0)
    # The cascade realisation has the poles -a p_i on the diagonal, a = 2 pi vbar / L_u.
    a = 2 * math.pi * 15.0 / L_U
    np.testing.assert_allclose(np.sort(-np.diag(filt.A)), a * np.asarray(fit.poles), rtol=1e-14)
    assert np.array_equal(filt.A, np.tril(filt.A))


def test_fit_error_over_the_normalized_range():
    # The bound documented at FIT_ERROR_BOUND_WIDE_DB (achieved 0.628 dB).
    x = np.geomspace(*wind.NORMALIZED_FIT_RANGE, 20001)
    err = wind.DAVENPORT_FIT.error_db(x)
    assert np.max(np.abs(err)) <= wind.FIT_ERROR_BOUND_WIDE_DB
    assert np.sqrt(np.mean(err**2)) <= 0.22  # achieved 0.213 dB


@pytest.mark.parametrize("name", SCENARIOS)
def test_fit_error_db_for_every_scenario(name):
    # Bound documented at FIT_ERROR_BOUND_DB: 0.35 dB over 1e-3..50 Hz at L_u = 1200 m
    # (achieved 0.316 / 0.320 / 0.320 dB max, ~0.20 dB RMS at 10 / 15 / 20 m/s).
    scn = load_scenario(name)
    err = wind.davenport_filter(scn.mean_speed, L_U, KAPPA).fit_error_db(1e-3, 50.0)
    assert err.max_db <= wind.FIT_ERROR_BOUND_DB
    assert err.rms_db <= 0.21
    assert (err.f_lo, err.f_hi) == (1e-3, 50.0)


@pytest.mark.parametrize("vbar", [5.0, 30.0])
@pytest.mark.parametrize("L_u", [100.0, 5000.0])
def test_fit_error_at_the_corners_of_the_supported_range(vbar, L_u):
    err = wind.davenport_filter(vbar, L_u, KAPPA).fit_error_db(1e-3, 50.0, n_points=4001)
    assert err.max_db <= wind.FIT_ERROR_BOUND_WIDE_DB


def test_state_space_matches_the_pole_zero_fit():
    # 2 |H(j 2 pi f)|^2 = 4 kappa vbar L_u |G(j x)|^2 by construction (DavenportFilter docstring).
    vbar = 20.0
    filt = wind.davenport_filter(vbar, L_U, KAPPA)
    f = np.geomspace(1e-4, 1e3, 300)
    lhs = 10 * np.log10(filt.psd(f))
    rhs = 10 * np.log10(4 * KAPPA * vbar * L_U) + wind.DAVENPORT_FIT.response_db(L_U * f / vbar)
    np.testing.assert_allclose(lhs, rhs, atol=1e-9)


def test_lyapunov_variance_is_the_psd_integral():
    # Unit-intensity convention: var = C P C^T = int_0^inf 2|H|^2 df (one-sided) exactly, and
    # it equals the Davenport integral over the fit band within the fit error.
    vbar = 10.0
    filt = wind.davenport_filter(vbar, L_U, KAPPA)
    model_total, _ = scipy.integrate.quad(
        lambda u: math.exp(u) * filt.psd(np.array([math.exp(u)]))[0],
        math.log(1e-9),
        math.log(1e7),
        limit=1000,
        epsabs=0.0,
        epsrel=1e-10,
    )
    assert filt.variance == pytest.approx(model_total, rel=1e-7)
    band = wind.davenport_band_variance(1e-3, 50.0, vbar, L_U, KAPPA)
    assert abs(10 * math.log10(filt.variance / band)) <= wind.FIT_ERROR_BOUND_DB
    # and the whole Davenport variance 6 kappa vbar^2 = 3 (m/s)^2:
    assert abs(10 * math.log10(filt.variance / (6 * KAPPA * vbar**2))) <= wind.FIT_ERROR_BOUND_DB


def test_bad_filter_parameters_raise_config_error():
    with pytest.raises(ConfigError, match="wind.mean_speed"):
        wind.davenport_filter(0.0, L_U, KAPPA)
    with pytest.raises(ConfigError, match="wind.L_u"):
        wind.davenport_filter(10.0, -1.0, KAPPA)


# ------------------------------------------------------------------- discretisation


@pytest.mark.parametrize(("vbar", "L_u", "dt"), [(15.0, 1200.0, 1e-3), (30.0, 100.0, 0.05)])
def test_exact_discretisation_against_analytic_identities(vbar, L_u, dt):
    # Analytic truth: Ad = expm(A dt); Q_d = int_0^dt e^{A t} B B^T e^{A^T t} dt, which also
    # equals P - Ad P Ad^T for the stationary P. The second case is stiff (|A| dt ~ 1e3).
    filt = wind.davenport_filter(vbar, L_u, KAPPA)
    disc = wind.discretize_filter(filt, dt)
    np.testing.assert_allclose(disc.Ad, scipy.linalg.expm(filt.A * dt), rtol=1e-12, atol=1e-15)
    ref, _ = scipy.integrate.quad_vec(
        lambda t: (lambda E: E @ filt.B @ filt.B.T @ E.T)(scipy.linalg.expm(filt.A * t)),
        0.0,
        dt,
        epsabs=0.0,
        epsrel=1e-12,
        limit=2000,
    )
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(disc.Qd - ref)) <= 1e-11 * scale
    P = disc.P
    lyap = filt.A @ P + P @ filt.A.T + filt.B @ filt.B.T
    assert np.max(np.abs(lyap)) <= 1e-9 * np.max(np.abs(filt.B @ filt.B.T))
    assert np.max(np.abs(disc.Qd - (P - disc.Ad @ P @ disc.Ad.T))) <= 1e-11 * scale


# ------------------------------------------------------------------ Eq. 35 scaling


@pytest.mark.parametrize("name", SCENARIOS)
def test_eq35_amplitude_is_exact_for_every_scenario(name):
    # seed Eq. 35: (max dv - min dv) / 2 over the horizon equals the scenario amplitude.
    scn = load_scenario(name)
    # It measures the free-stream wind; the torque comes from the admittance-filtered speed.
    scn = load_scenario(name)
    real = wind.realize(scn, WIND, run_seed=0)
    amp = 0.5 * (real.dv.max() - real.dv.min())
    assert abs(amp - scn.gust_amplitude) <= 1e-12 * scn.gust_amplitude
    assert abs(real.amplitude - scn.gust_amplitude) <= 1e-12 * scn.gust_amplitude
    assert real.t.shape == real.dv.shape == real.v.shape == real.T_d.shape == (scn.n_steps,)
    np.testing.assert_array_equal(real.t, np.arange(scn.n_steps) * scn.dt)
    np.testing.assert_array_equal(real.v, scn.mean_speed + real.dv)
    np.testing.assert_array_equal(real.T_d, WIND.k_T * real.v_e * np.abs(real.v_e))
    assert real.k_T == WIND.k_T
    # The admittance takes energy out of the gust: the effective speed varies less.
    assert np.std(real.v_e) < np.std(real.v)


def test_realize_uses_the_documented_seed_and_filter():
    scn = load_scenario("v15-a6")
    real = wind.realize(scn, WIND, run_seed=4)
    rng = np.random.default_rng(np.random.SeedSequence([scn.seed, 4]))
    filt = wind.gust_filter(scn.mean_speed, WIND)
    raw, raw_e = wind.wind_batch(filt, scn.n_steps, scn.dt, [rng])
    np.testing.assert_array_equal(real.dv, real.scale * raw[:, 0])
    np.testing.assert_array_equal(real.v_e, scn.mean_speed + real.scale * raw_e[:, 0])
    assert real.scale == scn.gust_amplitude / (0.5 * (raw.max() - raw.min()))


def test_without_admittance_the_gust_is_the_davenport_filters_to_the_bit():
    # admittance = "none" is the first build's wind: the Davenport filter alone, v_e = v.
    scn = load_scenario("v15-a6")
    real = wind.realize(scn, BARE, run_seed=4)
    rng = np.random.default_rng(np.random.SeedSequence([scn.seed, 4]))
    filt = wind.davenport_filter(scn.mean_speed, WIND.L_u, WIND.kappa)
    raw = wind.gust_realization(filt, scn.n_steps, scn.dt, rng)
    np.testing.assert_array_equal(real.dv, real.scale * raw)
    np.testing.assert_array_equal(real.v_e, real.v)
    np.testing.assert_array_equal(real.T_d, BARE.k_T * real.v * np.abs(real.v))


def test_zero_amplitude_gives_zero_gust():
    scn = load_scenario("v10-a2").with_wind(10.0, 0.0)
    real = wind.realize(scn, WIND, run_seed=1)
    assert real.scale == 0.0 and real.amplitude == 0.0
    assert np.all(real.dv == 0.0)
    np.testing.assert_array_equal(real.T_d, np.full(scn.n_steps, WIND.k_T * 10.0 * 10.0))


def test_k_T_override_and_torque_sign():
    scn = load_scenario("v10-a2")
    a = wind.realize(scn, WIND, run_seed=2)
    b = wind.realize(scn, WIND, run_seed=2, k_T=30.0)
    np.testing.assert_array_equal(b.T_d, 30.0 * a.v_e * np.abs(a.v_e))
    # T_d = k_T v |v| (spec/model.md): a reversed wind gives a reversed torque.
    np.testing.assert_array_equal(wind.wind_torque([-3.0, 0.0, 2.0], 2.0), [-18.0, 0.0, 8.0])


def test_physical_k_T_matches_the_spec():
    # spec/model.md: k_T = 1/2 rho A D C_M ~ 32.7 N m s^2/m^2 with the shipped constants.
    assert load_model(calibration=False).wind.k_T_physical == pytest.approx(32.7, abs=0.05)


def test_expected_scaling_uses_the_monte_carlo_amplitude():
    # A 5 s horizon keeps the Monte Carlo cheap; the estimator is the same for 20 s.
    scn = dataclasses.replace(
        load_scenario("v15-a6"), horizon=5.0, window=(1.0, 5.0), gust_scaling="expected"
    )
    est = wind.expected_gust_amplitude(scn.mean_speed, WIND.L_u, WIND.kappa, scn.n_steps, scn.dt)
    wind.expected_gust_amplitude.cache_clear()
    again = wind.expected_gust_amplitude(scn.mean_speed, WIND.L_u, WIND.kappa, scn.n_steps, scn.dt)
    assert again == est  # deterministic: fixed Monte Carlo seed
    assert est.n_samples == wind.EXPECTED_AMPLITUDE_SAMPLES
    # An independent Monte Carlo (other seeds) agrees within 4 combined standard errors.
    filt = wind.davenport_filter(scn.mean_speed, WIND.L_u, WIND.kappa)
    rngs = [np.random.default_rng(np.random.SeedSequence([99, i])) for i in range(96)]
    amps = wind.gust_amplitude(wind.gust_batch(filt, scn.n_steps, scn.dt, rngs))
    se = math.hypot(est.std_error, np.std(amps, ddof=1) / math.sqrt(amps.size))
    assert abs(np.mean(amps) - est.mean) <= 4 * se
    real = wind.realize(scn, WIND, run_seed=0)
    assert real.scale == scn.gust_amplitude / est.mean
    batch = wind.realize_batch(scn, WIND, [0, 1])
    np.testing.assert_array_equal(batch[:, 0], real.T_d)


# --------------------------------------------------------------------- determinism


def test_batch_columns_equal_single_runs_bitwise():
    scn = load_scenario("v20-a10")
    seeds = [0, 7, 3]
    batch = wind.realize_batch(scn, WIND, seeds)
    assert batch.shape == (scn.n_steps, 3)
    for col, s in enumerate(seeds):
        np.testing.assert_array_equal(batch[:, col], wind.realize(scn, WIND, s).T_d)


def test_same_seed_same_numbers_other_seed_other_numbers():
    scn = load_scenario("v10-a6")
    a = wind.realize(scn, WIND, 5).dv
    b = wind.realize(scn, WIND, 5).dv
    c = wind.realize(scn, WIND, 6).dv
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)


_HASH_SNIPPET = (
    "import hashlib; from lct_opt.model import wind; from lct_opt.model.params import load_model; "
    "from lct_opt.model.scenario import load_scenario; "
    "r = wind.realize(load_scenario('v15-a6'), load_model().wind, 3); "
    "print(hashlib.sha256(r.T_d.tobytes() + r.dv.tobytes()).hexdigest())"
)


def test_same_seed_identical_across_processes():
    r = wind.realize(load_scenario("v15-a6"), WIND, 3)
    here = hashlib.sha256(r.T_d.tobytes() + r.dv.tobytes()).hexdigest()
    out = subprocess.run(
        [sys.executable, "-c", _HASH_SNIPPET], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == here


# ------------------------------------------------------------------- sample spectrum


def _sampled_psd(disc: wind.DiscreteGustFilter, f: np.ndarray) -> np.ndarray:
    """Exact one-sided PSD of the sampled process y_k = C x_k, x_{k+1} = Ad x_k + w_k:
    2 dt C (zI - Ad)^-1 Qd (z^-1 I - Ad^T)^-1 C^T at z = exp(j 2 pi f dt)."""
    n = disc.Ad.shape[0]
    z = np.exp(2j * np.pi * f * disc.dt)
    M = z[:, None, None] * np.eye(n) - disc.Ad
    g = np.linalg.solve(np.transpose(M, (0, 2, 1)), np.broadcast_to(disc.C.T, (f.size, n, 1)))
    g = g[:, :, 0]
    return 2 * disc.dt * np.real(np.einsum("fi,ij,fj->f", g, disc.Qd, g.conj()))


@pytest.mark.parametrize(
    ("vbar", "L_u", "dt", "n_runs", "n_steps", "band", "fit_bound"),
    [
        # The scenario grid (dt = 1 ms, L_u = 1200 m): band 3..50 Hz, x = 240..4000.
        (15.0, 1200.0, 1e-3, 32, 2**15, (3.0, 50.0), wind.FIT_ERROR_BOUND_DB),
        # Short L_u and a coarse step put the spectral peak (x = 1 at 0.3 Hz) in the band.
        (30.0, 100.0, 0.05, 16, 2**16, (0.1, 1.0), wind.FIT_ERROR_BOUND_WIDE_DB),
    ],
)
def test_sample_spectrum_matches_the_target(vbar, L_u, dt, n_runs, n_steps, band, fit_bound):
    """Welch spectra of independent runs (fixed seeds), averaged over 8 log bands.

    Statistics: in each band the per-run mean of Welch/target is averaged over the runs; its
    standard error SE is the spread over runs / sqrt(n_runs) (runs are independent). Allowed:
    5 SE, plus 1 % for the Hann-window bias (computed offline by convolving the exact PSD with
    the window kernel: 0.5 % at 3 Hz in case 1, < 0.05 % in case 2). Against the exact PSD of
    the sampled filter that is the whole tolerance; against Davenport add the fit bound and the
    aliasing of the sampled process (computed from the model, <= 0.13 dB here).
    """
    filt = wind.davenport_filter(vbar, L_u, KAPPA)
    disc = wind.discretize_filter(filt, dt)
    rngs = [np.random.default_rng(np.random.SeedSequence([2022, i])) for i in range(n_runs)]
    dv = wind.gust_batch(filt, n_steps, dt, rngs)
    f, S = scipy.signal.welch(dv, fs=1.0 / dt, nperseg=4096, axis=0)
    keep = (f >= band[0]) & (f <= band[1])
    f, S = f[keep], S[keep]
    exact, target = _sampled_psd(disc, f), filt.target_psd(f)
    alias_db = np.max(np.abs(10 * np.log10(exact / filt.psd(f))))
    assert alias_db <= 0.15
    edges = np.geomspace(band[0], band[1] * (1 + 1e-9), 9)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (f >= lo) & (f < hi)
        assert m.sum() >= 4
        for ref, extra_db in ((exact, 0.0), (target, fit_bound + alias_db)):
            ratio = (S[m] / ref[m, None]).mean(axis=0)  # one value per run
            mean, se = ratio.mean(), ratio.std(ddof=1) / math.sqrt(n_runs)
            tol_db = 10 * math.log10(1 + 5 * se / mean + 0.01) + extra_db
            assert abs(10 * math.log10(mean)) <= tol_db, (lo, hi, 10 * math.log10(mean), tol_db)


# ------------------------------------------------------------------ measured records


def _write(tmp_path, text, name="rec.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _speed_csv(t, v, header="t,v"):
    rows = "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, v, strict=True))
    return header + "\n" + rows


def test_speed_record_replay_is_linear_interpolation(tmp_path):
    # A linear wind v = 8 + 0.5 t is reproduced exactly by linear interpolation; without an
    # admittance its torque is k_T v^2 (with one, see tests/model/test_record.py).
    t = np.arange(0.0, 21.0, 0.1)
    p = _write(tmp_path, "# measured at the site\n" + _speed_csv(t, 8 + 0.5 * t, "time,wind_speed"))
    rec = wind.load_wind_record(p)
    assert rec.kind == "speed" and rec.time_column == "time" and rec.value_column == "wind_speed"
    grid = np.arange(20000) * 1e-3
    np.testing.assert_allclose(wind.resample_record(rec, grid), 8 + 0.5 * grid, rtol=1e-13)
    np.testing.assert_allclose(
        wind.record_torque(rec, grid, BARE_30), 30.0 * (8 + 0.5 * grid) ** 2, rtol=1e-12
    )


def test_torque_record_is_used_as_is(tmp_path):
    p = _write(tmp_path, " Time , T_d \n0,100\n10,200\n20,300\n")
    rec = wind.load_wind_record(p)
    assert rec.kind == "torque"
    grid = np.array([0.0, 5.0, 19.999])
    np.testing.assert_allclose(
        wind.record_torque(rec, grid, WIND), [100.0, 150.0, 299.99], rtol=1e-12
    )


@pytest.mark.parametrize(
    ("header", "kind", "t_first"),
    [
        ("t,v", "speed", 0.0),
        ("time,speed", "speed", 0.0),
        ("T_S,V_W", "speed", 0.0),
        ("v,t", "speed", 1.0),
        ("time_s,torque", "torque", 0.0),
        ("t,Td", "torque", 0.0),
        ("t,wind_torque", "torque", 0.0),
    ],
)
def test_accepted_header_spellings(tmp_path, header, kind, t_first):
    p = _write(tmp_path, header + "\n0,1\n1,2\n")
    rec = wind.load_wind_record(p)
    assert rec.kind == kind and rec.t[0] == t_first


def _raises(path, field, *fragments):
    def check(exc: ConfigError) -> None:
        msg = str(exc)
        assert exc.path == path and exc.field == field
        assert str(path) in msg and f"'{field}'" in msg
        for frag in fragments:
            assert frag in msg, msg

    return check


def test_record_too_short_names_file_and_lengths(tmp_path):
    t = np.arange(0.0, 5.01, 0.1)
    p = _write(tmp_path, _speed_csv(t, 10 + 0 * t))
    rec = wind.load_wind_record(p)
    with pytest.raises(ConfigError) as info:
        wind.resample_record(rec, np.arange(20000) * 1e-3)
    _raises(p, "t", "5 s long", "0..19.999 s", "never padded")(info.value)


def test_record_starting_late_is_too_short(tmp_path):
    p = _write(tmp_path, _speed_csv([1.0, 30.0], [10.0, 10.0]))
    with pytest.raises(ConfigError) as info:
        wind.record_torque(wind.load_wind_record(p), np.arange(20000) * 1e-3, WIND)
    _raises(p, "t", "t = 1..30 s")(info.value)


def test_record_gap_names_where(tmp_path):
    t = np.concatenate([np.arange(0.0, 5.0, 0.1), np.arange(8.0, 21.0, 0.1)])
    p = _write(tmp_path, _speed_csv(t, 10 + 0 * t))
    with pytest.raises(ConfigError) as info:
        wind.load_wind_record(p)
    # Row of t = 4.9 is data row 50, i.e. file line 51 (header on line 1).
    _raises(p, "t", "between t = 4.9 s (line 51) and t = 8 s (line 52)", "median step")(info.value)
    # A documented max_gap accepts it, and a tighter one rejects regular steps.
    assert wind.load_wind_record(p, max_gap=3.5).t.size == t.size
    with pytest.raises(ConfigError, match="max_gap option"):
        wind.load_wind_record(
            _write(tmp_path, _speed_csv([0.0, 1.0, 2.0], [1, 2, 3]), "b.csv"), max_gap=0.5
        )


@pytest.mark.parametrize(
    ("text", "field", "fragment"),
    [
        ("t,wind\n0,1\n1,2\n", "wind", "unknown column 'wind'"),
        ("time [s],v\n0,1\n1,2\n", "time [s]", "unknown column"),
        ("t\n0\n1\n", "v", "no wind-speed or torque column"),
        ("v\n0\n1\n", "t", "no time column"),
        ("v,T_d\n0,1\n1,2\n", "t", "no time column"),
        ("t,v,speed\n0,1,2\n1,2,3\n", "speed", "a second speed column after 'v'"),
        ("t,T_d,torque\n0,1,2\n1,2,3\n", "torque", "a second torque column after 'T_d'"),
        ("t,time_s,v\n0,1,2\n1,2,3\n", "time_s", "a second time column after 't'"),
        ("t,v,extra\n0,1,2\n1,2,3\n", "extra", "unknown column"),
    ],
)
def test_bad_header(tmp_path, text, field, fragment):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        wind.load_wind_record(p)
    _raises(p, field, fragment)(info.value)


@pytest.mark.parametrize(
    ("text", "field", "fragment"),
    [
        ("t,v\n0,1\n1,fast\n2,3\n", "v", "line 3: 'fast' is not a number"),
        ("t,v\n0,1\n1 s,2\n", "t", "line 3: '1 s' is not a number"),
        ("t,v\n0,1\n1,nan\n", "v", "line 3: 'nan' is not finite"),
        ("t,v\n0,1\n1,2,3\n", "v", "line 3 has 3 fields"),
    ],
)
def test_non_numeric_values_name_the_line(tmp_path, text, field, fragment):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        wind.load_wind_record(p)
    _raises(p, field, fragment)(info.value)


def test_non_monotonic_time_names_the_line(tmp_path):
    p = _write(tmp_path, "t,v\n0,1\n2,1\n1,1\n3,1\n")
    with pytest.raises(ConfigError) as info:
        wind.load_wind_record(p)
    _raises(p, "t", "does not increase at line 4")(info.value)


def test_missing_or_empty_record(tmp_path):
    missing = tmp_path / "nope.csv"
    with pytest.raises(ConfigError) as info:
        wind.load_wind_record(missing)
    _raises(missing, "<file>", "not found")(info.value)
    one = _write(tmp_path, "t,v\n0,1\n")
    with pytest.raises(ConfigError) as info:
        wind.load_wind_record(one)
    _raises(one, "t", "only 1 sample")(info.value)
