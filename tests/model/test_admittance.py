"""The aerodynamic admittance: its rational fit, the filter, and the torque spectrum it gives.

References: Davenport's square-plate admittance chi^2(f) = 1/(1 + (2 f sqrt(A)/vbar)^(4/3))^2
(Davenport 1961, Proc. ICE 19; Simiu & Scanlan); the linearised torque T = 2 k_T vbar dv_e has
the one-sided PSD (2 k_T vbar s)^2 chi^2(f) S_v(f) for the Davenport S_v, with s the gust scale.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.signal

from lct_opt.model import wind
from lct_opt.model.params import load_model
from lct_opt.model.wind.admittance import (
    ADMITTANCE_ERROR_BOUND_DB,
    ADMITTANCE_FIT,
    ADMITTANCE_FIT_RANGE,
    refit_admittance,
)
from lct_opt.model.wind.spectrum import FIT_ERROR_BOUND_DB

WIND = load_model().wind
AREA = math.pi * 5.2**2  # spec/model.md: the dish aperture pi (5.2 m)^2 = 84.95 m^2


def test_the_shipped_model_applies_davenports_admittance_over_the_dish():
    assert WIND.admittance == "davenport"
    assert WIND.admittance_area == pytest.approx(AREA, rel=1e-12)


def test_admittance_values_quoted_in_the_issue():
    # 0.75 at 0.2 Hz and 5.9e-4 at 13 Hz for 15 m/s (hand evaluation of the formula).
    chi2 = wind.davenport_admittance(np.array([0.2, 13.0]), 15.0, AREA)
    assert chi2[0] == pytest.approx(0.751, abs=5e-4)
    assert chi2[1] == pytest.approx(5.88e-4, rel=2e-3)


def test_stored_fit_error_in_db():
    x = np.geomspace(*ADMITTANCE_FIT_RANGE, 20001)
    err = ADMITTANCE_FIT.error_db(x)
    assert np.max(np.abs(err)) <= ADMITTANCE_ERROR_BOUND_DB
    assert np.sqrt(np.mean(err**2)) <= 0.04  # measured 0.031 dB
    # The stored constants are what the fit gives (deterministic starts).
    again = refit_admittance()
    np.testing.assert_allclose(again.poles, ADMITTANCE_FIT.poles, rtol=1e-9)
    np.testing.assert_allclose(again.zeros, ADMITTANCE_FIT.zeros, rtol=1e-9)


@pytest.mark.parametrize("vbar", [5.0, 10.0, 15.0, 20.0, 30.0])
def test_filter_response_matches_the_formula_in_the_physical_band(vbar):
    adm = wind.admittance_filter("davenport", vbar, AREA)
    f = np.geomspace(1e-3, 50.0, 801)
    got = np.abs(adm.transfer(f)) ** 2
    want = wind.davenport_admittance(f, vbar, AREA)
    assert np.max(np.abs(10 * np.log10(got / want))) <= ADMITTANCE_ERROR_BOUND_DB
    # Unit DC gain: the mean torque k_T vbar^2 is untouched.
    assert float(-(adm.C @ np.linalg.solve(adm.A, adm.B))[0, 0]) == pytest.approx(1.0, rel=1e-12)


def test_a_rational_admittance_and_none():
    adm = wind.admittance_filter("rational", 15.0, AREA, poles_hz=(1.0, 10.0), zeros_hz=(5.0,))
    f = np.array([0.0, 1.0, 3.0])
    H = adm.transfer(f)
    want = (1 + 1j * f / 5.0) / ((1 + 1j * f / 1.0) * (1 + 1j * f / 10.0))
    np.testing.assert_allclose(H, want, rtol=1e-12)
    assert wind.admittance_filter("none", 15.0, AREA) is None
    bare = wind.gust_filter(15.0, dataclasses.replace(WIND, admittance="none"))
    assert bare.order == bare.davenport.order and np.array_equal(bare.C, bare.C_e)


def _welch_torque(vbar: float, dt: float, n_steps: int, runs: int, nperseg: int):
    """Welch PSD of the linearised torque 2 k_T vbar dv_e over ``runs`` stationary runs."""
    filt = wind.gust_filter(vbar, WIND)
    rngs = [np.random.default_rng(np.random.SeedSequence([7, r])) for r in range(runs)]
    _, dv_e = wind.wind_batch(filt, n_steps, dt, rngs)
    T = 2.0 * WIND.k_T * vbar * dv_e
    f, P = scipy.signal.welch(T, fs=1.0 / dt, nperseg=nperseg, axis=0)
    return f, P.mean(axis=1), runs * (2 * n_steps // nperseg - 1)


@pytest.mark.parametrize(
    "dt, n_steps, nperseg, band",
    [(0.05, 80_000, 16384, (0.01, 1.0)), (1e-3, 40_000, 8192, (1.0, 50.0))],
)
def test_torque_spectrum_matches_the_analytic_spectrum(dt, n_steps, nperseg, band):
    # Unscaled filter (s = 1): the analytic one-sided PSD is (2 k_T vbar)^2 chi^2 S_v. In
    # log-spaced bands the averaged Welch estimate must agree within the two fits' dB errors
    # plus 4 standard errors of the band average (each Welch bin is chi-square with about
    # 2 K degrees of freedom for K averaged half-overlapping segments).
    vbar = 15.0
    f, P, n_seg = _welch_torque(vbar, dt, n_steps, runs=16, nperseg=nperseg)
    want = (
        (2.0 * WIND.k_T * vbar) ** 2
        * wind.davenport_admittance(f, vbar, AREA)
        * (wind.davenport_psd(np.maximum(f, 1e-12), vbar, WIND.L_u, WIND.kappa))
    )
    edges = np.geomspace(*band, 9)
    fit_db = FIT_ERROR_BOUND_DB + ADMITTANCE_ERROR_BOUND_DB
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (f >= lo) & (f < hi)
        assert sel.sum() >= 3
        ratio = P[sel].mean() / want[sel].mean()
        stat = 4.0 / math.sqrt(n_seg * sel.sum() / 1.5)  # overlap halves the independence
        lo_ok, hi_ok = 10 ** (-fit_db / 10) - stat, 10 ** (fit_db / 10) + stat
        assert lo_ok <= ratio <= hi_ok, (lo, hi, ratio, lo_ok, hi_ok)
