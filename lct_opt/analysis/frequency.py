"""Frequency-domain views of the discrete fine-tracking loop: S, T, T_d -> e, DOB bandwidth.

Owns evaluating the discrete loop on the unit circle. Must not simulate, change the loop or
plot.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg
from scipy.optimize import brentq

from lct_opt.analysis.margins import Margins, loop_margins

if TYPE_CHECKING:
    from lct_opt.loop.linearize import DiscreteLoop

N_GRID = 4000
"""Log-spaced grid points from :data:`OMEGA_MIN` to Nyquist, before local refinement."""

OMEGA_MIN = 1e-3
"""Lowest grid frequency, rad/s."""


# ------------------------------------------------------------------ frequency response


def state_space_response(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, z: np.ndarray
) -> np.ndarray:
    """Frequency response ``C (zI - A)^{-1} B + D`` of a discrete system.

    The state basis is balanced (``scipy.linalg.matrix_balance``) before the solves.

    Parameters
    ----------
    A, B, C, D : ndarray
        (n, n), (n, q), (p, n), (p, q).
    z : ndarray of complex, (m,)
        Points, usually ``exp(j omega dt)``.

    Returns
    -------
    ndarray of complex, (m, p, q)
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    z = np.atleast_1d(np.asarray(z, dtype=complex))
    n = A.shape[0] if A.size else 0
    out = np.broadcast_to(D.astype(complex), (z.size, *D.shape)).copy()
    if n == 0:
        return out
    _, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Ab = A * d[None, :] / d[:, None]
    Bb = B / d[:, None]
    Cb = C * d[None, :]
    M = z[:, None, None] * np.eye(n) - Ab
    X = np.linalg.solve(M, np.broadcast_to(Bb.astype(complex), (z.size, *Bb.shape)))
    return out + Cb @ X


def _pole_frequencies(mats: Sequence[np.ndarray], dt: float) -> np.ndarray:
    """Angular frequencies arg(p)/dt (rad/s) of the complex eigenvalues of the given matrices."""
    out: list[float] = []
    for M in mats:
        if M.size == 0:
            continue
        ev = np.linalg.eigvals(M)
        ang = np.abs(np.angle(ev)) / dt
        out.extend(ang[(ang > 0) & (np.abs(ev) > 1e-12)])
    return np.asarray(out)


def frequency_grid(dt: float, resonances: Iterable[float] = (), n: int = N_GRID) -> np.ndarray:
    """Log grid from :data:`OMEGA_MIN` to just below Nyquist, refined near resonances.

    Parameters
    ----------
    dt : float
        Step, s.
    resonances : iterable of float
        Frequencies to refine around (rad/s): 400 extra points within +-10 % of each.
    n : int
        Base log-spaced points.

    Returns
    -------
    ndarray, (m,)
        Sorted, unique frequencies, rad/s, in ``(0, pi/dt)``.
    """
    w_nyq = math.pi / dt
    parts = [np.geomspace(OMEGA_MIN, w_nyq * (1.0 - 1e-9), n)]
    for w in resonances:
        if OMEGA_MIN < w < w_nyq:
            lo, hi = max(OMEGA_MIN, 0.9 * w), min(w_nyq * (1.0 - 1e-9), 1.1 * w)
            parts.append(np.linspace(lo, hi, 400))
    return np.unique(np.concatenate(parts))


# ------------------------------------------------------------------------ DOB bandwidth


def dob_bandwidth_analytic(a: float, lam: float) -> float:
    """-3 dB frequency of ``T_do/T_d = a / ((s + a)(lam s + 1))``, rad/s.

    ``a = L2/J_A`` (rad/s) is the estimation bandwidth of ``d_hat`` on the nominal model
    (lct_opt.controllers.dob) and ``lam`` (s) the output filter time constant. Solving
    ``(omega^2 + a^2)(lam^2 omega^2 + 1) = 2 a^2`` for omega^2:

    ``omega^2 = 2 a^2 / (b + sqrt(b^2 + 4 lam^2 a^2))`` with ``b = 1 + lam^2 a^2``.

    Parameters
    ----------
    a : float
        L2/J_A, rad/s, > 0.
    lam : float
        Filter time constant, s, >= 0 (0: no filter, the result is a).
    """
    if lam == 0.0:
        return float(a)
    b = 1.0 + (lam * a) ** 2
    # the root of lam^2 x^2 + b x - a^2 = 0 in the cancellation-free form
    w2 = 2.0 * a * a / (b + math.sqrt(b * b + 4.0 * (lam * a) ** 2))
    return math.sqrt(w2)


@dataclass(frozen=True)
class DobBandwidth:
    """Estimation bandwidth of the TD-DOB on the nominal model.

    Attributes
    ----------
    d_hat_analytic : float
        ``L2/J_A``, rad/s (-3 dB of d_hat/T_d for the continuous observer, rigid model).
    T_do_analytic : float
        -3 dB of ``T_do/T_d`` for the continuous observer and filter, rad/s
        (:func:`dob_bandwidth_analytic`).
    d_hat_loop : float
        -3 dB of d_hat/T_d in the discrete closed loop with the 7-state plant, rad/s.
    T_do_loop : float
        -3 dB of T_do/T_d in the discrete closed loop, rad/s.
    T_do_dc : float
        DC gain of T_do/T_d in the discrete closed loop, 1 (1 when the estimate is unbiased).
    """

    d_hat_analytic: float
    T_do_analytic: float
    d_hat_loop: float
    T_do_loop: float
    T_do_dc: float


def _minus_3db(H: Callable[[np.ndarray], np.ndarray], dc: float, omega: np.ndarray) -> float:
    """First frequency where |H| falls to |dc|/sqrt(2), refined by Brent; NaN if none."""
    target = abs(dc) / math.sqrt(2.0)
    mag = np.abs(H(omega))
    below = np.flatnonzero(mag < target)
    if below.size == 0:
        return math.nan
    i = int(below[0])
    if i == 0:
        return float(omega[0])
    return float(
        brentq(
            lambda x: abs(complex(H(np.array([x]))[0])) - target,
            omega[i - 1],
            omega[i],
            xtol=1e-14,
            rtol=1e-15,
        )
    )


# --------------------------------------------------------------------------- analysis


@dataclass(frozen=True, eq=False)
class FrequencyAnalysis:
    """Frequency-domain view of one controller's discrete fine-tracking loop.

    Attributes
    ----------
    controller : str
        Controller name (``p``, ``hinf``, ``p+lqrdob``, ``hinf+lqrdob``).
    label : str
        Label for tables and legends.
    dt : float
        Step, s.
    omega : ndarray, (m,)
        Frequencies, rad/s.
    L, S, T : ndarray of complex, (m,)
        Loop gain at the plant input, sensitivity and complementary sensitivity, 1.
    Td_to_e : ndarray of complex, (m,)
        Closed-loop transfer from wind torque to pointing error, arcsec per kN m.
    margins : Margins
    stable : bool
        Closed loop stable (spectral radius < 1).
    spectral_radius : float
        Of the closed-loop transition matrix, 1.
    Td_to_e_dc : float
        DC gain of T_d -> e, arcsec per kN m (signed; NaN when unstable).
    Td_to_e_peak : float
        Max |T_d -> e| on the grid, arcsec per kN m.
    Td_to_e_peak_frequency : float
        Where, rad/s.
    dob : DobBandwidth or None
        For controllers with the DOB feedforward.
    """

    controller: str
    label: str
    dt: float
    omega: np.ndarray
    L: np.ndarray
    S: np.ndarray
    T: np.ndarray
    Td_to_e: np.ndarray
    margins: Margins
    stable: bool
    spectral_radius: float
    Td_to_e_dc: float
    Td_to_e_peak: float
    Td_to_e_peak_frequency: float
    dob: DobBandwidth | None

    def summary(self) -> dict[str, Any]:
        """JSON-ready numbers (frequencies in rad/s and Hz, margins, DOB bandwidths)."""
        m = self.margins
        hz = 1.0 / (2.0 * math.pi)
        out: dict[str, Any] = {
            "controller": self.controller,
            "label": self.label,
            "stable": self.stable,
            "spectral_radius": self.spectral_radius,
            "gain_margin": m.gain_margin,
            "gain_margin_db": m.gain_margin_db,
            "phase_crossover_rad_s": m.phase_crossover,
            "phase_crossover_hz": m.phase_crossover * hz,
            "phase_margin_deg": m.phase_margin,
            "gain_crossover_rad_s": m.gain_crossover,
            "gain_crossover_hz": m.gain_crossover * hz,
            "first_gain_crossover_rad_s": m.first_gain_crossover,
            "first_gain_crossover_hz": m.first_gain_crossover * hz,
            "first_phase_margin_deg": m.first_phase_margin,
            "first_gain_margin": m.first_gain_margin,
            "first_gain_margin_db": m.first_gain_margin_db,
            "first_phase_crossover_hz": m.first_phase_crossover * hz,
            "modulus_margin": m.modulus_margin,
            "max_sensitivity_db": -20.0 * math.log10(m.modulus_margin),
            "modulus_frequency_hz": m.modulus_frequency * hz,
            "disk_margin": m.disk_margin,
            "disk_gain_margin_db": m.disk_gain_margin_db,
            "disk_phase_margin_deg": m.disk_phase_margin,
            "disk_frequency_hz": m.disk_frequency * hz,
            "delay_margin_s": m.delay_margin,
            "delay_margin_steps": m.delay_margin / self.dt,
            "delay_margin_crossover_hz": m.delay_margin_frequency * hz,
            "all_gain_margins": list(m.gain_margins),
            "all_phase_crossovers_hz": [x * hz for x in m.phase_crossovers],
            "all_phase_margins_deg": list(m.phase_margins),
            "all_gain_crossovers_hz": [x * hz for x in m.gain_crossovers],
            "Td_to_e_dc_arcsec_per_kNm": self.Td_to_e_dc,
            "Td_to_e_peak_arcsec_per_kNm": self.Td_to_e_peak,
            "Td_to_e_peak_hz": self.Td_to_e_peak_frequency * hz,
        }
        if self.dob is not None:
            out.update(
                {
                    "dob_d_hat_analytic_rad_s": self.dob.d_hat_analytic,
                    "dob_T_do_analytic_rad_s": self.dob.T_do_analytic,
                    "dob_d_hat_loop_rad_s": self.dob.d_hat_loop,
                    "dob_T_do_loop_rad_s": self.dob.T_do_loop,
                    "dob_T_do_dc": self.dob.T_do_dc,
                }
            )
        return out


def _dob_rows(setup, loop, gains) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop output rows of d_hat and T_do (N m per state).

    The controller's active states are ``[xK (H-inf only), z, T_do, xg(3)]`` after the 7
    plant states (lct_opt.loop.structure.LoopStructure); ``d_hat = z + L1 theta_A + L2 omega_A``
    (lct_opt.controllers.dob).
    """
    n = loop.A.shape[0]
    i_z = 7 + (setup.structure.nk if setup.structure.feedback == "ss" else 0)
    row_tdo = np.zeros((1, n))
    row_tdo[0, i_z + 1] = 1.0
    row_dhat = np.zeros((1, n))
    row_dhat[0, i_z] = 1.0
    row_dhat[0, :7] += gains.L1 * loop.Cy[0] + gains.L2 * loop.Cy[1]
    return row_dhat, row_tdo


@dataclass(frozen=True, eq=False)
class _LoopResponse:
    """Frequency responses of one discrete fine-tracking loop at frequencies x (rad/s)."""

    loop: DiscreteLoop
    dt: float

    def _z(self, x: np.ndarray) -> np.ndarray:
        return np.exp(1j * np.asarray(x, dtype=float) * self.dt)

    def loop_gain(self, x: np.ndarray) -> np.ndarray:
        """``L = -K(z) P_y(z)``, broken at the plant input u_c, 1."""
        loop, z = self.loop, self._z(x)
        P = state_space_response(loop.Ad, loop.Bu, loop.Cy, np.zeros((3, 1)), z)
        if loop.Ac.shape[0]:
            K = state_space_response(loop.Ac, loop.Bc, loop.Cc, loop.Dc, z)
        else:
            K = np.broadcast_to(loop.Dc.astype(complex), (z.size, *loop.Dc.shape))
        return -(K @ P)[:, 0, 0]

    def from_torque(self, x: np.ndarray, row: np.ndarray) -> np.ndarray:
        """Closed-loop transfer from wind torque to the output ``row @ state``, per N m."""
        loop = self.loop
        return state_space_response(loop.A, loop.Bd, row, np.zeros((1, 1)), self._z(x))[:, 0, 0]


def _dc_from_torque(loop: DiscreteLoop, row: np.ndarray) -> float:
    """DC gain from wind torque to ``row @ state`` of a stable closed loop, per N m."""
    I_A = np.eye(loop.A.shape[0])
    return float((row @ np.linalg.solve(I_A - loop.A, loop.Bd)).item())


def _dob_bandwidth(
    setup, model, response: _LoopResponse, omega: np.ndarray, stable: bool
) -> DobBandwidth:
    """Analytic and closed-loop -3 dB bandwidths of the DOB estimate (NaN when unstable)."""
    g = setup.gains
    loop = response.loop
    row_dhat, row_tdo = _dob_rows(setup, loop, g)
    a = g.L2 / model.plant.J_A
    if stable:
        dc_tdo = _dc_from_torque(loop, row_tdo)
        dc_dhat = _dc_from_torque(loop, row_dhat)
        bw_tdo = _minus_3db(lambda x: response.from_torque(x, row_tdo), dc_tdo, omega)
        bw_dhat = _minus_3db(lambda x: response.from_torque(x, row_dhat), dc_dhat, omega)
    else:
        dc_tdo, bw_tdo, bw_dhat = math.nan, math.nan, math.nan
    return DobBandwidth(
        d_hat_analytic=float(a),
        T_do_analytic=dob_bandwidth_analytic(a, g.lam),
        d_hat_loop=bw_dhat,
        T_do_loop=bw_tdo,
        T_do_dc=dc_tdo,
    )


def analyze_controller(
    setup, model, dt: float = 1e-3, label: str | None = None, omega: np.ndarray | None = None
) -> FrequencyAnalysis:
    """Frequency response, margins and DOB bandwidth of one controller on the nominal plant.

    Parameters
    ----------
    setup : lct_opt.loop.setup.ControllerSetup
    model : lct_opt.model.params.ModelData
    dt : float
        Controller and plant step, s.
    label : str, optional
        Defaults to the controller name.
    omega : ndarray, optional
        Frequency grid, rad/s; by default :func:`frequency_grid` refined around the loop's
        resonances.

    Returns
    -------
    FrequencyAnalysis
    """
    from lct_opt.loop.linearize import discrete_loop
    from lct_opt.model.scenario import Scenario

    sc = Scenario("frequency", 0.0, 0.0, 0, dt=dt, horizon=max(20.0, 10 * dt))
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), dt)
    if omega is None:
        omega = frequency_grid(dt, _pole_frequencies([loop.Ad, loop.Ac, loop.A], dt))
    w = np.asarray(omega, dtype=float)
    response = _LoopResponse(loop, dt)
    Lw = response.loop_gain(w)
    S = 1.0 / (1.0 + Lw)
    T = Lw * S
    Tde = 1e3 * response.from_torque(w, loop.Ce)
    rho = loop.spectral_radius
    stable = rho < 1.0
    dc = _dc_from_torque(loop, 1e3 * loop.Ce) if stable else math.nan
    k = int(np.argmax(np.abs(Tde)))
    margins = loop_margins(response.loop_gain, dt, w)
    dob = _dob_bandwidth(setup, model, response, w, stable) if setup.structure.feedforward else None
    return FrequencyAnalysis(
        controller=setup.name,
        label=label or setup.name,
        dt=dt,
        omega=w,
        L=Lw,
        S=S,
        T=T,
        Td_to_e=Tde,
        margins=margins,
        stable=bool(stable),
        spectral_radius=float(rho),
        Td_to_e_dc=dc,
        Td_to_e_peak=float(np.abs(Tde[k])),
        Td_to_e_peak_frequency=float(w[k]),
        dob=dob,
    )
