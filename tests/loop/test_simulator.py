"""The compiled simulator against the NumPy reference and hand truth.

The reference (tests/reference.py) reimplements the loops from their equations in plain NumPy.
Every other reference value names its source: the seed paper (seed Eq. N), the model spec
(/work/shared/spec/model.md, "spec"), or a hand formula derived in a comment. No test is
timing-based.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import reference as ref

from lct_opt.controllers import lqr_dob_gains
from lct_opt.controllers.gains import GainSet
from lct_opt.loop.inputs import DiscreteController, loop_inputs
from lct_opt.loop.simulator import SimOptions, Simulator
from lct_opt.loop.structure import YI, LoopStructure
from lct_opt.model.params import ModelData, load_model
from lct_opt.model.plant import RAD2ARCSEC, build_plant

DT = 1e-3
"""Simulation step, s (spec: 1 ms)."""
N_STEPS = 20000
"""20 s horizon (spec)."""
STEP_DEG = 10.0
"""Reference step, deg (seed §1)."""
R_RAD = math.radians(STEP_DEG)
WINDOW = (10.0, 20.0)
"""Scoring window, s (seed §4.2)."""


def ref_gains(gains: GainSet, model: ModelData) -> ref.RefGains:
    """The reference's gain type from a GainSet (K_p from the model file when unset)."""
    names = [f for f in ref.RefGains.__dataclass_fields__ if f != "K_p"]
    K_p = model.K_p if gains.K_p is None else gains.K_p
    return ref.RefGains(K_p=K_p, **{n: getattr(gains, n) for n in names})


@pytest.fixture(scope="module")
def model() -> ModelData:
    return load_model()


@pytest.fixture(scope="module")
def wind() -> np.ndarray:
    """Deterministic 20 s torque: mean, sines and a seeded random walk, about -6.7..2.1 kN m."""
    return ref.disturbance(N_STEPS, DT, seed=7, scale=3000.0)


@pytest.fixture(scope="module")
def sim_p() -> Simulator:
    return Simulator(LoopStructure.for_controller("p"), DT, N_STEPS)


@pytest.fixture(scope="module")
def sim_plqr() -> Simulator:
    return Simulator(LoopStructure.for_controller("p+lqrdob"), DT, N_STEPS)


def p_inputs(model: ModelData, gains: GainSet | None = None, step_deg: float = STEP_DEG):
    return loop_inputs(LoopStructure.for_controller("p"), model, gains or GainSet(), DT, step_deg)


# ------------------------------------------------------------------ against the reference


def test_p_loop_equals_reference(sim_p: Simulator, model: ModelData, wind: np.ndarray) -> None:
    assert sim_p.compiled
    Y = sim_p.raw(p_inputs(model), wind)
    theta_fast = ref.simulate_p(
        ref.DiscretePlant.from_params(model.plant, DT), model.K_p, R_RAD, wind
    )
    trace = ref.simulate_loop("p", model.plant, ref_gains(GainSet(), model), DT, R_RAD, wind)
    assert np.max(np.abs(Y[YI["theta_A"]] - theta_fast)) <= 1e-9
    assert np.max(np.abs(Y[YI["theta_A"]] - trace.theta_A)) <= 1e-9
    np.testing.assert_allclose(Y[YI["u_c"]], trace.u_c, rtol=0, atol=1e-7)
    np.testing.assert_array_equal(Y[YI["sat"]], trace.sat)
    # The run is nontrivial: it saturates, then tracks under a torque of a few kN m.
    assert trace.sat[0] == 1.0 and trace.sat[-1] == 0.0
    assert np.ptp(wind) > 5000.0


def test_p_lqrdob_loop_equals_reference(
    sim_plqr: Simulator, model: ModelData, wind: np.ndarray
) -> None:
    gains = GainSet()
    structure = LoopStructure.for_controller("p+lqrdob")
    Y = sim_plqr.raw(loop_inputs(structure, model, gains, DT, STEP_DEG), wind)
    trace = ref.simulate_loop("p+lqrdob", model.plant, ref_gains(gains, model), DT, R_RAD, wind)
    assert np.max(np.abs(Y[YI["theta_A"]] - trace.theta_A)) <= 1e-9
    np.testing.assert_array_equal(Y[YI["fine"]], trace.fine)
    assert trace.fine[0] == 0.0 and trace.fine[-1] == 1.0  # the CSP switched during the run
    scale = np.max(np.abs(trace.d_hat))
    np.testing.assert_allclose(Y[YI["d_hat"]], trace.d_hat, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(Y[YI["T_do"]], trace.T_do, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(Y[YI["u_d"]], trace.u_d, rtol=0, atol=1e-9)
    np.testing.assert_allclose(Y[YI["u_c"]], trace.u_c, rtol=0, atol=1e-7)


def test_reference_lqr_dob_gains_equal_library(model: ModelData) -> None:
    # The reference solves seed Eq. 31 on its own; both must give the same gains.
    for ff in ("dc", "costate"):
        lib = lqr_dob_gains(model.plant, 15.0, 1e5, DT, ff)
        mine = ref.LqrDob.design(model.plant, 15.0, 1e5, DT, ff)
        np.testing.assert_allclose(lib.K1.ravel(), mine.K1, rtol=1e-9)
        assert lib.K_r == pytest.approx(mine.K_r, rel=1e-9)
        np.testing.assert_allclose(lib.Agd, mine.Agd, rtol=1e-12, atol=1e-15)


def _pi_feedback() -> DiscreteController:
    """A stand-in for an H-inf controller: PI with a 5 ms roll-off, e in deg to u in V.

    C(s) = K (1 + 1/(T_i s)) / (tau s + 1) with K = 50 V/deg, T_i = 1 s, tau = 5 ms, in the
    states (integral of e, filter output).
    """
    K, T_i, tau = 50.0, 1.0, 0.005
    A = np.array([[0.0, 0.0], [K / (T_i * tau), -1.0 / tau]])
    B = np.array([[1.0], [K / tau]])
    C = np.array([[0.0, 1.0]])
    return DiscreteController.from_continuous(A, B, C, np.zeros((1, 1)), DT, method="zoh")


@pytest.mark.parametrize("controller", ["hinf", "hinf+lqrdob"])
@pytest.mark.parametrize(
    "gains",
    [
        GainSet(),
        GainSet(bumpless=True, hysteresis=0.05),
        GainSet(bumpless=True, delta_h=0.3, k_b=0.9, k_f=0.5, feedforward_gain="costate"),
    ],
    ids=["paper", "bumpless-hyst", "costate"],
)
def test_state_space_loops_equal_reference(
    controller: str, gains: GainSet, model: ModelData, wind: np.ndarray
) -> None:
    # Interpreted simulator (no compile) over 3 s with a 1 deg step, so the CSP switches.
    n, step_deg = 3000, 1.0
    fb = _pi_feedback()
    structure = LoopStructure.for_controller(controller, nk=fb.order)
    sim = Simulator(structure, DT, n, SimOptions(compile=False))
    Y = sim.raw(loop_inputs(structure, model, gains, DT, step_deg, feedback=fb), wind[:n])
    ss = ref.StateSpaceFeedback(fb.A, fb.B[:, 0], fb.C[0], float(fb.D[0, 0]))
    trace = ref.simulate_loop(
        controller,
        model.plant,
        ref_gains(gains, model),
        DT,
        math.radians(step_deg),
        wind[:n],
        feedback=ss,
    )
    assert np.max(np.abs(Y[YI["theta_A"]] - trace.theta_A)) <= 1e-9
    np.testing.assert_array_equal(Y[YI["fine"]], trace.fine)
    assert trace.fine[0] == 0.0 and trace.fine[-1] == 1.0
    np.testing.assert_allclose(Y[YI["u_b"]], trace.u_b, rtol=0, atol=1e-7)


@pytest.mark.parametrize("controller", ["p", "p+lqrdob"])
def test_interpreted_equals_compiled(controller: str, model: ModelData, wind: np.ndarray) -> None:
    n = 2000  # 2 s keeps the interpreted run quick
    structure = LoopStructure.for_controller(controller)
    inputs = loop_inputs(structure, model, GainSet(), DT, STEP_DEG)
    compiled = Simulator(structure, DT, n)
    interpreted = Simulator(structure, DT, n, SimOptions(compile=False))
    assert compiled.compiled and not interpreted.compiled
    Yc = compiled.raw(inputs, wind[:n])
    Yi = interpreted.raw(inputs, wind[:n])
    assert np.max(np.abs(Yc[YI["theta_A"]] - Yi[YI["theta_A"]])) <= 1e-12
    np.testing.assert_allclose(Yc, Yi, rtol=1e-12, atol=1e-9)


# ------------------------------------------------------------------ divergence


def _assert_diverged(res) -> None:
    score = res.scores[0]
    assert score.diverged
    assert score.t_diverged is not None
    assert math.isnan(score.rms_arcsec) and math.isnan(score.mean_arcsec)
    assert math.isnan(score.max_abs_arcsec)
    assert res.summary()["rms_arcsec"] is None
    assert res.linear_spectral_radius >= 1.0


def test_diverging_p_run_is_reported(sim_p: Simulator, model: ModelData, wind: np.ndarray) -> None:
    # K_p = 2000 V/deg is 40 times the default, far above the gain margin of about 7.7
    # (spec): the saturated loop limit-cycles instead of growing, so only the stability check
    # can flag it.
    res = sim_p.run(p_inputs(model, GainSet(K_p=2000.0)), wind, WINDOW)
    _assert_diverged(res)


def test_diverging_p_lqrdob_run_is_reported(
    sim_plqr: Simulator, model: ModelData, wind: np.ndarray
) -> None:
    structure = LoopStructure.for_controller("p+lqrdob")
    inputs = loop_inputs(structure, model, GainSet(k_b=50.0), DT, STEP_DEG)
    res = sim_plqr.run(inputs, wind, WINDOW)
    _assert_diverged(res)
    assert res.scores[0].t_diverged >= res.scores[0].t_switch


def test_batch_scores_each_run_with_its_own_stability(
    sim_p: Simulator, model: ModelData, wind: np.ndarray
) -> None:
    # A batch with per-run inputs: the unstable run is diverged wherever it sits in the batch,
    # and the stable one is not.
    good, bad = p_inputs(model), p_inputs(model, GainSet(K_p=2000.0))
    both = np.vstack([wind, wind])
    for order in ([good, bad], [bad, good]):
        res = sim_p.run(order, both, WINDOW)
        for inp, score in zip(order, res.scores, strict=True):
            assert score.diverged == (inp is bad)
            assert math.isnan(score.rms_arcsec) == (inp is bad)


# ------------------------------------------------------------------ analytic truth


def test_p_loop_linear_stability_and_gain_margin(sim_p: Simulator, model: ModelData) -> None:
    dplant = ref.DiscretePlant.from_params(model.plant, DT)
    rho = np.max(np.abs(np.linalg.eigvals(ref.p_closed_loop_matrix(dplant, model.K_p))))
    assert rho < 1.0
    res = sim_p.run(p_inputs(model), np.zeros(N_STEPS), WINDOW)
    assert res.linear_spectral_radius == pytest.approx(rho, abs=1e-12)

    # Continuous loop K_p (180/pi) P(s), P from u_c (V) to theta_A (rad).
    plant = build_plant(model.plant)
    P = plant.ss[0, 0]
    gm = control.stability_margins(model.K_p * ref.RAD2DEG * P)[0]
    # spec: "K_p = 50 V/deg: gain margin about 7.7" (the plant gives 7.684); a gain margin
    # scales as 1/K_p, so the shipped K_p has 7.684 * 50 / K_p, to 1 %.
    assert gm == pytest.approx(7.684 * 50.0 / model.K_p, rel=1e-2)

    def max_real_pole(K_p: float) -> float:
        Acl = plant.A - K_p * ref.RAD2DEG * plant.B @ plant.C
        return float(np.max(np.linalg.eigvals(Acl).real))

    assert max_real_pole(model.K_p) < 0.0
    assert max_real_pole(model.K_p * gm * 0.95) < 0.0
    assert max_real_pole(model.K_p * gm * 1.05) > 0.0


def test_step_reaches_and_holds_target_with_saturation(sim_p: Simulator, model: ModelData) -> None:
    res = sim_p.run(p_inputs(model), np.zeros(N_STEPS), WINDOW)
    t = res.t
    U = model.plant.U_COM
    # spec: "The 10 deg step runs saturated for about 5 s": the command sits at +U_COM over
    # the first 5 s with the saturation flag set.
    early = t < 5.0
    assert np.all(res.sat[0][early] == 1.0)
    np.testing.assert_array_equal(res.u_c[0][early], U)
    # spec: "has settled well before 10 s"; requirement 3 arcsec (seed §4.1), checked to 1.
    late = t >= 10.0
    assert np.max(np.abs(res.e_arcsec[0][late])) < 1.0
    assert np.all(res.sat[0][late] == 0.0)
    assert not res.scores[0].diverged and res.scores[0].rms_arcsec < 1.0
    # Slew during saturation: the mean rate over [2, 5] s (the 13 Hz reflector ringing
    # averages out) is the steady slewing rate of the plant at u_c = U_COM.
    theta = np.radians(res.theta_A_deg[0])
    i, j = int(round(2.0 / DT)), int(round(5.0 / DT))
    rate = (theta[j] - theta[i]) / (t[j] - t[i])
    slew = build_plant(model.plant).slew_limit_rad_s()
    assert rate == pytest.approx(slew, rel=1e-2)
    # Hand formula (spec): steady slewing balances U_COM K_amp = R_a I + K_b omega_m, with
    # K_DCM I = (D_m + D1/N^2) omega_m, omega_m = N omega_A.
    p = model.plant
    hand = p.K_amp * U / (p.N * (p.K_b + p.R_a * (p.D_m + p.D1 / p.N**2) / p.K_DCM))
    assert slew == pytest.approx(hand, rel=1e-12)


@pytest.mark.parametrize("T", [5000.0, -3000.0])
def test_steady_state_error_under_constant_torque(
    sim_p: Simulator, model: ModelData, T: float
) -> None:
    res = sim_p.run(p_inputs(model), np.full(N_STEPS, T), WINDOW)
    e_deg = res.e_arcsec[0] / 3600.0
    p = model.plant
    # Hand formula: at rest T_s = -T (antenna row), I = T_s/(N K_DCM) (motor row),
    # u_c = R_a I / K_amp (armature row) and u_c = K_p e, so
    # e = -R_a T / (N K_DCM K_amp K_p) deg: negative for a positive torque.
    e_hand = -p.R_a * T / (p.N * p.K_DCM * p.K_amp * model.K_p)
    settled = res.t >= 15.0
    np.testing.assert_allclose(e_deg[settled], e_hand, rtol=1e-6, atol=0.0)
    assert np.sign(e_deg[-1]) == -np.sign(T)
    assert res.scores[0].mean_arcsec == pytest.approx(e_hand * 3600.0, rel=1e-6)
    # The same offset in rad, from the discrete steady state: theta_A = r - e.
    theta_end = np.radians(res.theta_A_deg[0][-1])
    assert (R_RAD - theta_end) * RAD2ARCSEC == pytest.approx(e_hand * 3600.0, rel=1e-6)
