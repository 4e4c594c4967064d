"""Closed-loop assembly: plant + controller blocks as one CasADi step, and its numeric inputs.

Owns the state layout, the input packing and the symbolic step/block/horizon functions.
Must not compile, run simulations or read files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from lct_opt.controllers import csp_block, dob_block, lqr_dob_block, lqr_dob_gains, p_block, ss_block
from lct_opt.gains import GainSet
from lct_opt.model import RAD2ARCSEC, RAD2DEG, build_plant, zoh
from lct_opt.params import ModelData, PlantParams

CONTROLLER_NAMES = ("p", "hinf", "p+lqrdob", "hinf+lqrdob")
"""The four controllers of the paper's Table 2."""

C_NAMES = (
    "r",
    "K_p",
    "k_b",
    "k_f",
    "delta_h",
    "hysteresis",
    "smooth_eps",
    "L1",
    "L2",
    "lam",
    "K_r",
    "bumpless",
    "U_COM",
    "J_A",
    "D1",
    "K_RDC",
    "N",
)
"""Entries of the scalar parameter vector ``c`` (units: rad, V/deg, 1, 1, deg, deg, deg,
N m/rad, N m s/rad, s, V/(N m), flag, V, kg m^2, N m s/rad, N m/rad, 1)."""

VARIANTS = ("exact", "smooth", "linear")
"""Step variants: the exact switch and saturation (simulation); the sigmoid switch
(gradients); fine tracking forced and saturation off (the linearised tracking loop)."""
CI = {n: i for i, n in enumerate(C_NAMES)}

Y_NAMES = ("theta_A", "u_c", "fine", "sat", "d_hat", "T_do", "u_d", "u_b")
"""Rows of the per-step output: rad, V, weight, flag, N m, N m, V, V."""
YI = {n: i for i, n in enumerate(Y_NAMES)}

MAT_NAMES = ("Ad", "Bu", "Bw", "Cy", "AK", "BK", "CK", "DK", "CKpinv", "Agd", "Bgd", "K1")
"""Matrix inputs of the compiled loop: the plant (Ad, Bu, Bw and the measurement map Cy),
the state-space feedback (AK, BK, CK, DK, CKpinv) and the LQR-DOB (Agd, Bgd, K1)."""

N_PLANT = 7
"""States of the modelled plant (:mod:`lct_opt.model`)."""


def _plant_cy() -> np.ndarray:
    cy = np.zeros((3, N_PLANT))
    cy[0, 5] = 1.0  # theta_A = theta_2
    cy[1, 6] = 1.0  # omega_A = omega_2
    cy[2, 2] = 1.0  # theta_m
    cy.setflags(write=False)
    return cy


PLANT_CY = _plant_cy()
"""Measurement map of the 7-state plant, (3, 7): state to [theta_A (rad), omega_A (rad/s),
theta_m (rad)]."""


@dataclass(frozen=True)
class Sampling:
    """How the controller sees the plant: its rate and its sensors.

    Attributes
    ----------
    every : int
        Controller period in plant steps (1: the controller runs at the plant step). The
        command is held between controller updates.
    delay : int
        Measurement delay, whole controller periods.
    bits_A : int
        Antenna azimuth encoder resolution, bits per revolution (0: ideal).
    bits_m : int
        Motor encoder resolution, bits per motor revolution (0: ideal).
    diff_velocity : bool
        Antenna rate from differenced (quantised) encoder angles over one controller period,
        instead of the ideal rate.
    """

    every: int = 1
    delay: int = 0
    bits_A: int = 0
    bits_m: int = 0
    diff_velocity: bool = False

    def __post_init__(self) -> None:
        if self.every < 1 or self.delay < 0 or self.bits_A < 0 or self.bits_m < 0:
            raise ValueError("need every >= 1, delay >= 0 and encoder bits >= 0")

    @property
    def ideal(self) -> bool:
        return self == Sampling()

    @classmethod
    def at_rate(
        cls,
        rate_hz: float | None,
        dt: float,
        delay: int = 0,
        bits_A: int = 0,
        bits_m: int = 0,
        diff_velocity: bool = False,
    ) -> Sampling:
        """Sampling for a controller rate in Hz on a plant step ``dt`` (s).

        Raises
        ------
        ValueError
            When the controller period is not a whole number of plant steps.
        """
        every = 1
        if rate_hz is not None:
            if rate_hz <= 0:
                raise ValueError(f"controller rate must be > 0 Hz, got {rate_hz}")
            ratio = 1.0 / (rate_hz * dt)
            every = int(round(ratio))
            if every < 1 or abs(ratio - every) > 1e-9 * ratio:
                raise ValueError(
                    f"a {rate_hz:g} Hz controller period is not a whole number of "
                    f"{dt * 1e3:g} ms plant steps; choose a rate that divides {1 / dt:g} Hz"
                )
        return cls(every, delay, bits_A, bits_m, diff_velocity)

    @property
    def n_hold(self) -> int:
        """Held outputs between controller updates (command and the logged signals)."""
        return len(Y_NAMES) - 1 if self.every > 1 else 0

    @property
    def n_extra(self) -> int:
        """States the sampling adds: held outputs, delay line, previous encoder angle."""
        return self.n_hold + 3 * self.delay + int(self.diff_velocity)

    @property
    def key(self) -> str:
        return (
            ""
            if self.ideal
            else (
                f"_s{self.every}d{self.delay}a{self.bits_A}m{self.bits_m}v{int(self.diff_velocity)}"
            )
        )


@dataclass(frozen=True)
class LoopStructure:
    """What is in the loop; fixes the compiled code (not the numbers).

    Attributes
    ----------
    feedback : str
        ``"p"`` or ``"ss"`` (a discrete state-space controller such as H-inf).
    nk : int
        Order of the state-space feedback (1 for a dummy when ``feedback == "p"``).
    feedforward : bool
        TD-DOB + LQR-DOB present.
    csp : bool
        Switching policy present (P alone has none).
    sampling : Sampling
        Controller rate and sensors (ideal by default).
    n_plant : int
        States of the simulated (true) plant, 1; 7 for the modelled plant, more for a true
        plant with unmodelled dynamics (the controller only sees ``Cy x``, see
        :class:`DiscretePlant`).
    """

    feedback: str
    nk: int
    feedforward: bool
    csp: bool
    sampling: Sampling = Sampling()
    n_plant: int = N_PLANT

    def __post_init__(self) -> None:
        if self.n_plant < 1:
            raise ValueError(f"n_plant must be >= 1 plant state, got {self.n_plant}")

    @property
    def n_ctrl(self) -> int:
        """Controller state length [xK(nk), z, T_do, xg(3), mode]."""
        return self.nk + 6

    @property
    def n_state(self) -> int:
        """Length of the stacked state [x(n_plant), controller state, sampling states]."""
        return self.n_plant + self.n_ctrl + self.sampling.n_extra

    def active_states(self, sampling: bool = False) -> list[int]:
        """Indices of the dynamic states this structure uses (the mode flag excluded).

        With ``sampling``, the sampling states (held command, delay line, previous encoder
        angle) are included, as they are in the loop over one controller period.
        """
        n_p = self.n_plant
        idx = list(range(n_p))
        if self.feedback == "ss":
            idx += list(range(n_p, n_p + self.nk))
        if self.feedforward:
            idx += list(range(n_p + self.nk, n_p + self.nk + 5))
        if sampling:
            idx += list(range(n_p + self.n_ctrl, self.n_state))
        return idx

    @property
    def key(self) -> str:
        """Identifies the compiled code (the 7-state plant adds nothing, keeping old keys)."""
        return (
            f"fb{self.feedback}{self.nk}_ff{int(self.feedforward)}_csp{int(self.csp)}"
            + self.sampling.key
            + ("" if self.n_plant == N_PLANT else f"_np{self.n_plant}")
        )

    def with_sampling(self, sampling: Sampling) -> LoopStructure:
        from dataclasses import replace

        return replace(self, sampling=sampling)

    def with_plant_states(self, n_plant: int) -> LoopStructure:
        """The same loop around a true plant with ``n_plant`` states."""
        from dataclasses import replace

        return replace(self, n_plant=int(n_plant))

    @classmethod
    def for_controller(
        cls, name: str, nk: int = 1, sampling: Sampling | None = None, n_plant: int = N_PLANT
    ) -> LoopStructure:
        if name not in CONTROLLER_NAMES:
            raise ValueError(
                f"unknown controller {name!r}; use one of {', '.join(CONTROLLER_NAMES)}"
            )
        fb = "ss" if name.startswith("hinf") else "p"
        return cls(
            fb,
            nk if fb == "ss" else 1,
            name.endswith("lqrdob"),
            name != "p",
            sampling or Sampling(),
            n_plant,
        )


@dataclass(frozen=True)
class DiscreteController:
    """A discrete linear feedback controller, input e in deg, output u in V.

    Attributes
    ----------
    A, B, C, D : ndarray
        (nk, nk), (nk, 1), (1, nk), (1, 1).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @classmethod
    def from_continuous(
        cls,
        A: np.ndarray,
        B: np.ndarray,
        C: np.ndarray,
        D: np.ndarray,
        dt: float,
        method: str = "tustin",
    ) -> DiscreteController:
        """Discretise a continuous controller at step ``dt`` (s).

        Parameters
        ----------
        method : {"tustin", "zoh"}
            ``"tustin"`` (bilinear; the default for controller emulation: it keeps the
            frequency response up to Nyquist, where the paper's H-inf controller has gains
            above 1e4 V/deg) or ``"zoh"`` (step-invariant).
        """
        A = np.atleast_2d(A)
        B = np.atleast_2d(B).reshape(-1, 1)
        C = np.atleast_2d(C).reshape(1, -1)
        D = np.atleast_2d(D).reshape(1, 1)
        if method == "zoh":
            Ad, Bd = zoh(A, B, dt)
            return cls(Ad, Bd, C, D)
        if method != "tustin":
            raise ValueError(f"method must be 'tustin' or 'zoh', got {method!r}")
        n = A.shape[0]
        M = np.eye(n) - 0.5 * dt * A
        Ad = np.linalg.solve(M, np.eye(n) + 0.5 * dt * A)
        Bd = np.linalg.solve(M, B) * dt
        # Output map of the bilinear transform with state x_k (input held over the step).
        Cd = C @ np.linalg.solve(M, np.eye(n))
        Dd = D + 0.5 * dt * (C @ np.linalg.solve(M, B))
        return cls(Ad, Bd, Cd, Dd)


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
    if plant_mats is None:
        if structure.n_plant != N_PLANT:
            raise ValueError(
                f"the structure has a {structure.n_plant}-state plant: pass its matrices as "
                "plant_mats=DiscretePlant(...) (or use a structure with n_plant = 7)"
            )
        Ad, Bu, Bw = _discrete_plant(true_plant or model.plant, dt)
        Cy = PLANT_CY.copy()
    else:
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
    nom = model.plant
    if structure.feedback == "ss":
        if feedback is None:
            raise ValueError("this controller needs a state-space feedback (an H-inf controller)")
        if feedback.order != structure.nk:
            raise ValueError(f"feedback order {feedback.order} != structure order {structure.nk}")
        AK, BK, CK, DK = feedback.A, feedback.B, feedback.C, feedback.D
        CKpinv = np.linalg.pinv(CK)
    else:
        AK, BK, CK, DK = np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1))
        CKpinv = np.zeros((1, 1))
    dt_c = dt * structure.sampling.every
    lq = lqr_dob_gains(nom, gains.Q, gains.R, dt_c, gains.feedforward_gain)
    K_p = model.K_p if gains.K_p is None else gains.K_p
    cvals = {
        "r": step_deg / RAD2DEG,
        "K_p": K_p,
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
    c = np.array([cvals[n] for n in C_NAMES], dtype=float)
    mats = {
        "Ad": Ad,
        "Bu": Bu,
        "Bw": Bw,
        "Cy": Cy,
        "AK": AK,
        "BK": BK,
        "CK": CK,
        "DK": DK,
        "CKpinv": CKpinv,
        "Agd": lq.Agd,
        "Bgd": lq.Bgd,
        "K1": lq.K1,
    }
    s0 = np.zeros(structure.n_state)
    return LoopInputs(
        mats,
        c,
        s0,
        {"lqr_spectral_radius": lq.discrete_spectral_radius, "lqr_dc_ratio": lq.dc_ratio},
    )


def _symbols(structure: LoopStructure) -> dict[str, ca.SX]:
    nk = structure.nk
    n_p = structure.n_plant
    shapes = {
        "Ad": (n_p, n_p),
        "Bu": (n_p, 1),
        "Bw": (n_p, 1),
        "Cy": (3, n_p),
        "AK": (nk, nk),
        "BK": (nk, 1),
        "CK": (1, nk),
        "DK": (1, 1),
        "CKpinv": (nk, 1),
        "Agd": (3, 3),
        "Bgd": (3, 1),
        "K1": (1, 3),
    }
    return {n: ca.SX.sym(n, *shapes[n]) for n in MAT_NAMES}


MEAS_NAMES = ("theta_A", "omega_A", "theta_m")
"""Measurements the controller uses: antenna angle (rad) and rate (rad/s), motor angle (rad)."""


def controller_step_expr(
    structure: LoopStructure, cs, meas, m: dict, c, dt: float, variant: str = "exact"
):
    """Symbolic one step of the DOB-CPC controller alone.

    Parameters
    ----------
    structure : LoopStructure
    cs : casadi.SX
        Controller state [xK(nk), z, T_do, xg(3), mode], length ``structure.n_ctrl``.
    meas : casadi.SX
        Measurements named in :data:`MEAS_NAMES`.
    m : dict
        Symbolic matrices (see :data:`MAT_NAMES`; the plant's are not used here).
    c : casadi.SX
        Scalar parameters (see :data:`C_NAMES`); the reference is ``c[CI["r"]]``.
    dt : float
        Controller step, s.
    variant : str
        One of :data:`VARIANTS`.

    Returns
    -------
    u_c, cs_next, y
        Command (V), next controller state, and the outputs named in :data:`Y_NAMES`.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}")
    nk = structure.nk
    xk = cs[0:nk]
    z, T_do, xg, mode = cs[nk], cs[nk + 1], cs[nk + 2 : nk + 5], cs[nk + 5]
    theta_A, omega_A, theta_m = meas[0], meas[1], meas[2]
    C = {n: c[CI[n]] for n in C_NAMES}
    e_deg = (C["r"] - theta_A) * RAD2DEG
    u_p = p_block(e_deg, C["K_p"])

    zero = ca.SX(0)
    if structure.feedback == "ss":
        u_b, xk_run = ss_block(xk, e_deg, m["AK"], m["BK"], m["CK"], m["DK"])
        xk_reset = C["bumpless"] * (m["CKpinv"] @ (u_p - m["DK"] * e_deg))
    else:
        u_b, xk_run, xk_reset = u_p, xk, xk
    if structure.feedforward:
        d_hat, T_do_now, z_next, T_do_next = dob_block(
            z,
            T_do,
            theta_A,
            omega_A,
            theta_m,
            C["L1"],
            C["L2"],
            C["lam"],
            C["J_A"],
            C["D1"],
            C["K_RDC"],
            C["N"],
            dt,
        )
        u_d, xg_next = lqr_dob_block(xg, -T_do_now, m["K1"], C["K_r"], m["Agd"], m["Bgd"])
    else:
        d_hat, T_do_now, z_next, T_do_next, u_d, xg_next = zero, zero, z, T_do, zero, xg

    if structure.csp:
        u_fine = C["k_b"] * u_b + C["k_f"] * u_d
        if variant == "linear":
            u_raw, w = u_fine, ca.SX(1)
        else:
            eps = C["smooth_eps"] if variant == "smooth" else None
            u_raw, w = csp_block(e_deg, mode, u_p, u_fine, C["delta_h"], C["hysteresis"], eps)
    else:
        u_raw, w = u_p, ca.SX(1)
    U = C["U_COM"]
    u_c = u_raw if variant == "linear" else ca.fmin(ca.fmax(u_raw, -U), U)
    sat = ca.if_else(ca.fabs(u_raw) > U, 1.0, 0.0)
    xk_next = w * xk_run + (1 - w) * xk_reset if structure.feedback == "ss" else xk
    cs_next = ca.vertcat(xk_next, z_next, T_do_next, xg_next, w)
    y = ca.vertcat(theta_A, u_c, w, sat, d_hat, T_do_now, u_d, u_b)
    return u_c, cs_next, y


def _quantize(angle, bits: int):
    """Encoder reading of an angle (rad) with ``bits`` per revolution (round to nearest)."""
    if bits <= 0:
        return angle
    q = 2 * math.pi / 2**bits
    return q * ca.floor(angle / q + 0.5)


def step_expr(
    structure: LoopStructure,
    s,
    Td,
    m: dict,
    c,
    dt: float,
    variant: str = "exact",
    tick: bool = True,
    y_plant=None,
):
    """Symbolic one-step update of the closed loop: controller, then the plant's ZOH step.

    Parameters
    ----------
    structure : LoopStructure
    s : casadi.SX
        Stacked state [x(n_plant), controller state (see :func:`controller_step_expr`),
        sampling states: held outputs, delay line (oldest first), previous encoder angle].
    Td : casadi.SX
        Wind torque held over the step, N m.
    m, c, variant
        As for :func:`controller_step_expr`; ``m`` also holds the plant's Ad, Bu, Bw and its
        measurement map Cy (x to [theta_A, omega_A, theta_m]).
    dt : float
        Plant step, s; the controller step is ``dt * structure.sampling.every``.
    tick : bool
        Whether the controller updates at this plant step (always with ideal sampling).
    y_plant : casadi.SX, optional
        The plant's outputs ``Cy x`` the controller measures at this tick, (3, 1); computed
        from ``x`` when not given. A separate symbol here lets a linearisation keep the
        measurement map as its own factor (:func:`lct_opt.simulate.linear_spectral_radius`).

    Returns
    -------
    s_next, y
        Next state and the outputs named in :data:`Y_NAMES`; ``theta_A`` is the measured
        angle ``Cy[0] x`` before the encoder.
    """
    smp = structure.sampling
    n_p = structure.n_plant
    x = s[0:n_p]
    i = n_p + structure.n_ctrl
    cs = s[n_p:i]
    hold = s[i : i + smp.n_hold]
    i += smp.n_hold
    line = s[i : i + 3 * smp.delay]
    i += 3 * smp.delay
    prev = s[i] if smp.diff_velocity else None
    if not tick:
        u_c = hold[0]
        y = ca.vertcat(m["Cy"][0, :] @ x, hold)
        s_next = ca.vertcat(m["Ad"] @ x + m["Bu"] * u_c + m["Bw"] * Td, s[n_p:])
        return s_next, y
    dt_c = dt * smp.every
    lin = variant == "linear"  # encoders are linearised as ideal
    y_true = m["Cy"] @ x if y_plant is None else y_plant  # [theta_A, omega_A, theta_m]
    theta_A = y_true[0] if lin else _quantize(y_true[0], smp.bits_A)
    theta_m = y_true[2] if lin else _quantize(y_true[2], smp.bits_m)
    omega_A = (theta_A - prev) / dt_c if smp.diff_velocity else y_true[1]
    fresh = ca.vertcat(theta_A, omega_A, theta_m)
    if smp.delay:
        meas = line[0:3]
        line_next = ca.vertcat(line[3:], fresh)
    else:
        meas, line_next = fresh, ca.SX(0, 1)
    u_c, cs_next, y = controller_step_expr(structure, cs, meas, m, c, dt_c, variant)
    y = ca.vertcat(y_true[0], y[1:])
    hold_next = y[1:] if smp.n_hold else ca.SX(0, 1)
    prev_next = theta_A if smp.diff_velocity else ca.SX(0, 1)
    x_next = m["Ad"] @ x + m["Bu"] * u_c + m["Bw"] * Td
    return ca.vertcat(x_next, cs_next, hold_next, line_next, prev_next), y


def step_function(structure: LoopStructure, dt: float, variant: str = "exact") -> ca.Function:
    """``step(s, Td, *mats, c) -> (s_next, y)`` as an SX Function."""
    s = ca.SX.sym("s", structure.n_state)
    Td = ca.SX.sym("Td")
    m = _symbols(structure)
    c = ca.SX.sym("c", len(C_NAMES))
    s_next, y = step_expr(structure, s, Td, m, c, dt, variant)
    return ca.Function("lct_step", [s, Td, *[m[n] for n in MAT_NAMES], c], [s_next, y])


def block_function(structure: LoopStructure, dt: float, M: int) -> ca.Function:
    """M exact steps unrolled: ``block(s, W[1xM], *mats, c) -> (s_next, Y[ny x M])``.

    Unrolling a short block in SX and accumulating blocks keeps the parameters from being
    copied once per step.
    """
    s = ca.SX.sym("s", structure.n_state)
    W = ca.SX.sym("W", 1, M)
    m = _symbols(structure)
    c = ca.SX.sym("c", len(C_NAMES))
    ys = []
    sk = s
    every = structure.sampling.every
    for k in range(M):
        sk, yk = step_expr(structure, sk, W[k], m, c, dt, "exact", tick=k % every == 0)
        ys.append(yk)
    return ca.Function("lct_block", [s, W, *[m[n] for n in MAT_NAMES], c], [sk, ca.horzcat(*ys)])


def objective_block_function(structure: LoopStructure, dt: float, M: int) -> ca.Function:
    """M smoothed steps accumulating the window-weighted squared error.

    ``oblock(s, W[1xM], win[1xM], *mats, c) -> (s_next, sum_k win_k e_k^2)`` with e in
    arcsec; no per-step outputs, so the reverse sweep carries one scalar per block.
    """
    s = ca.SX.sym("s", structure.n_state)
    W = ca.SX.sym("W", 1, M)
    win = ca.SX.sym("win", 1, M)
    m = _symbols(structure)
    c = ca.SX.sym("c", len(C_NAMES))
    acc = ca.SX(0)
    sk = s
    every = structure.sampling.every
    for k in range(M):
        sk, yk = step_expr(structure, sk, W[k], m, c, dt, "smooth", tick=k % every == 0)
        e = (c[CI["r"]] - yk[YI["theta_A"]]) * RAD2ARCSEC
        acc += win[k] * e * e
    return ca.Function("lct_oblock", [s, W, win, *[m[n] for n in MAT_NAMES], c], [sk, acc])


def block_length(n_steps: int, target: int = 20, every: int = 1) -> int:
    """Block length: a multiple of ``every`` dividing n_steps, the largest <= max(target,
    every)."""
    if n_steps % every:
        raise ValueError(
            f"the horizon ({n_steps} steps) is not a whole number of controller "
            f"periods ({every} steps)"
        )
    for M in range(max(target, every), 0, -1):
        if M % every == 0 and n_steps % M == 0:
            return M
    return every


def reverse_block_function(structure: LoopStructure, oblk: ca.Function) -> ca.Function:
    """The adjoint of one objective block, from its start state and the adjoint at its end.

    ``oblk`` is the block (:func:`objective_block_function`) of M steps.

    ``rblock(lam, s, W[Mx1], win[Mx1], *mats, c, abar) -> (lam_start, dJ/dc, vec(dJ/dK1))``
    where ``lam`` is dJ/d(state at the block's end), ``abar`` is dJ/d(the block's sum) and
    ``lam_start`` is dJ/d(state at its start). The block's forward values are recomputed
    inside from ``s`` (one block, not the horizon); derivatives with respect to the wind,
    the window and the plant matrices are not formed.
    """
    M = oblk.size2_in(1)
    n = structure.n_state
    s = ca.SX.sym("s", n)
    W = ca.SX.sym("W", M)
    win = ca.SX.sym("win", M)
    m = _symbols(structure)
    mats = [m[k] for k in MAT_NAMES]
    c = ca.SX.sym("c", len(C_NAMES))
    lam = ca.SX.sym("lam", n)
    abar = ca.SX.sym("abar")
    s_end, part = oblk(s, W.T, win.T, *mats, c)
    adj = oblk.reverse(1)(s, W.T, win.T, *mats, c, s_end, part, lam, abar)
    n_fixed = 3  # s, W, win
    return ca.Function(
        "lct_rblock",
        [lam, s, W, win, *mats, c, abar],
        [adj[0], adj[n_fixed + len(MAT_NAMES)], ca.vec(adj[n_fixed + MAT_NAMES.index("K1")])],
    )


def objective_horizon_function(structure: LoopStructure, dt: float, n_steps: int) -> ca.Function:
    """``lct_obj(s0, W, *mats, c, win) -> (J, dJ/dc, dJ/dK1)`` by a checkpointed adjoint.

    A forward sweep over the horizon's blocks keeps only each block's start state; a
    backward sweep (a mapaccum over the blocks in reverse order, the adjoint of the state
    accumulated) recomputes one block at a time from its start state and pulls the adjoint
    through it. Differentiating the horizon's mapaccum as a whole would instead recompute
    the forward pass at every level of CasADi's nested accumulation; this costs one forward
    sweep plus one block-wise reverse sweep (about 3 simulations in all).
    """
    M = block_length(n_steps, every=structure.sampling.every)
    nb = n_steps // M
    oblk = objective_block_function(structure, dt, M)
    forward = oblk.mapaccum("lct_ofwd", nb)
    backward = reverse_block_function(structure, oblk).mapaccum("lct_obwd", nb)
    s0 = ca.MX.sym("s0", structure.n_state)
    W = ca.MX.sym("W", 1, n_steps)
    mats = [ca.MX.sym(n, *oblk.size_in(3 + i)) for i, n in enumerate(MAT_NAMES)]
    c = ca.MX.sym("c", len(C_NAMES))
    win = ca.MX.sym("win", 1, n_steps)
    S, parts = forward(s0, W, win, *mats, c)
    total = ca.sum2(win)
    J = ca.sum2(parts) / total
    back = list(range(nb - 1, -1, -1))
    starts = ca.horzcat(s0, S[:, : nb - 1])[:, back]
    _, dc, dK1 = backward(
        ca.MX.zeros(structure.n_state, 1),
        starts,
        ca.reshape(W, M, nb)[:, back],
        ca.reshape(win, M, nb)[:, back],
        *mats,
        c,
        1.0 / total,
    )
    return ca.Function(
        "lct_obj",
        [s0, W, *mats, c, win],
        [J, ca.sum2(dc), ca.reshape(ca.sum2(dK1), 1, 3)],
        ["s0", "W", *MAT_NAMES, "c", "win"],
        ["J", "dJ_dc", "dJ_dK1"],
    )


def horizon_functions(structure: LoopStructure, dt: float, n_steps: int) -> list[ca.Function]:
    """The symbolic functions that get compiled for one loop structure and horizon.

    Returns
    -------
    list of casadi.Function
        ``lct_sim(s0, W[1xN], *mats, c) -> (Y[ny x N], s_N)`` with the exact switch, and
        ``lct_obj(s0, W, *mats, c, win[1xN]) -> (J, dJ/dc, dJ/dK1)`` with the smoothed
        switch, where J is the window-weighted mean square of e in arcsec^2 and both
        gradients come from one adjoint sweep (:func:`objective_horizon_function`).
    """
    M = block_length(n_steps, every=structure.sampling.every)
    blk = block_function(structure, dt, M)
    acc = blk.mapaccum("lct_acc", n_steps // M)
    s0 = ca.MX.sym("s0", structure.n_state)
    W = ca.MX.sym("W", 1, n_steps)
    mats = [ca.MX.sym(n, *blk.size_in(2 + i)) for i, n in enumerate(MAT_NAMES)]
    c = ca.MX.sym("c", len(C_NAMES))
    S, Y = acc(s0, W, *mats, c)
    sim = ca.Function(
        "lct_sim", [s0, W, *mats, c], [Y, S[:, -1]], ["s0", "W", *MAT_NAMES, "c"], ["Y", "s_end"]
    )
    obj = objective_horizon_function(structure, dt, n_steps)
    return [sim, obj]
