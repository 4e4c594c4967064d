"""The aerodynamic admittance: how much of a gust a dish of finite size feels, and its filter.

Owns Davenport's square-plate admittance, its stored rational fit (in the normalised frequency
x = 2 f sqrt(A) / vbar) with the fit error in dB, and the admittance filter of a wind: the
Davenport form scaled to (vbar, A), a user's rational filter, or none. Must not draw random
numbers or know the plant.

A structure does not feel gusts smaller than itself coherently (Davenport 1961, *Proc. ICE*
19; Simiu & Scanlan, *Wind Effects on Structures*). For a square plate of frontal area A the
admittance is

    chi^2(f) = 1 / (1 + (2 f sqrt(A) / vbar)^(4/3))^2,

0.75 at 0.2 Hz and 5.9e-4 at 13 Hz for the LCT dish (A = 84.95 m^2) at 15 m/s. The toolbox
applies it as a linear, minimum-phase filter to the free-stream gust before the
quasi-steady law: the effective speed v_e = vbar + chi * dv drives T = k_T v_e |v_e|. The
admittance is a statement about spectra; the minimum-phase realisation is the choice that
adds the least delay, and a unit DC gain keeps the mean torque k_T vbar^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.model.wind.rational import LN10, cascade, fit_log_magnitude, log_response_db

ADMITTANCE_KINDS = ("none", "davenport", "rational")
"""``none``: the whole gust acts (the first build's model); ``davenport``: the square-plate
form above; ``rational``: a user's filter, real poles and zeros in Hz, unit DC gain."""

ADMITTANCE_FIT_ORDER = 5
"""Poles of the stored fit (it has one zero fewer)."""

ADMITTANCE_FIT_RANGE = (1e-4, 500.0)
"""Fitted range of x = 2 f sqrt(A) / vbar: 1e-3..50 Hz for vbar 5..30 m/s and A within 30 %
of the dish's 84.95 m^2 lies inside (5e-4..210)."""


def davenport_admittance(f_hz: np.ndarray, mean_speed: float, area: float) -> np.ndarray:
    """Davenport's square-plate admittance chi^2(f), 1.

    Parameters
    ----------
    f_hz : ndarray
        Frequencies, Hz (>= 0).
    mean_speed : float
        vbar, m/s, > 0.
    area : float
        Frontal area A, m^2, > 0.
    """
    x = 2.0 * np.asarray(f_hz, dtype=float) * math.sqrt(area) / mean_speed
    return 1.0 / (1.0 + x ** (4.0 / 3.0)) ** 2


def _shape_db(lx: np.ndarray) -> np.ndarray:
    """``10 log10 chi^2`` against ``ln x``: ``-20 log10(1 + x^(4/3))``, dB."""
    return -20.0 * np.logaddexp(0.0, (4.0 / 3.0) * lx) / LN10


@dataclass(frozen=True)
class AdmittanceFit:
    """Rational fit of the normalised admittance with unit DC gain, in x.

    ``G(s) = prod(1 + s/z_i) / prod(1 + s/p_i)``, ``|G(jx)|^2 ~ 1/(1 + x^(4/3))^2``.

    Attributes
    ----------
    poles : tuple of float
        p_i > 0, ascending, in units of x.
    zeros : tuple of float
        z_i > 0, ascending, in units of x (one fewer than poles).
    x_range : tuple of float
    """

    poles: tuple[float, ...]
    zeros: tuple[float, ...]
    x_range: tuple[float, float] = ADMITTANCE_FIT_RANGE

    def __post_init__(self) -> None:
        if len(self.zeros) != len(self.poles) - 1:
            raise ValueError("an admittance fit has one zero fewer than poles")
        if min(self.poles) <= 0 or (self.zeros and min(self.zeros) <= 0):
            raise ValueError("poles and zeros must be > 0 (stable, minimum phase)")

    def _theta(self) -> np.ndarray:
        return np.log(np.concatenate([[1.0], self.poles, self.zeros]))

    def error_db(self, x: np.ndarray) -> np.ndarray:
        """Fit error ``10 log10(|G(jx)|^2 / chi^2(x))``, dB."""
        lx = np.log(np.asarray(x, dtype=float))
        return log_response_db(self._theta(), lx) - _shape_db(lx)


def refit_admittance(order: int = ADMITTANCE_FIT_ORDER) -> AdmittanceFit:
    """Fit the normalised admittance again (regenerates :data:`ADMITTANCE_FIT`).

    The dB error is minimised in the least-squares sense at 400 log-spaced points of
    :data:`ADMITTANCE_FIT_RANGE`, with the DC gain held at 1, from the best of nine
    deterministic starts (log-spaced poles, zeros a fraction b of the way to the next pole).
    To regenerate the stored constants, run
    ``python -c "from lct_opt.model.wind.admittance import refit_admittance as r; print(r())"``.
    """
    if order < 2:
        raise ValueError("the admittance fit needs order >= 2")
    best: tuple[float, np.ndarray] | None = None
    x = np.geomspace(*ADMITTANCE_FIT_RANGE, 2001)
    for a in (0.3, 0.5, 0.8):
        for b in (0.4, 0.5, 0.6):
            p = np.geomspace(a, ADMITTANCE_FIT_RANGE[1] * 3.0, order)
            z = np.exp(np.log(p[:-1]) + b * np.diff(np.log(p)))
            th = fit_log_magnitude(
                _shape_db,
                np.log(np.concatenate([[1.0], p, z])),
                ADMITTANCE_FIT_RANGE,
                fix_gain=True,
            )
            err = float(np.max(np.abs(log_response_db(th, np.log(x)) - _shape_db(np.log(x)))))
            if best is None or err < best[0]:
                best = (err, th)
    assert best is not None
    th = best[1]
    return AdmittanceFit(
        poles=tuple(float(v) for v in np.sort(np.exp(th[1 : 1 + order]))),
        zeros=tuple(float(v) for v in np.sort(np.exp(th[1 + order :]))),
    )


ADMITTANCE_FIT = AdmittanceFit(
    poles=(
        0.18167808574807984,
        0.7228744095326527,
        6.1217355478259785,
        32.39978441235697,
        189.38665883587785,
    ),
    zeros=(0.21186592470003868, 10.045371771264282, 57.37572478214128, 370.30627273409135),
)
"""The stored fit (from :func:`refit_admittance`): 5 real poles, 4 real zeros, unit DC gain.
Achieved over the whole :data:`ADMITTANCE_FIT_RANGE` (20001 log-spaced points): max |error|
0.108 dB, RMS 0.031 dB (``python -c "from lct_opt.model.wind.admittance import *; import numpy
as np; e = ADMITTANCE_FIT.error_db(np.geomspace(1e-4, 500, 20001)); print(abs(e).max())"``)."""

ADMITTANCE_ERROR_BOUND_DB = 0.12
"""Max |dB error| of the stored fit anywhere in :data:`ADMITTANCE_FIT_RANGE` (achieved
0.108 dB; the bound adds a 0.01 dB margin)."""


@dataclass(frozen=True, eq=False)
class AdmittanceFilter:
    """The admittance of one wind as a filter ``x' = A x + B dv``, ``dv_e = C x``.

    Attributes
    ----------
    kind : str
        One of :data:`ADMITTANCE_KINDS` (never ``none``: no filter is built for it).
    A, B, C : ndarray
        (m, m) lower triangular, 1/s; (m, 1), 1/s; (1, m). Unit DC gain: ``-C A^-1 B = 1``.
    """

    kind: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    @property
    def order(self) -> int:
        return int(self.A.shape[0])

    def transfer(self, f_hz: np.ndarray) -> np.ndarray:
        """Frequency response ``C (j 2 pi f I - A)^-1 B``, 1."""
        w = 2.0 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
        n = self.order
        M = 1j * w[:, None, None] * np.eye(n) - self.A
        X = np.linalg.solve(M, np.broadcast_to(self.B, (w.size, n, 1)))
        return (self.C @ X)[:, 0, 0]


def _check_rational(poles_hz: tuple[float, ...], zeros_hz: tuple[float, ...]) -> None:
    ok = (
        len(poles_hz) >= 1
        and len(zeros_hz) == len(poles_hz) - 1
        and all(math.isfinite(v) and v > 0 for v in (*poles_hz, *zeros_hz))
    )
    if not ok:
        raise ConfigError(
            None,
            "wind.admittance",
            f"a rational admittance needs n real poles and n - 1 real zeros > 0 Hz, got "
            f"poles {list(poles_hz)} and zeros {list(zeros_hz)}",
            "give poles_hz and zeros_hz (corner frequencies, Hz) with one zero fewer",
        )


def admittance_filter(
    kind: str,
    mean_speed: float,
    area: float,
    poles_hz: tuple[float, ...] = (),
    zeros_hz: tuple[float, ...] = (),
    fit: AdmittanceFit | None = None,
) -> AdmittanceFilter | None:
    """The admittance filter of a wind, or None for ``kind == "none"``.

    ``davenport``: the stored fit with poles ``p_i a`` and zeros ``z_i a`` rad/s, where
    ``a = 2 pi vbar / (2 sqrt(A))`` turns x into rad/s. ``rational``: the user's corner
    frequencies (Hz), independent of the wind.

    Raises
    ------
    ConfigError
        For an unknown kind, a non-positive speed or area, or a malformed rational filter.
    """
    if kind not in ADMITTANCE_KINDS:
        raise ConfigError(
            None,
            "wind.admittance.kind",
            f"unknown admittance {kind!r}",
            f"use one of {', '.join(ADMITTANCE_KINDS)}",
        )
    if kind == "none":
        return None
    if kind == "rational":
        _check_rational(tuple(poles_hz), tuple(zeros_hz))
        p = 2.0 * math.pi * np.sort(np.asarray(poles_hz, dtype=float))
        z = 2.0 * math.pi * np.sort(np.asarray(zeros_hz, dtype=float))
    else:
        if not (math.isfinite(mean_speed) and mean_speed > 0 and math.isfinite(area) and area > 0):
            raise ConfigError(
                None,
                "wind.area",
                f"the admittance needs vbar > 0 and A > 0, got {mean_speed!r} m/s and {area!r} m^2",
                "give a positive mean speed and area",
            )
        f = fit or ADMITTANCE_FIT
        a = 2.0 * math.pi * mean_speed / (2.0 * math.sqrt(area))
        p = a * np.asarray(f.poles)
        z = a * np.asarray(f.zeros)
    A, B, C = cascade(1.0, p, z)
    return AdmittanceFilter(kind, A, B, C)
