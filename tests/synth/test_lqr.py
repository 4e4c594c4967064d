"""LQR as an SDP (LQR-DOB, seed Eq. 31) against SciPy, and ill-posed H-inf problems.

Mirrors lct_opt/synth/lqr_sdp.py (lqr_lmi) and the error paths of lct_opt/synth/{weights,plant,
riccati,lmi,lmi_df}.py. Every reference value says where it comes from; nothing depends on timing.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from lct_opt.io.errors import SynthesisError
from lct_opt.model.params import load_model
from lct_opt.model.plant import actuator_matrices_symbolic
from lct_opt.synth import (
    GeneralizedPlant,
    HinfWeights,
    LmiOptions,
    PlantOptions,
    RiccatiOptions,
    WeightSpec,
    are_residual,
    build_generalized_plant,
    lqr_lmi,
    solve_lmi,
    solve_riccati,
)
from lct_opt.synth._deadline import run_with_deadline

Q_TRACK = 15.0  # seed §4.2: Q = 15 for every case
R_REPRESENTATIVE = 1e-2  # the paper's R is in its missing Table 3; 1e-2 is our default
R_VALUES = (1e-3, R_REPRESENTATIVE, 1.0)


def actuator() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A_g, B_g, C_g of seed Eq. 25-26 for the shipped model (x_g = [I, omega_m, theta_m])."""
    Ag, Bg, Cg = (
        np.array(ca.DM(M), dtype=float)
        for M in actuator_matrices_symbolic(load_model().plant.as_dict())
    )
    return Ag, Bg.reshape(3, 1), Cg.reshape(1, 3)


@pytest.mark.parametrize("R", R_VALUES)
def test_lqr_gain_matches_scipy(R: float) -> None:
    # Reference: scipy.linalg.solve_continuous_are (Schur method) for seed Eq. 31,
    # A_g^T P + P A_g - P B_g R^-1 B_g^T P + C_g^T Q C_g = 0, K1 = R^-1 B_g^T P.
    Ag, Bg, Cg = actuator()
    Q = Q_TRACK * Cg.T @ Cg
    ref_P = scipy.linalg.solve_continuous_are(Ag, Bg, Q, np.array([[R]]))
    ref_K = Bg.T @ ref_P / R
    res = lqr_lmi(Ag, Bg, Q, R)
    assert np.linalg.norm(res.K - ref_K) / np.linalg.norm(ref_K) <= 1e-6
    assert np.linalg.norm(res.P - ref_P) / np.linalg.norm(ref_P) <= 1e-6


@pytest.mark.parametrize("R", R_VALUES)
def test_lqr_are_residual_small(R: float) -> None:
    # Residual: ||A^T P + P A - P B R^-1 B^T P + Q||_F / ||Q||_F (Frobenius, relative to Q),
    # tolerance 1e-7; the SciPy solution itself gives about 1e-10 here.
    Ag, Bg, Cg = actuator()
    Q = Q_TRACK * Cg.T @ Cg
    res = lqr_lmi(Ag, Bg, Q, R)
    assert res.are_residual <= 1e-7
    assert res.are_residual == pytest.approx(are_residual(Ag, Bg, Q, np.array([[R]]), res.P))
    assert np.all(np.linalg.eigvals(Ag - Bg @ res.K).real < 0)


@pytest.mark.parametrize("R", (2.0e4, 1.0e5, 1.0e8, 1.0e12))  # tuning/dob_cpc.toml's R range
@pytest.mark.parametrize("Q", (1.0, Q_TRACK, 100.0))
def test_lqr_dob_riccati_matches_scipy(Q: float, R: float) -> None:
    # Reference: scipy.linalg.solve_continuous_are on the same actuator model. The LQR-DOB
    # gains use SLICOT's SB02MD. Measured on this grid: its residual <= 3.6e-11, and the two
    # solutions differ by <= 7.7e-9 relative, at Q = 100, R = 1e12, where SciPy's own
    # residual is 8.2e-9 (the ARE is ill-conditioned there: round-off, not another solution).
    from lct_opt.controllers.lqr_dob import care_residual, solve_care

    Ag, Bg, Cg = actuator()
    Qm = Q * Cg.T @ Cg
    ref = scipy.linalg.solve_continuous_are(Ag, Bg, Qm, np.array([[R]]))
    P = solve_care(Ag, Bg, Qm, R)
    assert care_residual(Ag, Bg, Qm, R, P) <= 1e-9
    assert np.linalg.norm(P - ref) / np.linalg.norm(ref) <= 1e-7
    assert np.all(np.linalg.eigvals(Ag - Bg @ (Bg.T @ P) / R).real < 0)


def test_lqr_dob_riccati_falls_back_to_scipy(monkeypatch) -> None:
    # With no residual accepted, the SLICOT solution is refused and SciPy's is returned.
    from lct_opt.controllers import lqr_dob

    monkeypatch.setattr(lqr_dob, "CARE_RESIDUAL_MAX", -1.0)
    Ag, Bg, Cg = actuator()
    Qm = Q_TRACK * Cg.T @ Cg
    ref = scipy.linalg.solve_continuous_are(Ag, Bg, Qm, np.array([[1e5]]))
    assert np.array_equal(lqr_dob.solve_care(Ag, Bg, Qm, 1e5), ref)


def test_lqr_rejects_indefinite_R() -> None:
    Ag, Bg, Cg = actuator()
    with pytest.raises(SynthesisError, match="R must be positive definite"):
        lqr_lmi(Ag, Bg, Cg.T @ Cg, -1.0)


# ----------------------------------------------------------------------------- ill-posed H-inf

ROUTES = {
    "riccati": lambda gp: solve_riccati(gp, RiccatiOptions(time_limit_s=60.0)),
    "lmi": lambda gp: solve_lmi(gp, LmiOptions(time_limit_s=60.0)),
}


@pytest.mark.parametrize("route", list(ROUTES))
def test_improper_W3_is_rejected(route: str) -> None:
    w = HinfWeights.paper().replace(W3=WeightSpec(0.1, float("inf"), 6.0, "test: improper"))
    assert not w.W3.is_proper  # representable as a spec ...
    with pytest.raises(SynthesisError, match="W3 is improper"):  # ... but not synthesizable
        ROUTES[route](build_generalized_plant(w))


@pytest.mark.parametrize("route", list(ROUTES))
def test_zero_W2_violates_D12_rank(route: str) -> None:
    w = HinfWeights.paper().replace(W2=WeightSpec.constant(0.0, "test"))
    with pytest.raises(SynthesisError, match=r"\(A2\).*D12"):
        ROUTES[route](build_generalized_plant(w))


def test_unshifted_integrator_violates_jw_axis_condition() -> None:
    # The Riccati route needs (A4); the LMI route keeps the free integrator (test_hinf.py).
    gp = build_generalized_plant(HinfWeights.paper(), PlantOptions(integrator_shift=0.0))
    with pytest.raises(SynthesisError, match=r"j-omega-axis rank condition \(A4\)"):
        ROUTES["riccati"](gp)


def _scalar_dgkf() -> GeneralizedPlant:
    """x' = x + w1 + u, z = [x; u], y = x + w2; gamma_opt = 1 + sqrt(3) (see test_synth_hinf)."""
    A = np.array([[1.0]])
    B = np.array([[1.0, 0.0, 1.0]])
    C = np.array([[1.0], [0.0], [1.0]])
    D = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    return GeneralizedPlant(A, B, C, D, nw=2, nz=2, nu=1, ny=1, state_scales=np.ones(1))


@pytest.mark.parametrize(
    ("route", "options"),
    [
        ("riccati", RiccatiOptions(gamma_start=2.0, gamma_max=2.0)),
        ("lmi", LmiOptions(gamma_max=2.0)),
    ],
)
def test_unreachable_level_is_reported(route: str, options) -> None:
    # No stabilizing controller reaches gamma = 2 < 1 + sqrt(3) (closed form, test_synth_hinf).
    solve = solve_riccati if route == "riccati" else solve_lmi
    with pytest.raises(SynthesisError, match="no .*controller|infeasible"):
        solve(_scalar_dgkf(), options)


def _sleep_forever(conn, payload) -> None:
    time.sleep(3600)


def test_time_limit_stops_the_child() -> None:
    # The deadline machinery the Riccati route uses: a child that never answers is killed.
    with pytest.raises(SynthesisError, match="time limit"):
        run_with_deadline(_sleep_forever, {}, time_limit_s=0.5, what="test child")
