"""Loop margins of a discrete loop gain, with every crossing refined.

Owns gain, phase and modulus margins. Must not build loops or plot.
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


def _modulus_margin(
    one: Callable[[float], complex], w: np.ndarray, Lw: np.ndarray, L_nyq: complex, w_nyq: float
) -> tuple[float, float]:
    """``(min |1 + L|, where)`` (1, rad/s): the grid minimum refined in log omega, and Nyquist."""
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
    return d_ms, w_ms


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

    w_nyq = math.pi / dt
    L_nyq = one(w_nyq)
    gc, pc = _crossings(one, w, Lw, L_nyq, w_nyq)
    gms = [1.0 / abs(one(x)) for x in pc]
    pms = [_phase_margin(one(x)) for x in gc]
    d_ms, w_ms = _modulus_margin(one, w, Lw, L_nyq, w_nyq)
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
    )
