"""Tests of lct_opt.model.plant: the open-loop modes, steady states and the symbolic CasADi plant.

Every reference value names its source: the seed paper (seed Eq. N), the model spec
(/work/shared/spec/model.md, "spec"), or a hand formula derived in a comment.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import scipy.signal

from lct_opt.model.params import PlantParams, load_model
from lct_opt.model.plant import PlantModel, build_plant, symbolic_plant


@pytest.fixture(scope="module")
def params() -> PlantParams:
    return load_model().plant


@pytest.fixture(scope="module")
def plant(params: PlantParams) -> PlantModel:
    return build_plant(params)


def _closest_mode(plant: PlantModel, freq_hz: float, damping: float):
    """The complex mode nearest (freq_hz, damping), by relative distance in both."""
    complex_modes = [m for m in plant.modes() if abs(m.pole.imag) > 1e-9]
    return min(
        complex_modes,
        key=lambda m: abs(m.freq_hz / freq_hz - 1) + abs(m.damping / damping - 1),
    )


def test_pole_count_and_kinds(plant: PlantModel) -> None:
    # spec: a free integrator, two real poles and two complex pairs (7 states).
    poles = np.linalg.eigvals(plant.A)
    assert poles.size == 7
    n_zero = int(np.sum(np.abs(poles) < 1e-6))
    n_real = int(np.sum((np.abs(poles.imag) < 1e-9) & (np.abs(poles) >= 1e-6)))
    n_complex = int(np.sum(np.abs(poles.imag) >= 1e-9))
    assert (n_zero, n_real, n_complex) == (1, 2, 4)


def test_reflector_mode(plant: PlantModel, params: PlantParams) -> None:
    # seed Eq. 6-8 and spec: the reflector mode is at 13.004 Hz with zeta 0.010. The mode is
    # driven by the rigid body and does not react on it, so the plant keeps it exactly.
    mode = _closest_mode(plant, 13.004, 0.010)
    assert mode.freq_hz == pytest.approx(13.004, rel=1e-3)
    assert mode.damping == pytest.approx(0.010, rel=1e-3)
    # seed Eq. 7-8: omega2 = 2 pi f2 = 81.7065 rad/s and K2 = J_A omega2^2 = 1.0719e9 N m/rad.
    assert params.omega2 == pytest.approx(81.7065, rel=1e-6)
    assert params.K2 == pytest.approx(1.0719e9, rel=1e-4)
    # seed Eq. 6: D2 = 2 zeta2 sqrt(K2 J_A) = 2.624e5 N m s/rad.
    assert params.D2 == pytest.approx(2.624e5, rel=1e-3)


def test_drive_train_mode(plant: PlantModel, params: PlantParams) -> None:
    # spec: "the drive-train mode at about 13.43 Hz (zeta about 0.067)". The model gives
    # 13.4266 Hz and 0.06717; the spec quotes them to 4 and 2 significant digits, so the
    # tolerances are 0.1 % on the frequency and 1 % on the damping.
    mode = _closest_mode(plant, 13.43, 0.067)
    assert mode.freq_hz == pytest.approx(13.43, rel=1e-3)
    assert mode.damping == pytest.approx(0.067, rel=1e-2)
    # Hand formula: two inertias J_A and N^2 J_m on the reducer spring K_RDC resonate at
    # sqrt(K_RDC (1/J_A + 1/(N^2 J_m)))/2pi = 13.41 Hz; the motor's electrical coupling moves
    # it by about 0.1 %, so this check is to 0.5 %.
    two_inertia = math.sqrt(params.K_RDC * (1 / params.J_A + 1 / (params.N**2 * params.J_m))) / (
        2 * math.pi
    )
    assert mode.freq_hz == pytest.approx(two_inertia, rel=5e-3)


def test_real_poles(plant: PlantModel) -> None:
    # spec: "real poles near -15 and -385 rad/s". The model gives -15.168 and -384.748; the
    # tolerances (2 % and 0.2 %) cover the spec's rounding to 2 and 3 significant digits.
    poles = np.linalg.eigvals(plant.A)
    real = np.sort(poles[(np.abs(poles.imag) < 1e-9) & (np.abs(poles) > 1e-6)].real)
    assert real.size == 2
    assert real[1] == pytest.approx(-15.0, rel=2e-2)
    assert real[0] == pytest.approx(-385.0, rel=2e-3)


def test_free_integrator_is_rigid_rotation(plant: PlantModel, params: PlantParams) -> None:
    # Hand derivation: a rigid rotation of the whole axis (theta_m = N theta, theta_1 =
    # theta_2 = theta, no current, no rates) stretches no spring, so A v = 0 exactly.
    v = np.array([0.0, 0.0, params.N, 1.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(plant.A @ v, 0.0, atol=1e-6)
    poles = np.linalg.eigvals(plant.A)
    assert np.min(np.abs(poles)) < 1e-9
    assert np.linalg.matrix_rank(plant.A) == 6


@pytest.mark.parametrize("T", [5000.0, -2500.0])
def test_steady_current_under_constant_torque(
    plant: PlantModel, params: PlantParams, T: float
) -> None:
    # Equilibrium held against a constant torque T: all derivatives zero, the angle pinned
    # (theta_1 = 0 removes the free integrator). Unknowns: the 7 states and u_c.
    M = np.zeros((8, 8))
    M[:7, :7] = plant.A
    M[:7, 7] = plant.B[:, 0]
    M[7, 3] = 1.0
    rhs = np.concatenate([-plant.Bd[:, 0] * T, [0.0]])
    sol = np.linalg.solve(M, rhs)
    current, u_c = sol[0], sol[7]
    # Hand formula: at rest the antenna row gives T_s = -T; the motor row gives
    # K_DCM I = T_s / N, so I = -T / (N K_DCM).
    I_hand = -T / (params.N * params.K_DCM)
    assert current == pytest.approx(I_hand, rel=1e-9)
    assert plant.steady_current_per_torque() * T == pytest.approx(I_hand, rel=1e-12)
    # Hand formula: with omega_m = 0 the armature row is R_a I = K_amp u_c.
    assert u_c == pytest.approx(params.R_a * I_hand / params.K_amp, rel=1e-9)
    assert plant.steady_voltage_per_torque() * T == pytest.approx(u_c, rel=1e-9)


def test_discretize_matches_scipy(plant: PlantModel) -> None:
    # Independent route: scipy.signal.cont2discrete with method "zoh".
    dt = 1e-3
    Ad, Bu, Bw = plant.discretize(dt)
    ref = scipy.signal.cont2discrete(
        (plant.A, np.hstack([plant.B, plant.Bd]), plant.C, np.zeros((1, 2))), dt, method="zoh"
    )
    np.testing.assert_allclose(Ad, ref[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bu, ref[1][:, :1], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(Bw, ref[1][:, 1:], rtol=1e-12, atol=1e-22)


def test_symbolic_plant_equals_numeric(plant: PlantModel, params: PlantParams) -> None:
    names = ("J_A", "K_RDC", "N")
    p_sym, (f, A, B, Bd, C) = symbolic_plant(params, names)
    values = np.array([getattr(params, n) for n in names])
    mats = ca.Function("mats", [p_sym], [A, B, Bd, C])(values)
    for got, want in zip(mats, (plant.A, plant.B, plant.Bd, plant.C), strict=True):
        np.testing.assert_allclose(np.array(got), want, rtol=1e-14, atol=0.0)
    rng = np.random.default_rng(3)
    x = rng.standard_normal(7) * np.array([10, 50, 100, 1e-2, 1e-2, 1e-2, 1e-2])
    u, d = 3.0, 4000.0
    xdot = np.array(f(x, u, d, values)).ravel()
    want = plant.A @ x + plant.B[:, 0] * u + plant.Bd[:, 0] * d
    np.testing.assert_allclose(xdot, want, rtol=1e-12, atol=1e-9 * np.max(np.abs(want)))


def test_symbolic_plant_jacobian(params: PlantParams) -> None:
    p_sym, (f, *_) = symbolic_plant(params, ("J_A",))
    x_sym = ca.SX.sym("x", 7)
    jac = ca.Function(
        "dxdot_dJ_A", [x_sym, p_sym], [ca.jacobian(f(x_sym, 2.0, 3000.0, p_sym), p_sym)]
    )
    rng = np.random.default_rng(11)
    x = rng.standard_normal(7) * np.array([10, 50, 100, 1e-2, 1e-2, 1e-2, 1e-2])
    J_A = params.J_A
    got = np.array(jac(x, J_A)).ravel()

    # Central finite difference of the numeric plant, relative step 1e-5 (truncation error
    # about 1e-10 relative).
    def xdot(j: float) -> np.ndarray:
        pl = build_plant(params.replace(J_A=j))
        return pl.A @ x + pl.B[:, 0] * 2.0 + pl.Bd[:, 0] * 3000.0

    h = 1e-5 * J_A
    fd = (xdot(J_A + h) - xdot(J_A - h)) / (2 * h)
    np.testing.assert_allclose(got, fd, rtol=1e-6, atol=1e-9 * np.max(np.abs(fd)))
    # Hand formula: only the antenna row depends on J_A,
    # d(omega_1 dot)/dJ_A = -(T_s - D1 omega_1 + T_d) / J_A^2.
    T_s = params.K_RDC * (x[2] / params.N - x[3])
    hand = -(T_s - params.D1 * x[4] + 3000.0) / J_A**2
    assert got[4] == pytest.approx(hand, rel=1e-12)
    assert np.count_nonzero(got) == 1


def test_symbolic_plant_rejects_unknown_parameter(params: PlantParams) -> None:
    with pytest.raises(KeyError, match="unknown plant parameter"):
        symbolic_plant(params, ("J_B",))
