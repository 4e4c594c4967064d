"""Frequency-domain views of the discrete fine-tracking loop: S, T, T_d -> e, margins, DOB.

Owns evaluating the discrete loop on the unit circle, the loop margins (with refinement of
every crossing), the DOB estimation bandwidth and the Bode figure. Must not simulate or
change the loop: the matrices come from :func:`lct_opt.linearize.discrete_loop`.

Conventions
-----------
The loop is broken at the plant input u_c. With the controller
``K(z) = C_c (zI - A_c)^{-1} B_c + D_c`` (measurements y = [theta_A, omega_A, theta_m] to u_c)
and the plant ``P_y(z) = C_y (zI - A_d)^{-1} B_u`` (u_c to y), the loop gain is

.. math::

    L(z) = -K(z) P_y(z), \\qquad S = \\frac{1}{1 + L}, \\qquad T = \\frac{L}{1 + L},

evaluated at ``z = exp(j omega dt)`` for ``0 < omega <= pi/dt`` (Nyquist). Margins follow
``control.stability_margins``: the gain margin ``1/|L|`` at each crossing of the negative real
axis, the phase margin ``mod(arg L, 360 deg) - 180 deg`` at each unit-gain crossing, the
reported pair being the gain margin closest to 1 (in log) and the phase margin smallest in
magnitude. The modulus margin is ``1 / max |S| = min |1 + L|``.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg
from scipy.optimize import brentq, minimize_scalar

from lct_opt.atomic import atomic_write_text

__all__ = [
    "DobBandwidth",
    "FrequencyAnalysis",
    "Margins",
    "analyze_controller",
    "dob_bandwidth_analytic",
    "frequency_grid",
    "loop_margins",
    "plot_frequency",
    "state_space_response",
    "write_frequency_report",
]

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
    out = []
    for M in mats:
        if M.size == 0:
            continue
        ev = np.linalg.eigvals(M)
        ang = np.abs(np.angle(ev)) / dt
        out.extend(ang[(ang > 0) & (np.abs(ev) > 1e-12)])
    return np.asarray(out)


def frequency_grid(dt: float, resonances: Sequence[float] = (), n: int = N_GRID) -> np.ndarray:
    """Log grid from :data:`OMEGA_MIN` to just below Nyquist, refined near resonances.

    Parameters
    ----------
    dt : float
        Step, s.
    resonances : sequence of float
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


# ------------------------------------------------------------------------------- margins


@dataclass(frozen=True)
class Margins:
    """Stability margins of a discrete loop L(e^{j omega dt}).

    Attributes
    ----------
    gain_margin : float
        Reported gain margin ``1/|L|`` at a phase crossover, 1 (inf without any).
    phase_crossover : float
        Its frequency, rad/s (NaN without any).
    phase_margin : float
        Reported phase margin, deg (inf without any gain crossover).
    gain_crossover : float
        Its frequency, rad/s (NaN without any).
    first_gain_crossover : float
        Lowest unit-gain crossing, rad/s: the loop's bandwidth (NaN without any).
    first_phase_margin : float
        Phase margin at the lowest crossing, deg (inf without any). With a lightly damped
        mode above 0 dB (the P loop near 13 Hz) the reported ``phase_margin`` may sit at a
        crossing on the resonance, where a negative value does not mean instability.
    modulus_margin : float
        ``min |1 + L| = 1 / max |S|``, 1.
    modulus_frequency : float
        Where it is reached, rad/s.
    gain_margins, phase_crossovers : tuple of float
        Every crossing of the negative real axis: 1/|L| (1) and frequency (rad/s), ascending.
    phase_margins, gain_crossovers : tuple of float
        Every unit-gain crossing: phase margin (deg) and frequency (rad/s), ascending.
    """

    gain_margin: float
    phase_crossover: float
    phase_margin: float
    gain_crossover: float
    first_gain_crossover: float
    first_phase_margin: float
    modulus_margin: float
    modulus_frequency: float
    gain_margins: tuple[float, ...]
    phase_crossovers: tuple[float, ...]
    phase_margins: tuple[float, ...]
    gain_crossovers: tuple[float, ...]

    @property
    def gain_margin_db(self) -> float:
        """``20 log10(gain_margin)``, dB."""
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf


def _phase_margin(Lw: complex) -> float:
    return float(np.remainder(np.degrees(np.angle(Lw)), 360.0) - 180.0)


def loop_margins(L: Callable[[np.ndarray], np.ndarray], dt: float, omega: np.ndarray) -> Margins:
    """Margins of a scalar discrete loop from its frequency response, crossings refined.

    Every sign change of ``log|L|`` (gain crossings) and of ``Im L`` with ``Re L < 0``
    (phase crossings) between neighbouring grid points is refined by Brent's method to
    machine precision in omega; the Nyquist point ``z = -1`` (where L is real) is checked
    separately. The minimum of ``|1 + L|`` is refined by bounded scalar minimisation around
    the grid minimum.

    Parameters
    ----------
    L : callable
        ``L(omega)`` for an array of frequencies (rad/s), complex, same shape.
    dt : float
        Step, s.
    omega : ndarray, (m,)
        Ascending grid in ``(0, pi/dt)``, rad/s.

    Returns
    -------
    Margins
    """
    w = np.asarray(omega, dtype=float)
    Lw = L(w)

    def one(x: float) -> complex:
        return complex(L(np.array([x]))[0])

    gc: list[float] = []
    lg = np.log(np.abs(Lw))
    for i in np.flatnonzero(np.sign(lg[:-1]) * np.sign(lg[1:]) < 0):
        gc.append(brentq(lambda x: math.log(abs(one(x))), w[i], w[i + 1], xtol=1e-14, rtol=1e-15))
    pc: list[float] = []
    im = Lw.imag
    for i in np.flatnonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0):
        x = brentq(lambda x: one(x).imag, w[i], w[i + 1], xtol=1e-14, rtol=1e-15)
        if one(x).real < 0:
            pc.append(x)
    w_nyq = math.pi / dt
    L_nyq = one(w_nyq)
    if L_nyq.real < 0 and abs(L_nyq.imag) <= 1e-9 * abs(L_nyq):
        pc.append(w_nyq)
    gms = [1.0 / abs(one(x)) for x in pc]
    pms = [_phase_margin(one(x)) for x in gc]

    dist = np.abs(1.0 + Lw)
    k = int(np.argmin(dist))
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
    w_ms, d_ms = float(w[k]), float(dist[k])
    if hi > lo:
        res = minimize_scalar(
            lambda t: abs(1.0 + one(math.exp(t))),
            bounds=(math.log(lo), math.log(hi)),
            method="bounded",
            options={"xatol": 1e-12},
        )
        if res.fun < d_ms:
            w_ms, d_ms = float(math.exp(res.x)), float(res.fun)
    d_nyq = abs(1.0 + L_nyq)
    if d_nyq < d_ms:
        w_ms, d_ms = w_nyq, d_nyq

    if gms:
        j = int(np.argmin(np.abs(np.log(gms))))
        gm, wpc = gms[j], pc[j]
    else:
        gm, wpc = math.inf, math.nan
    if pms:
        j = int(np.argmin(np.abs(pms)))
        pm, wgc = pms[j], gc[j]
    else:
        pm, wgc = math.inf, math.nan
    return Margins(
        gain_margin=float(gm),
        phase_crossover=float(wpc),
        phase_margin=float(pm),
        gain_crossover=float(wgc),
        first_gain_crossover=float(gc[0]) if gc else math.nan,
        first_phase_margin=float(pms[0]) if pms else math.inf,
        modulus_margin=d_ms,
        modulus_frequency=w_ms,
        gain_margins=tuple(float(g) for g in gms),
        phase_crossovers=tuple(float(x) for x in pc),
        phase_margins=tuple(float(p) for p in pms),
        gain_crossovers=tuple(float(x) for x in gc),
    )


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

    def summary(self) -> dict[str, float | str | bool | None | list[float]]:
        """JSON-ready numbers (frequencies in rad/s and Hz, margins, DOB bandwidths)."""
        m = self.margins
        hz = 1.0 / (2.0 * math.pi)
        out: dict = {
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
            "modulus_margin": m.modulus_margin,
            "max_sensitivity_db": -20.0 * math.log10(m.modulus_margin),
            "modulus_frequency_hz": m.modulus_frequency * hz,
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
    plant states (lct_opt.closed_loop.LoopStructure); ``d_hat = z + L1 theta_A + L2 omega_A``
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


def analyze_controller(
    setup, model, dt: float = 1e-3, label: str | None = None, omega: np.ndarray | None = None
) -> FrequencyAnalysis:
    """Frequency response, margins and DOB bandwidth of one controller on the nominal plant.

    Parameters
    ----------
    setup : lct_opt.experiment.ControllerSetup
    model : lct_opt.params.ModelData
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
    from lct_opt.linearize import discrete_loop
    from lct_opt.scenario import Scenario

    sc = Scenario("frequency", 0.0, 0.0, 0, dt=dt, horizon=max(20.0, 10 * dt))
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), dt)
    if omega is None:
        omega = frequency_grid(dt, _pole_frequencies([loop.Ad, loop.Ac, loop.A], dt))
    w = np.asarray(omega, dtype=float)
    n_c = loop.Ac.shape[0]

    def Lfun(x: np.ndarray) -> np.ndarray:
        z = np.exp(1j * np.asarray(x, dtype=float) * dt)
        P = state_space_response(loop.Ad, loop.Bu, loop.Cy, np.zeros((3, 1)), z)
        if n_c:
            K = state_space_response(loop.Ac, loop.Bc, loop.Cc, loop.Dc, z)
        else:
            K = np.broadcast_to(loop.Dc.astype(complex), (z.size, *loop.Dc.shape))
        return -(K @ P)[:, 0, 0]

    def Hd(x: np.ndarray, row: np.ndarray) -> np.ndarray:
        z = np.exp(1j * np.asarray(x, dtype=float) * dt)
        return state_space_response(loop.A, loop.Bd, row, np.zeros((1, 1)), z)[:, 0, 0]

    Lw = Lfun(w)
    S = 1.0 / (1.0 + Lw)
    T = Lw * S
    Tde = 1e3 * Hd(w, loop.Ce)
    rho = loop.spectral_radius
    stable = rho < 1.0
    n = loop.A.shape[0]
    I_A = np.eye(n)
    dc = (
        float((1e3 * loop.Ce @ np.linalg.solve(I_A - loop.A, loop.Bd)).item())
        if stable
        else math.nan
    )
    k = int(np.argmax(np.abs(Tde)))
    margins = loop_margins(Lfun, dt, w)
    dob = None
    if setup.structure.feedforward:
        g = setup.gains
        row_dhat, row_tdo = _dob_rows(setup, loop, g)
        a = g.L2 / model.plant.J_A
        if stable:
            dc_tdo = float((row_tdo @ np.linalg.solve(I_A - loop.A, loop.Bd)).item())
            dc_dhat = float((row_dhat @ np.linalg.solve(I_A - loop.A, loop.Bd)).item())
            bw_tdo = _minus_3db(lambda x: Hd(x, row_tdo), dc_tdo, w)
            bw_dhat = _minus_3db(lambda x: Hd(x, row_dhat), dc_dhat, w)
        else:
            dc_tdo, bw_tdo, bw_dhat = math.nan, math.nan, math.nan
        dob = DobBandwidth(
            d_hat_analytic=float(a),
            T_do_analytic=dob_bandwidth_analytic(a, g.lam),
            d_hat_loop=bw_dhat,
            T_do_loop=bw_tdo,
            T_do_dc=dc_tdo,
        )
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


# ------------------------------------------------------------------------ figure, tables


def plot_frequency(
    analyses: Sequence[FrequencyAnalysis], path: str | Path, title: str = ""
) -> Path:
    """Bode magnitudes of S, T and T_d -> e for several loops on one figure (PNG).

    Parameters
    ----------
    analyses : sequence of FrequencyAnalysis
    path : str or Path
        PNG to write (atomically, through :func:`lct_opt.plots.save_figure`).
    title : str
        Figure title.

    Returns
    -------
    Path
    """
    from lct_opt.plots import plt, save_figure

    fig, axes = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    hz = 1.0 / (2.0 * math.pi)
    for an in analyses:
        f = an.omega * hz
        tag = "" if an.stable else " (unstable)"
        ls = "--" if an.controller.endswith("lqrdob") else "-"
        kw = {"lw": 1.0, "ls": ls, "label": an.label + tag}
        axes[0].semilogx(f, 20 * np.log10(np.abs(an.S)), **kw)
        axes[1].semilogx(f, 20 * np.log10(np.abs(an.T)), **kw)
        axes[2].loglog(f, np.abs(an.Td_to_e), **kw)
    if analyses:
        f_nyq = 0.5 / analyses[0].dt
        for ax in axes:
            ax.axvline(f_nyq, color="k", lw=0.6, ls=":")
            ax.grid(alpha=0.3, which="both")
    axes[0].axhline(6.0, color="tab:red", lw=0.6, ls="--", label="|S| = 6 dB (MM 0.5)")
    axes[0].set_ylabel("|S| [dB]")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].set_ylabel("|T| [dB]")
    axes[2].set_ylabel("|T_d -> e| [arcsec / kN m]")
    axes[2].set_xlabel("frequency [Hz]  (dotted: Nyquist)")
    axes[0].set_ylim(-60, 30)
    axes[1].set_ylim(-80, 30)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[0].set_title(title or "Loop broken at the plant input u_c (discrete, nominal model)")
    return save_figure(fig, path)


MARGIN_COLUMNS = (
    ("label", "controller"),
    ("stable", "stable"),
    ("gain_margin", "GM"),
    ("gain_margin_db", "GM [dB]"),
    ("phase_crossover_hz", "f_pc [Hz]"),
    ("phase_margin_deg", "PM [deg]"),
    ("gain_crossover_hz", "f_gc [Hz]"),
    ("first_gain_crossover_hz", "first f_gc [Hz]"),
    ("first_phase_margin_deg", "PM at first f_gc [deg]"),
    ("modulus_margin", "MM"),
    ("max_sensitivity_db", "max|S| [dB]"),
    ("modulus_frequency_hz", "f(max|S|) [Hz]"),
    ("Td_to_e_dc_arcsec_per_kNm", 'T_d->e DC ["/kN m]'),
    ("Td_to_e_peak_arcsec_per_kNm", 'T_d->e peak ["/kN m]'),
    ("Td_to_e_peak_hz", "f(peak) [Hz]"),
    ("dob_T_do_analytic_rad_s", "DOB T_do -3dB analytic [rad/s]"),
    ("dob_T_do_loop_rad_s", "DOB T_do -3dB loop [rad/s]"),
    ("dob_d_hat_loop_rad_s", "DOB d_hat -3dB loop [rad/s]"),
)
"""Columns of the margins table: summary key and header."""


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def margins_table(analyses: Sequence[FrequencyAnalysis]) -> tuple[str, str]:
    """The margins table as (CSV, Markdown) text."""
    rows = [an.summary() for an in analyses]
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(
        [k for k, _ in MARGIN_COLUMNS] + ["all_gain_crossovers_hz", "all_phase_margins_deg"]
    )
    for r in rows:
        wr.writerow(
            [r.get(k) if r.get(k) is not None else "" for k, _ in MARGIN_COLUMNS]
            + [
                " ".join(f"{x:.6g}" for x in r["all_gain_crossovers_hz"]),
                " ".join(f"{x:.6g}" for x in r["all_phase_margins_deg"]),
            ]
        )
    head = "| " + " | ".join(h for _, h in MARGIN_COLUMNS) + " |"
    sep = "|" + "|".join("---" for _ in MARGIN_COLUMNS) + "|"
    lines = [head, sep]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(k)) for k, _ in MARGIN_COLUMNS) + " |")
    lines.append("")
    lines.append("Every unit-gain crossing (Hz) and its phase margin (deg):")
    lines.append("")
    for r in rows:
        pairs = ", ".join(
            f"{f:.4g} Hz: {p:+.1f} deg"
            for f, p in zip(r["all_gain_crossovers_hz"], r["all_phase_margins_deg"], strict=True)
        )
        lines.append(f"- {r['label']}: {pairs or 'none'}")
    return buf.getvalue(), "\n".join(lines) + "\n"


def write_frequency_report(
    analyses: Sequence[FrequencyAnalysis], out_dir: str | Path
) -> list[Path]:
    """Write ``frequency_bode.png``, ``margins.csv`` and ``margins.md`` under ``out_dir``."""
    out = Path(out_dir)
    csv_text, md = margins_table(analyses)
    dt = analyses[0].dt if analyses else 1e-3
    intro = (
        "# Frequency-domain margins of the fine-tracking loops\n\n"
        f"Discrete loop (step {dt:g} s) broken at the plant input u_c, nominal model; "
        "S = 1/(1+L), T = L/(1+L), L = -K(z) P_y(z). Margins as control.stability_margins "
        "(GM closest to 1, PM smallest in magnitude); MM = 1/max|S|. DOB bandwidth: -3 dB "
        "of T_do/T_d, analytic (continuous observer L2/J_A with the lam filter) and from "
        "the discrete closed loop.\n\n"
    )
    return [
        plot_frequency(analyses, out / "frequency_bode.png"),
        atomic_write_text(out / "margins.csv", csv_text),
        atomic_write_text(out / "margins.md", intro + md),
    ]
