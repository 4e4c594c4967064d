"""Independent NumPy/SciPy reference of the closed loops, for the tests and the benchmark.

Reimplements, from the equations of the model spec and the controller docstrings, the
discretisation, every controller block and the per-step closed loop, in plain Python loops.
It takes only the continuous plant matrices from :mod:`lct_opt.model.plant` and the parameter type
from :mod:`lct_opt.model.params`; it must not import the closed-loop assembly, the controllers or
the simulator it is used to check.

Conventions (the same as the simulator's): the state x_k is the state at t_k = k dt; the
command u_k is computed from the measurements of x_k; the wind torque T_d[k] is held over
[t_k, t_k + dt); the plant advances by exact zero-order hold,
x_{k+1} = Ad x_k + Bu u_k + Bw T_d[k]; all states start at zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from lct_opt.model.params import PlantParams
from lct_opt.model.plant import build_plant

RAD2DEG = 180.0 / math.pi
"""Degrees per radian."""

CONTROLLERS = ("p", "hinf", "p+lqrdob", "hinf+lqrdob")
"""The four loops of the paper's Table 2."""


# ----------------------------------------------------------------------------- discretisation


def zoh_expm(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact zero-order-hold discretisation from the exponential of the augmented matrix.

    .. math::

        \exp\left(\begin{bmatrix} A & B \\ 0 & 0 \end{bmatrix} dt\right)
        = \begin{bmatrix} A_d & B_d \\ 0 & I \end{bmatrix}

    Parameters
    ----------
    A : ndarray, (n, n)
        Continuous state matrix, 1/s.
    B : ndarray, (n, m)
        Continuous input matrix, state units per input unit per s.
    dt : float
        Step, s.

    Returns
    -------
    Ad : ndarray, (n, n)
        Discrete state matrix.
    Bd : ndarray, (n, m)
        Discrete input matrix (input held over the step).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    E = scipy.linalg.expm(aug * dt)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class DiscretePlant:
    """The 7-state azimuth plant at a fixed step: x+ = Ad x + Bu u_c + Bw T_d, theta_A = C x.

    Attributes
    ----------
    Ad : ndarray, (7, 7)
        Discrete state matrix.
    Bu : ndarray, (7,)
        Input column of the command u_c, state units per V.
    Bw : ndarray, (7,)
        Input column of the wind torque T_d, state units per N m.
    C : ndarray, (7,)
        Output row to theta_A, rad per state unit.
    dt : float
        Step, s.
    U_COM : float
        Command limit, V.
    """

    Ad: np.ndarray
    Bu: np.ndarray
    Bw: np.ndarray
    C: np.ndarray
    dt: float
    U_COM: float

    @classmethod
    def from_params(cls, params: PlantParams, dt: float) -> DiscretePlant:
        """Discretise the plant of ``params`` at step ``dt`` (s) with :func:`zoh_expm`."""
        cont = build_plant(params)
        Ad, Bd = zoh_expm(cont.A, np.hstack([cont.B, cont.Bd]), dt)
        return cls(Ad, Bd[:, 0].copy(), Bd[:, 1].copy(), cont.C[0].copy(), dt, params.U_COM)


# ----------------------------------------------------------------------------- blocks


def p_law(e_deg: float, K_p: float) -> float:
    """Proportional command u_p = K_p e before saturation, V (seed §4.1).

    Parameters
    ----------
    e_deg : float
        Pointing error r - theta_A, deg.
    K_p : float
        Gain, V/deg.
    """
    return K_p * e_deg


def saturate(u: float, U: float) -> float:
    """Clip a command to [-U, U], V."""
    return min(max(u, -U), U)


@dataclass
class TdDob:
    r"""The TD-DOB of seed Eq. 19-22 with its output filter (Eq. 23-24), discretised.

    Nominal rigid model x_n = [theta_A, omega_A], A_n = [[0, 1], [0, -D1/J_A]],
    B_n = [0, 1/J_A]^T and gain row L = [L1, L2]:

    .. math::

        \hat T_d = z + L x_n, \qquad
        \dot z = -L B_n (z + L x_n) - L (A_n x_n + B_n T_s), \qquad
        T_s = K_{RDC}(\theta_m/N - \theta_A), \qquad
        \lambda \dot T_{do} = \hat T_d - T_{do}.

    Each step is the exact zero-order hold of z with the measurements held, and of the
    filter with d_hat held.

    Parameters
    ----------
    L1 : float
        Observer gain on theta_A, N m/rad.
    L2 : float
        Observer gain on omega_A, N m s/rad (> 0).
    lam : float
        Filter time constant, s.
    J_A, D1, K_RDC, N : float
        Nominal inertia (kg m^2), damping (N m s/rad), reducer stiffness (N m/rad), gear
        ratio (1).
    dt : float
        Step, s.
    """

    L1: float
    L2: float
    lam: float
    J_A: float
    D1: float
    K_RDC: float
    N: float
    dt: float
    A_n: np.ndarray = field(init=False, repr=False)
    B_n: np.ndarray = field(init=False, repr=False)
    L: np.ndarray = field(init=False, repr=False)
    _z_ad: float = field(init=False, repr=False)
    _z_bd: float = field(init=False, repr=False)
    _f_ad: float = field(init=False, repr=False)
    _f_bd: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.A_n = np.array([[0.0, 1.0], [0.0, -self.D1 / self.J_A]])
        self.B_n = np.array([0.0, 1.0 / self.J_A])
        self.L = np.array([self.L1, self.L2])
        a = float(self.L @ self.B_n)  # dz/dt = -a z + v
        ad, bd = zoh_expm(np.array([[-a]]), np.array([[1.0]]), self.dt)
        self._z_ad, self._z_bd = float(ad[0, 0]), float(bd[0, 0])
        ad, bd = zoh_expm(np.array([[-1.0 / self.lam]]), np.array([[1.0 / self.lam]]), self.dt)
        self._f_ad, self._f_bd = float(ad[0, 0]), float(bd[0, 0])

    def step(
        self, z: float, T_do: float, theta_A: float, omega_A: float, theta_m: float
    ) -> tuple[float, float, float]:
        """Advance the observer and the filter by one step.

        Parameters
        ----------
        z : float
            Observer state, N m.
        T_do : float
            Filter state (the filtered estimate used at this step), N m.
        theta_A, omega_A : float
            Measured antenna angle (rad) and rate (rad/s).
        theta_m : float
            Measured motor angle, rad.

        Returns
        -------
        d_hat : float
            Raw estimate at this step, N m.
        z_next, T_do_next : float
            The states at the next step, N m.
        """
        x_n = np.array([theta_A, omega_A])
        T_s = self.K_RDC * (theta_m / self.N - theta_A)
        Lx = float(self.L @ x_n)
        d_hat = z + Lx
        a = float(self.L @ self.B_n)
        # dz/dt = -a (z + L x_n) - L (A_n x_n + B_n T_s) = -a z + v, v held over the step.
        v = -a * Lx - float(self.L @ (self.A_n @ x_n + self.B_n * T_s))
        z_next = self._z_ad * z + self._z_bd * v
        T_do_next = self._f_ad * T_do + self._f_bd * d_hat
        return d_hat, z_next, T_do_next


@dataclass(frozen=True)
class LqrDob:
    r"""LQR-DOB (seed Eq. 25-31): internal actuator model tracking a torque reference.

    .. math::

        \dot x_g = A_g x_g + B_g u_d, \qquad \tilde T = C_g x_g = (K_{RDC}/N)\,\theta_m,
        \qquad u_d = -K_1 x_g + K_r r, \qquad r = -T_{do}

    over x_g = [I, omega_m, theta_m]; the internal model is discretised by zero-order hold.

    Attributes
    ----------
    A_g : ndarray, (3, 3)
        Motor rows of the plant with the antenna held still, 1/s.
    B_g : ndarray, (3,)
        Input column, per V per s.
    C_g : ndarray, (3,)
        Output row to the reducer torque, N m per state unit.
    K1 : ndarray, (3,)
        State feedback R^-1 B_g^T P, V per state unit.
    K_r : float
        Reference gain, V/(N m).
    Agd : ndarray, (3, 3)
        Discrete internal model.
    Bgd : ndarray, (3,)
        Discrete input column, per V.
    """

    A_g: np.ndarray
    B_g: np.ndarray
    C_g: np.ndarray
    K1: np.ndarray
    K_r: float
    Agd: np.ndarray
    Bgd: np.ndarray

    @classmethod
    def design(
        cls, params: PlantParams, Q: float, R: float, dt: float, feedforward_gain: str = "dc"
    ) -> LqrDob:
        r"""Solve the ARE of seed Eq. 31 and form K_r.

        ``A^T P + P A - P B R^-1 B^T P + Q C_g^T C_g = 0``, K1 = R^-1 B_g^T P. With
        ``"dc"``, K_r = 1 / G_cl(0) where G_cl(0) = -C_g (A_g - B_g K1)^-1 B_g, so the internal
        torque tracks a constant reference exactly; with ``"costate"``,
        K_r = -R^-1 B_g^T (A_g - B_g K1)^-T C_g^T Q (model spec).

        Parameters
        ----------
        params : PlantParams
            The controller's nominal plant.
        Q : float
            Weight on (T~ - r)^2, 1/(N m)^2.
        R : float
            Weight on u_d^2, 1/V^2.
        dt : float
            Step, s.
        feedforward_gain : {"dc", "costate"}
        """
        cont = build_plant(params)
        A_g = cont.A[0:3, 0:3].copy()
        B_g = cont.B[0:3, 0].copy()
        C_g = np.array([0.0, 0.0, params.K_RDC / params.N])
        P = scipy.linalg.solve_continuous_are(
            A_g, B_g[:, None], Q * np.outer(C_g, C_g), np.array([[R]])
        )
        K1 = (B_g @ P) / R
        Acl = A_g - np.outer(B_g, K1)
        if feedforward_gain == "dc":
            K_r = 1.0 / float(-C_g @ np.linalg.solve(Acl, B_g))
        elif feedforward_gain == "costate":
            K_r = float(-(B_g @ np.linalg.solve(Acl.T, C_g)) * Q / R)
        else:
            raise ValueError("feedforward_gain must be 'dc' or 'costate'")
        Agd, Bgd = zoh_expm(A_g, B_g, dt)
        return cls(A_g, B_g, C_g, K1, K_r, Agd, Bgd[:, 0].copy())

    def step(self, xg: np.ndarray, r: float) -> tuple[float, np.ndarray]:
        """One step: command u_d (V) and the next internal state, for torque reference r (N m)."""
        u_d = -float(self.K1 @ xg) + self.K_r * r
        return u_d, self.Agd @ xg + self.Bgd * u_d


def csp_weight(e_deg: float, mode: float, delta_h: float, hysteresis: float) -> float:
    """Exact switching policy (seed Eq. 34) with an optional hysteresis band.

    Fine tracking (weight 1) when |e| <= delta_h, or, when the previous step was in fine
    tracking, while |e| <= delta_h + hysteresis; else the transient P command (weight 0).

    Parameters
    ----------
    e_deg : float
        Pointing error, deg.
    mode : float
        Weight of the previous step (0 or 1).
    delta_h, hysteresis : float
        Threshold and band, deg.

    Returns
    -------
    float
        1.0 for fine tracking, 0.0 for the transient controller.
    """
    return 1.0 if abs(e_deg) <= delta_h + hysteresis * mode else 0.0


# ----------------------------------------------------------------------------- loops


@dataclass(frozen=True)
class RefGains:
    """Numbers of the DOB-CPC chain, as plain floats (the reference's own gain type).

    Attributes
    ----------
    K_p : float
        Proportional gain, V/deg.
    k_b, k_f : float
        CSP weights of the feedback and feedforward commands, 1.
    delta_h, hysteresis : float
        CSP threshold and hysteresis band, deg.
    L1, L2 : float
        TD-DOB gains, N m/rad and N m s/rad.
    lam : float
        DOB filter time constant, s.
    Q, R : float
        LQR-DOB weights, 1/(N m)^2 and 1/V^2.
    bumpless : bool
        Set the state-space feedback state at the switch so its output continues u_p.
    feedforward_gain : str
        ``"dc"`` or ``"costate"`` (see :meth:`LqrDob.design`).
    """

    K_p: float = 50.0
    k_b: float = 1.0
    k_f: float = 1.0
    delta_h: float = 0.1
    hysteresis: float = 0.0
    L1: float = 0.0
    L2: float = 802800.0
    lam: float = 0.002
    Q: float = 15.0
    R: float = 1e5
    bumpless: bool = False
    feedforward_gain: str = "dc"


@dataclass(frozen=True)
class StateSpaceFeedback:
    """Discrete feedback xk+ = AK xk + BK e, u_b = CK xk + DK e, with e in deg and u_b in V.

    Attributes
    ----------
    AK : ndarray, (nk, nk)
    BK : ndarray, (nk,)
    CK : ndarray, (nk,)
    DK : float
    """

    AK: np.ndarray
    BK: np.ndarray
    CK: np.ndarray
    DK: float


@dataclass(frozen=True)
class RefTrace:
    """Per-step outputs of a reference run, the same signals as the simulator's Y rows.

    Attributes
    ----------
    theta_A : ndarray, (N,)
        Pointing angle at t_k, rad.
    u_c : ndarray, (N,)
        Applied command, V.
    fine : ndarray, (N,)
        Fine-tracking weight (1 for the P loop, which has no switching).
    sat : ndarray, (N,)
        1 when the unsaturated command exceeded U_COM.
    d_hat, T_do : ndarray, (N,)
        Raw and filtered (used) disturbance estimate, N m.
    u_d, u_b : ndarray, (N,)
        Feedforward and feedback commands, V.
    """

    theta_A: np.ndarray
    u_c: np.ndarray
    fine: np.ndarray
    sat: np.ndarray
    d_hat: np.ndarray
    T_do: np.ndarray
    u_d: np.ndarray
    u_b: np.ndarray


def simulate_p(plant: DiscretePlant, K_p: float, r_rad: float, T_d: np.ndarray) -> np.ndarray:
    """The saturated P loop, u = sat(K_p (r - theta_A) in deg, +-U_COM), in a per-step loop.

    Parameters
    ----------
    plant : DiscretePlant
    K_p : float
        Gain, V/deg.
    r_rad : float
        Reference (a step at t = 0), rad.
    T_d : ndarray, (N,)
        Wind torque held over each step, N m.

    Returns
    -------
    theta_A : ndarray, (N,)
        Pointing angle at t_k, rad.
    """
    Ad, Bu, Bw = plant.Ad, plant.Bu, plant.Bw
    U = plant.U_COM
    T_d = np.asarray(T_d, dtype=float)
    theta = np.empty(T_d.size)
    x = np.zeros(7)
    for k in range(T_d.size):
        theta[k] = x[5]
        u = saturate(p_law((r_rad - x[5]) * RAD2DEG, K_p), U)
        x = Ad @ x + Bu * u + Bw * T_d[k]
    return theta


def simulate_loop(
    controller: str,
    plant: PlantParams,
    gains: RefGains,
    dt: float,
    r_rad: float,
    T_d: np.ndarray,
    feedback: StateSpaceFeedback | None = None,
    nominal: PlantParams | None = None,
    mode_override: float | None = None,
    sat_on: bool = True,
) -> RefTrace:
    """Any of the four loops, step by step, in the simulator's order of evaluation.

    Each step: e = (r - theta_A) deg and u_p = K_p e; the feedback command u_b is the
    state-space output (H-inf) or u_p; the TD-DOB and the LQR-DOB run at every step, with
    u_d computed from the filter state T_do of this step; with CSP the command is
    w (k_b u_b + k_f u_d) + (1 - w) u_p with w from :func:`csp_weight` (or ``mode_override``);
    it is then saturated. While w = 0 the state-space feedback is held at its reset value, 0 or
    (bumpless) CK^+ (u_p - DK e), so that its output continues u_p at the switch.

    Parameters
    ----------
    controller : {"p", "hinf", "p+lqrdob", "hinf+lqrdob"}
    plant : PlantParams
        The simulated plant (its U_COM is the command limit).
    gains : RefGains
    dt : float
        Step, s.
    r_rad : float
        Reference (a step at t = 0), rad.
    T_d : ndarray, (N,)
        Wind torque held over each step, N m.
    feedback : StateSpaceFeedback, optional
        Required for the H-inf loops.
    nominal : PlantParams, optional
        The controllers' model (DOB and LQR-DOB constants); ``plant`` when omitted.
    mode_override : float, optional
        Force the CSP weight to this value at every step.
    sat_on : bool
        Apply the saturation (False leaves the command unclipped; ``sat`` still flags it).

    Returns
    -------
    RefTrace
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; use one of {CONTROLLERS}")
    nom = nominal or plant
    use_ss = controller.startswith("hinf")
    use_ff = controller.endswith("lqrdob")
    use_csp = controller != "p"
    if use_ss and feedback is None:
        raise ValueError("the H-inf loops need a StateSpaceFeedback")
    dp = DiscretePlant.from_params(plant, dt)
    U = plant.U_COM
    T_d = np.asarray(T_d, dtype=float)
    n = T_d.size
    out = {k: np.zeros(n) for k in RefTrace.__dataclass_fields__}

    x = np.zeros(7)
    mode = 0.0
    if use_ss:
        assert feedback is not None
        AK = np.atleast_2d(feedback.AK)
        BK = np.ravel(feedback.BK)
        CK = np.ravel(feedback.CK)
        DK = float(feedback.DK)
        CK_pinv = np.linalg.pinv(CK[None, :])[:, 0]
        xk = np.zeros(AK.shape[0])
    if use_ff:
        dob = TdDob(gains.L1, gains.L2, gains.lam, nom.J_A, nom.D1, nom.K_RDC, nom.N, dt)
        lqr = LqrDob.design(nom, gains.Q, gains.R, dt, gains.feedforward_gain)
        z, T_do, xg = 0.0, 0.0, np.zeros(3)

    for k in range(n):
        theta_m, theta_A, omega_A = x[2], x[5], x[6]
        e = (r_rad - theta_A) * RAD2DEG
        u_p = p_law(e, gains.K_p)
        if use_ss:
            u_b = float(CK @ xk) + DK * e
            xk_run = AK @ xk + BK * e
            xk_reset = (CK_pinv * (u_p - DK * e)) if gains.bumpless else np.zeros_like(xk)
        else:
            u_b = u_p
        if use_ff:
            T_do_now = T_do
            d_hat, z, T_do = dob.step(z, T_do, theta_A, omega_A, theta_m)
            u_d, xg = lqr.step(xg, -T_do_now)
        else:
            d_hat = T_do_now = u_d = 0.0
        if use_csp:
            w = csp_weight(e, mode, gains.delta_h, gains.hysteresis)
            if mode_override is not None:
                w = mode_override
            u_raw = w * (gains.k_b * u_b + gains.k_f * u_d) + (1.0 - w) * u_p
        else:
            w = 1.0
            u_raw = u_p
        u_c = saturate(u_raw, U) if sat_on else u_raw
        if use_ss:
            xk = w * xk_run + (1.0 - w) * xk_reset
        mode = w
        for name, val in (
            ("theta_A", theta_A),
            ("u_c", u_c),
            ("fine", w),
            ("sat", 1.0 if abs(u_raw) > U else 0.0),
            ("d_hat", d_hat),
            ("T_do", T_do_now),
            ("u_d", u_d),
            ("u_b", u_b),
        ):
            out[name][k] = val
        x = dp.Ad @ x + dp.Bu * u_c + dp.Bw * T_d[k]
    return RefTrace(**out)


def p_closed_loop_matrix(plant: DiscretePlant, K_p: float) -> np.ndarray:
    """Discrete closed-loop state matrix of the unsaturated P loop, Ad - Bu K_p (180/pi) C.

    Parameters
    ----------
    plant : DiscretePlant
    K_p : float
        Gain, V/deg.

    Returns
    -------
    ndarray, (7, 7)
    """
    return plant.Ad - K_p * RAD2DEG * np.outer(plant.Bu, plant.C)


def disturbance(n_steps: int, dt: float, seed: int = 7, scale: float = 3000.0) -> np.ndarray:
    """A deterministic test torque: a mean, three sines and a seeded random walk, N m.

    Parameters
    ----------
    n_steps : int
        Number of steps.
    dt : float
        Step, s.
    seed : int
        Seed of the random walk (NumPy ``default_rng``).
    scale : float
        Torque scale, N m (the result stays within a few times this).

    Returns
    -------
    ndarray, (n_steps,)
    """
    t = np.arange(n_steps) * dt
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.standard_normal(n_steps)) * math.sqrt(dt)
    return scale * (
        0.5
        + 0.6 * np.sin(2 * math.pi * 0.13 * t)
        + 0.3 * np.sin(2 * math.pi * 1.7 * t + 0.4)
        + 0.05 * np.sin(2 * math.pi * 13.0 * t + 1.1)
        + 0.4 * walk
    )
