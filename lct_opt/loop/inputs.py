"""The numbers of one closed loop: plant and controller matrices and the scalar parameters.

Owns turning a model, a gain set and a feedback controller into :class:`LoopInputs` for the
compiled code. Must not build symbolic expressions or simulate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from lct_opt.controllers.feedback import DiscreteController
from lct_opt.controllers.gains import GainSet
from lct_opt.controllers.lqr_dob import LqrDobGains, lqr_dob_gains
from lct_opt.loop.structure import C_NAMES, CI, MAT_NAMES, N_PLANT, PLANT_CY, LoopStructure
from lct_opt.model.params import ModelData, PlantParams
from lct_opt.model.plant import RAD2DEG, build_plant


@dataclass(frozen=True, eq=False)
class DiscretePlant:
    """A discrete true plant seen through the controller's measurements.

    .. math::

        x_{k+1} = A_d x_k + B_u u_{c,k} + B_w T_{d,k}, \\qquad y_k = C_y x_k,

    with y = [theta_A (rad), omega_A (rad/s), theta_m (rad)]; the pointing error is
    ``e = r - C_y[0] x``. ``u_c`` (V) and ``T_d`` (N m) are held over the step.

    Attributes
    ----------
    Ad : ndarray, (n, n)
    Bu : ndarray, (n, 1)
        Per V.
    Bw : ndarray, (n, 1)
        Per N m.
    Cy : ndarray, (3, n)
    dt : float
        Step, s.
    """

    Ad: np.ndarray
    Bu: np.ndarray
    Bw: np.ndarray
    Cy: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        n = np.shape(self.Ad)[0] if np.ndim(self.Ad) == 2 else -1
        want = {"Ad": (n, n), "Bu": (n, 1), "Bw": (n, 1), "Cy": (3, n)}
        for name, shape in want.items():
            if n < 1 or np.shape(getattr(self, name)) != shape:
                raise ValueError(
                    f"DiscretePlant.{name} has shape {np.shape(getattr(self, name))}, need "
                    f"{shape} (Ad square n x n, Bu and Bw n x 1, Cy 3 x n)"
                )
        if not self.dt > 0:
            raise ValueError(f"DiscretePlant.dt must be > 0 s, got {self.dt}")

    @property
    def n_states(self) -> int:
        return self.Ad.shape[0]


@dataclass(frozen=True)
class LoopInputs:
    """Numeric inputs of the compiled loop (everything but the wind and the window).

    Attributes
    ----------
    mats : dict
        The matrices named in :data:`MAT_NAMES`.
    c : ndarray
        Scalar parameters named in :data:`C_NAMES`.
    s0 : ndarray
        Initial stacked state.
    """

    mats: dict[str, np.ndarray]
    c: np.ndarray
    s0: np.ndarray
    extras: dict[str, float] = field(default_factory=dict)

    def args(self) -> list[np.ndarray]:
        return [self.mats[n] for n in MAT_NAMES] + [self.c]

    def with_c(self, **changes: float) -> LoopInputs:
        c = self.c.copy()
        for k, v in changes.items():
            c[CI[k]] = v
        return LoopInputs(self.mats, c, self.s0, self.extras)

    def with_mats(self, **changes: np.ndarray) -> LoopInputs:
        mats = dict(self.mats)
        mats.update(changes)
        return LoopInputs(mats, self.c, self.s0, self.extras)

    def check(self, structure: LoopStructure) -> None:
        """Check the plant matrices and the state length against ``structure``.

        Raises
        ------
        ValueError
            Naming the mismatched input and how to build a consistent pair.
        """
        n_p = structure.n_plant
        want = {"Ad": (n_p, n_p), "Bu": (n_p, 1), "Bw": (n_p, 1), "Cy": (3, n_p)}
        for name, shape in want.items():
            got = np.shape(self.mats[name]) if name in self.mats else None
            if got != shape:
                raise ValueError(
                    f"loop input {name} has shape {got}, but the structure has a "
                    f"{n_p}-state plant (need {shape}): build the inputs for this structure "
                    "with loop_inputs(..., plant_mats=...) or the structure with "
                    "LoopStructure.with_plant_states(n)"
                )
        if self.s0.shape != (structure.n_state,):
            raise ValueError(
                f"initial state has {self.s0.size} entries, the structure needs "
                f"{structure.n_state}: build the inputs with loop_inputs for this structure"
            )


@lru_cache(maxsize=64)
def _discrete_plant(params: PlantParams, dt: float) -> tuple[np.ndarray, ...]:
    """The 7-state plant's ZOH matrices (Ad, Bu, Bw) at step ``dt`` s; cached, read-only.

    The tuner builds loop inputs for every candidate gain set on the same plant; the
    symbolic build and the matrix exponential need not be repeated.
    """
    mats = build_plant(params).discretize(dt)
    for m in mats:
        m.flags.writeable = False
    return mats


def loop_inputs(
    structure: LoopStructure,
    model: ModelData,
    gains: GainSet,
    dt: float,
    step_deg: float,
    feedback: DiscreteController | None = None,
    true_plant: PlantParams | None = None,
    smooth_eps: float = 0.0,
    plant_mats: DiscretePlant | None = None,
) -> LoopInputs:
    """Numbers for one closed loop.

    Parameters
    ----------
    structure : LoopStructure
    model : ModelData
        Nominal model: the controllers' constants (DOB, LQR-DOB) come from it.
    gains : GainSet
    dt : float
        Step, s.
    step_deg : float
        Reference, deg.
    feedback : DiscreteController, optional
        Required when ``structure.feedback == "ss"``.
    true_plant : PlantParams, optional
        The simulated plant, when it differs from the nominal one (robustness studies). Its
        ``U_COM`` sets the saturation; its dynamics are discretised here unless
        ``plant_mats`` is given.
    smooth_eps : float
        CSP sigmoid width for gradients, deg (0: exact switch).
    plant_mats : DiscretePlant, optional
        The simulated plant's discrete matrices (e.g. a true plant with unmodelled modes),
        ``structure.n_plant`` states at step ``dt``. Required when ``structure.n_plant !=
        7``; without it the 7-state plant of ``true_plant`` (or the nominal one) is used,
        measured through :data:`PLANT_CY`.

    Raises
    ------
    ValueError
        When the plant matrices do not fit ``structure.n_plant`` or ``dt``.
    """
    Ad, Bu, Bw, Cy = _plant_matrices(structure, model, dt, true_plant, plant_mats)
    fb = _feedback_matrices(structure, feedback)
    lq = lqr_dob_gains(
        model.plant, gains.Q, gains.R, dt * structure.sampling.every, gains.feedforward_gain
    )
    c = _scalar_params(model, gains, lq, step_deg, true_plant, smooth_eps)
    mats = {"Ad": Ad, "Bu": Bu, "Bw": Bw, "Cy": Cy, **fb, "Agd": lq.Agd, "Bgd": lq.Bgd, "K1": lq.K1}
    s0 = np.zeros(structure.n_state)
    return LoopInputs(
        mats,
        c,
        s0,
        {"lqr_spectral_radius": lq.discrete_spectral_radius, "lqr_dc_ratio": lq.dc_ratio},
    )


def _plant_matrices(
    structure: LoopStructure,
    model: ModelData,
    dt: float,
    true_plant: PlantParams | None,
    plant_mats: DiscretePlant | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The simulated plant's (Ad, Bu, Bw, Cy) at step ``dt`` s, checked against ``structure``.

    Without ``plant_mats`` the 7-state plant of ``true_plant`` (or the nominal one) is
    discretised and measured through :data:`PLANT_CY`.
    """
    if plant_mats is None:
        if structure.n_plant != N_PLANT:
            raise ValueError(
                f"the structure has a {structure.n_plant}-state plant: pass its matrices as "
                "plant_mats=DiscretePlant(...) (or use a structure with n_plant = 7)"
            )
        Ad, Bu, Bw = _discrete_plant(true_plant or model.plant, dt)
        return Ad, Bu, Bw, PLANT_CY.copy()
    if plant_mats.n_states != structure.n_plant:
        raise ValueError(
            f"plant_mats has {plant_mats.n_states} states but the structure has "
            f"n_plant = {structure.n_plant}: build the structure with "
            f"LoopStructure.with_plant_states({plant_mats.n_states})"
        )
    if abs(plant_mats.dt - dt) > 1e-12 * dt:
        raise ValueError(
            f"plant_mats is discretised at {plant_mats.dt:g} s, the loop steps at {dt:g} s: "
            "discretise the plant at the loop's step"
        )
    Ad, Bu, Bw, Cy = (
        np.array(m, dtype=float)
        for m in (plant_mats.Ad, plant_mats.Bu, plant_mats.Bw, plant_mats.Cy)
    )
    return Ad, Bu, Bw, Cy


def _feedback_matrices(
    structure: LoopStructure, feedback: DiscreteController | None
) -> dict[str, np.ndarray]:
    """The state-space feedback's AK, BK, CK, DK and pinv(CK); 1x1 zeros when it has none."""
    if structure.feedback != "ss":
        z = {n: np.zeros((1, 1)) for n in ("AK", "BK", "CK", "DK")}
        return {**z, "CKpinv": np.zeros((1, 1))}
    if feedback is None:
        raise ValueError("this controller needs a state-space feedback (an H-inf controller)")
    if feedback.order != structure.nk:
        raise ValueError(f"feedback order {feedback.order} != structure order {structure.nk}")
    return {
        "AK": feedback.A,
        "BK": feedback.B,
        "CK": feedback.C,
        "DK": feedback.D,
        "CKpinv": np.linalg.pinv(feedback.C),
    }


def _scalar_params(
    model: ModelData,
    gains: GainSet,
    lq: LqrDobGains,
    step_deg: float,
    true_plant: PlantParams | None,
    smooth_eps: float,
) -> np.ndarray:
    """The scalar parameters in the order of :data:`C_NAMES` (units as in the gain set)."""
    nom = model.plant
    cvals = {
        "r": step_deg / RAD2DEG,
        "K_p": model.K_p if gains.K_p is None else gains.K_p,
        "k_b": gains.k_b,
        "k_f": gains.k_f,
        "delta_h": gains.delta_h,
        "hysteresis": gains.hysteresis,
        "smooth_eps": smooth_eps,
        "L1": gains.L1,
        "L2": gains.L2,
        "lam": gains.lam,
        "K_r": lq.K_r,
        "bumpless": float(gains.bumpless),
        "U_COM": (true_plant or model.plant).U_COM,
        "J_A": nom.J_A,
        "D1": nom.D1,
        "K_RDC": nom.K_RDC,
        "N": nom.N,
    }
    return np.array([cvals[n] for n in C_NAMES], dtype=float)
