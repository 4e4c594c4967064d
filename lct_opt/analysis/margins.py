"""Loop margins of a discrete loop gain, with every crossing refined.

Owns gain, phase, modulus, delay and disk margins. Must not build loops or plot.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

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
    delay_margin : float
        The smallest extra loop delay that puts L e^{-j omega tau} through -1, s: the minimum
        over the unit-gain crossings omega_i of ``(PM_i mod 360 deg) / omega_i`` (inf
        without any crossing). Meaningful for a stable closed loop.
    delay_margin_frequency : float
        The crossing that sets it, rad/s (NaN without any).
    disk_margin : float
        Balanced (skew 0) disk margin ``alpha = 1 / max |S - 1/2| = min 2 |1 + L| / |1 - L|``,
        1: the loop stays stable for every simultaneous gain and phase change
        ``f = (1 + delta/2) / (1 - delta/2)`` with ``|delta| < alpha`` (Seiler, Packard and
        Gahinet, 2020).
    disk_frequency : float
        Where it is reached, rad/s.
    first_gain_margin : float
        Gain margin at the lowest phase crossover, 1 (inf without any).
    first_phase_crossover : float
        That crossover, rad/s (NaN without any).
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
    delay_margin: float = math.nan
    delay_margin_frequency: float = math.nan
    disk_margin: float = math.nan
    disk_frequency: float = math.nan
    first_gain_margin: float = math.nan
    first_phase_crossover: float = math.nan

    @property
    def gain_margin_db(self) -> float:
        """``20 log10(gain_margin)``, dB."""
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    @property
    def first_gain_margin_db(self) -> float:
        """``20 log10(first_gain_margin)``, dB."""
        g = self.first_gain_margin
        return 20.0 * math.log10(g) if g > 0 else -math.inf

    @property
    def disk_gain_margin(self) -> float:
        """Gain factor the disk margin guarantees, ``(1 + alpha/2) / (1 - alpha/2)``, 1
        (inf for alpha >= 2); the loop also tolerates the reciprocal."""
        a = 0.5 * self.disk_margin
        return math.inf if a >= 1.0 else (1.0 + a) / (1.0 - a)

    @property
    def disk_gain_margin_db(self) -> float:
        """``20 log10(disk_gain_margin)``, dB."""
        return 20.0 * math.log10(self.disk_gain_margin)

    @property
    def disk_phase_margin(self) -> float:
        """Phase change the disk margin guarantees, ``2 atan(alpha/2)``, deg."""
        return math.degrees(2.0 * math.atan(0.5 * self.disk_margin))


def _phase_margin(Lw: complex) -> float:
    return float(np.remainder(np.degrees(np.angle(Lw)), 360.0) - 180.0)


def _crossings(
    one: Callable[[float], complex], w: np.ndarray, Lw: np.ndarray, L_nyq: complex, w_nyq: float
) -> tuple[list[float], list[float]]:
    """Unit-gain crossings and negative-real-axis crossings, rad/s, each refined by Brent.

    The Nyquist point ``z = -1`` counts as a phase crossing when L is real and negative there.
    """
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
    if L_nyq.real < 0 and abs(L_nyq.imag) <= 1e-9 * abs(L_nyq):
        pc.append(w_nyq)
    return gc, pc


def _refined_minimum(
    g: Callable[[complex], float],
    vals: np.ndarray,
    one: Callable[[float], complex],
    w: np.ndarray,
    L_nyq: complex,
    w_nyq: float,
) -> tuple[float, float]:
    """``(min g(L), where)`` (rad/s): the grid minimum of ``vals = g(L(w))`` refined in log
    omega by bounded scalar minimisation, and the Nyquist point."""
    k = int(np.argmin(vals))
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
    w_ms, d_ms = float(w[k]), float(vals[k])
    if hi > lo:
        res = minimize_scalar(
            lambda t: g(one(math.exp(t))),
            bounds=(math.log(lo), math.log(hi)),
            method="bounded",
            options={"xatol": 1e-12},
        )
        if res.fun < d_ms:
            w_ms, d_ms = float(math.exp(res.x)), float(res.fun)
    d_nyq = g(L_nyq)
    if d_nyq < d_ms:
        w_ms, d_ms = w_nyq, d_nyq
    return d_ms, w_ms


def _modulus_margin(
    one: Callable[[float], complex], w: np.ndarray, Lw: np.ndarray, L_nyq: complex, w_nyq: float
) -> tuple[float, float]:
    """``(min |1 + L|, where)`` (1, rad/s): the grid minimum refined in log omega, and Nyquist."""
    return _refined_minimum(lambda x: abs(1.0 + x), np.abs(1.0 + Lw), one, w, L_nyq, w_nyq)


def _disk_distance(x: complex) -> float:
    """``2 |1 + L| / |1 - L| = 1 / |S - 1/2|`` at one point (inf where L = 1)."""
    den = abs(1.0 - x)
    return math.inf if den == 0.0 else 2.0 * abs(1.0 + x) / den


def _disk_margin(
    one: Callable[[float], complex], w: np.ndarray, Lw: np.ndarray, L_nyq: complex, w_nyq: float
) -> tuple[float, float]:
    """``(balanced disk margin, where)`` (1, rad/s), refined like the modulus margin."""
    with np.errstate(divide="ignore"):
        vals = 2.0 * np.abs(1.0 + Lw) / np.abs(1.0 - Lw)
    return _refined_minimum(_disk_distance, vals, one, w, L_nyq, w_nyq)


def delay_margin(phase_margins_deg, crossovers) -> tuple[float, float]:
    """The smallest extra delay that rotates a unit-gain crossing onto -1.

    A delay tau multiplies the loop by ``exp(-j omega tau)``: at a crossing omega_i the
    point ``L(omega_i)`` (on the unit circle) reaches -1 once it has turned by
    ``PM_i mod 360 deg``, so ``tau_i = (PM_i mod 360) [rad] / omega_i``.

    Parameters
    ----------
    phase_margins_deg : sequence of float
        Phase margin at each crossing, deg.
    crossovers : sequence of float
        The crossings, rad/s (> 0).

    Returns
    -------
    (tau, omega)
        The delay margin, s (inf without any crossing), and the crossing that sets it, rad/s.
    """
    best, where = math.inf, math.nan
    for pm, w in zip(phase_margins_deg, crossovers, strict=True):
        tau = math.radians(float(np.remainder(pm, 360.0))) / w
        if tau < best:
            best, where = tau, float(w)
    return best, where


def _closest(
    margins: list[float],
    crossings: list[float],
    distance: Callable[[list[float]], np.ndarray],
    none: float,
) -> tuple[float, float]:
    """The margin nearest to critical by ``distance`` and its crossing; ``(none, NaN)`` if none."""
    if not margins:
        return none, math.nan
    j = int(np.argmin(distance(margins)))
    return margins[j], crossings[j]


def loop_margins(L: Callable[[np.ndarray], np.ndarray], dt: float, omega: np.ndarray) -> Margins:
    """Margins of a scalar discrete loop from its frequency response, crossings refined.

    Every sign change of ``log|L|`` (gain crossings) and of ``Im L`` with ``Re L < 0``
    (phase crossings) between neighbouring grid points is refined by Brent's method to
    machine precision in omega; the Nyquist point ``z = -1`` (where L is real) is checked
    separately. The minima of ``|1 + L|`` (modulus margin) and of ``2 |1 + L| / |1 - L|``
    (disk margin) are refined by bounded scalar minimisation around the grid minimum. The
    delay margin follows from the crossings (:func:`delay_margin`).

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

    w_nyq = math.pi / dt
    L_nyq = one(w_nyq)
    gc, pc = _crossings(one, w, Lw, L_nyq, w_nyq)
    gms = [1.0 / abs(one(x)) for x in pc]
    pms = [_phase_margin(one(x)) for x in gc]
    d_ms, w_ms = _modulus_margin(one, w, Lw, L_nyq, w_nyq)
    dm, w_dm = _disk_margin(one, w, Lw, L_nyq, w_nyq)
    tau, w_tau = delay_margin(pms, gc)
    gm, wpc = _closest(gms, pc, lambda m: np.abs(np.log(m)), math.inf)
    pm, wgc = _closest(pms, gc, np.abs, math.inf)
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
        delay_margin=float(tau),
        delay_margin_frequency=float(w_tau),
        disk_margin=float(dm),
        disk_frequency=float(w_dm),
        first_gain_margin=float(gms[0]) if gms else math.inf,
        first_phase_crossover=float(pc[0]) if pc else math.nan,
    )
