"""Calibration on expectations: the fitted level balances the two Table 5 targets.

With k_T alone free, the least squares on log(corrected stationary RMS / target) puts the two
log residuals equal and opposite (their sum is the only direction k_T moves: RMS is linear in
k_T for the linear loop); the corrected stationary RMS is the exact stationary RMS times the
simulated-over-stationary ratio the round measured. Reference values: Table 5 (seed §4.2 B).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lct_opt.model.paper import TABLE5_ARCSEC
from lct_opt.model.params import load_model
from lct_opt.tuning.calibrate import _stationary, calibrate


@pytest.fixture(scope="module")
def fitted():
    model = load_model(calibration=False)
    res = calibrate(model, rounds=1, fit_seeds=range(1000, 1008), report_seeds=range(2000, 2008))
    return model, res


def test_k_T_alone_balances_the_log_residuals(fitted):
    model, res = fitted
    from lct_opt.controllers.gains import GainSet

    m = model.replace(wind=model.wind.__class__(**{**model.wind.__dict__, "k_T_override": res.k_T}))
    gains = {n: GainSet(**g) for n, g in res.gains.items()}
    stat = _stationary(m, "hinf+lqrdob", gains, None)
    logs = np.log(np.array(res.correction) * stat / np.array(list(TABLE5_ARCSEC.values())))
    assert abs(logs.sum()) < 1e-6  # least-squares optimum in log k_T
    assert res.L_u == model.wind.L_u and res.admittance_area is None  # held by default
    for t, st in zip(res.targets, stat, strict=True):
        assert t.stationary == pytest.approx(st, rel=1e-12)
        assert t.p10 <= t.mean <= t.p90 and t.lo <= t.p10 and t.p90 <= t.hi


def test_the_file_round_trips_and_applies(fitted, tmp_path):
    model, res = fitted
    path = tmp_path / "cal.toml"
    res.file(model).write(path)
    m = load_model(calibration=path)
    assert m.wind.k_T == res.k_T and m.wind.L_u == res.L_u
    assert m.base_hash == model.base_hash and m.calibration_hash is not None
    assert math.isclose(res.k_T / res.k_T_physical, m.wind.k_T / m.wind.k_T_physical)


def test_overlapping_fit_and_report_seeds_are_refused():
    # The reported expectations must be held out from the fit's own seeds.
    with pytest.raises(ValueError, match="overlap at \\[1001\\]"):
        calibrate(load_model(calibration=False), fit_seeds=(1000, 1001), report_seeds=(1001,))
