"""The Davenport gust spectrum and its rational fit (seed §4.1).

Owns the spectrum S_v(f) and the normalised rational fit with its error in dB. Must not
realise gusts, know the plant or the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lct_opt.model.wind.rational import LN10, fit_log_magnitude, log_response_db

# ----------------------------------------------------------------------------- the spectrum


def davenport_psd(
    f_hz: np.ndarray | float, mean_speed: float, L_u: float, kappa: float
) -> np.ndarray:
    """One-sided Davenport PSD of the gust speed.

    .. math::

        S_v(f) = \\frac{4 \\kappa \\bar v^2 x^2}{f (1 + x^2)^{4/3}}, \\qquad
        x = \\frac{L_u f}{\\bar v}

    Its integral over ``0 < f < inf`` is ``6 kappa vbar^2`` (m/s)^2.

    Parameters
    ----------
    f_hz : float or ndarray, any shape
        Frequency, Hz, > 0.
    mean_speed : float
        Mean wind speed vbar, m/s, > 0.
    L_u : float
        Davenport length scale, m, > 0.
    kappa : float
        Surface drag coefficient, 1, > 0.

    Returns
    -------
    ndarray, same shape as ``f_hz``
        ``S_v(f)``, (m/s)^2/Hz.
    """
    f = np.asarray(f_hz, dtype=float)
    x = L_u * f / mean_speed
    return 4.0 * kappa * mean_speed**2 * x**2 / (f * (1.0 + x**2) ** (4.0 / 3.0))


def davenport_band_variance(
    f_lo: float, f_hi: float, mean_speed: float, L_u: float, kappa: float
) -> float:
    """Closed-form integral of :func:`davenport_psd` over a band.

    ``6 kappa vbar^2 [(1 + x_lo^2)^(-1/3) - (1 + x_hi^2)^(-1/3)]`` with ``x = L_u f / vbar``.

    Parameters
    ----------
    f_lo, f_hi : float
        Band, Hz (``f_lo = 0`` and ``f_hi = inf`` allowed).
    mean_speed : float
        vbar, m/s.
    L_u : float
        Length scale, m.
    kappa : float
        Surface drag coefficient, 1.

    Returns
    -------
    float
        Gust variance in the band, (m/s)^2.
    """
    x1, x2 = L_u * f_lo / mean_speed, L_u * f_hi / mean_speed
    return 6.0 * kappa * mean_speed**2 * ((1.0 + x1**2) ** (-1 / 3) - (1.0 + x2**2) ** (-1 / 3))


# ------------------------------------------------------------------- the normalised fit

FIT_ORDER = 6
"""Number of poles of the rational fit (it has ``FIT_ORDER - 1`` zeros: relative degree 1)."""

NORMALIZED_FIT_RANGE = (1e-3 * 100.0 / 30.0, 50.0 * 5000.0 / 5.0)
"""Fit range in x = L_u f / vbar, 1: 1e-3..50 Hz for vbar in 5..30 m/s and L_u in 100..5000 m."""

_FIT_POINTS = 400
"""Log-spaced points of the least-squares fit over :data:`NORMALIZED_FIT_RANGE`."""


@dataclass(frozen=True)
class DavenportFit:
    """Rational fit of the normalised Davenport shape, in the frequency variable x.

    .. math::

        G(s) = K \\frac{\\prod_{i=1}^{n-1} (1 + s / z_i)}{\\prod_{i=1}^{n} (1 + s / p_i)},
        \\qquad |G(j x)|^2 \\approx h(x) = \\frac{x}{(1 + x^2)^{4/3}}

    ``h(x) = S_v(f) / (4 kappa vbar L_u)`` is the Davenport PSD made dimensionless; it depends
    on x only (equivalently ``f S_v(f) / (4 kappa vbar^2) = x h(x)``). Poles ``-p_i`` and
    zeros ``-z_i`` are real and negative (stable, minimum phase).

    Attributes
    ----------
    gain : float
        K, 1.
    poles : tuple of float
        p_i > 0, ascending, in units of x.
    zeros : tuple of float
        z_i > 0, ascending, in units of x.
    x_range : tuple of float
        The fitted range of x, 1.
    """

    gain: float
    poles: tuple[float, ...]
    zeros: tuple[float, ...]
    x_range: tuple[float, float] = NORMALIZED_FIT_RANGE

    def __post_init__(self) -> None:
        if len(self.zeros) != len(self.poles) - 1:
            raise ValueError("a Davenport fit has one zero fewer than poles")
        if self.gain <= 0 or min(self.poles) <= 0 or min(self.zeros) <= 0:
            raise ValueError("gain, poles and zeros must be > 0 (stable, minimum phase)")

    def response_db(self, x: np.ndarray) -> np.ndarray:
        """``10 log10 |G(j x)|^2``, dB, for x (1) of any shape."""
        return log_response_db(self._theta(), np.log(np.asarray(x, dtype=float)))

    def error_db(self, x: np.ndarray) -> np.ndarray:
        """Fit error ``10 log10(|G(jx)|^2 / h(x))``, dB, for x (1) of any shape."""
        lx = np.log(np.asarray(x, dtype=float))
        return log_response_db(self._theta(), lx) - _log_shape_db(lx)

    def _theta(self) -> np.ndarray:
        return np.log(np.concatenate([[self.gain], self.poles, self.zeros]))


def _log_shape_db(lx: np.ndarray) -> np.ndarray:
    """``10 log10 h(x)`` for ``lx = ln x``, dB."""
    return (lx - (4.0 / 3.0) * np.logaddexp(0.0, 2.0 * lx)) * (10.0 / LN10)


def _fit_initial_guess(order: int, x_lo: float, x_hi: float) -> np.ndarray:
    """Deterministic start of the fit: one zero-pole pair below the peak, a pole at it, and
    ``order - 2`` zero-pole pairs (a factor 1.3 either side of log-uniform centres) above."""
    centres = np.geomspace(10.0, x_hi / 2.0, order - 2)
    poles = np.concatenate([[0.5, 1.5], 1.3 * centres])
    zeros = np.concatenate([[2.0 * x_lo], centres / 1.3])
    return np.log(np.concatenate([[1.0], poles, zeros]))


def refit_davenport(order: int = FIT_ORDER) -> DavenportFit:
    """Fit the normalised Davenport shape again (regenerates :data:`DAVENPORT_FIT`).

    Minimises the dB error ``10 log10(|G(jx)|^2 / h(x))`` in the least-squares sense
    (``scipy.optimize.least_squares``, Levenberg-Marquardt) at 400 log-spaced points of
    :data:`NORMALIZED_FIT_RANGE`, over ``ln K``, ``ln p_i``, ``ln z_i``: the log parametrisation
    keeps every pole and zero real and negative. The start is deterministic, so is the result.

    To regenerate the stored constants, run
    ``python -c "from lct_opt.model.wind import refit_davenport; print(refit_davenport())"``
    and paste the values into :data:`DAVENPORT_FIT`.

    Parameters
    ----------
    order : int
        Number of poles, >= 3.

    Returns
    -------
    DavenportFit
    """
    if order < 3:
        raise ValueError("the Davenport fit needs order >= 3")
    x_lo, x_hi = NORMALIZED_FIT_RANGE
    th = fit_log_magnitude(
        _log_shape_db, _fit_initial_guess(order, x_lo, x_hi), NORMALIZED_FIT_RANGE, _FIT_POINTS
    )
    return DavenportFit(
        gain=float(np.exp(th[0])),
        poles=tuple(float(v) for v in np.sort(np.exp(th[1 : 1 + order]))),
        zeros=tuple(float(v) for v in np.sort(np.exp(th[1 + order :]))),
    )


DAVENPORT_FIT = DavenportFit(
    gain=0.05492348860254839,
    poles=(
        0.022783310548294022,
        0.2712990890194454,
        1.9372947364228181,
        35.492565762965185,
        618.0743927158808,
        10981.803929910446,
    ),
    zeros=(
        0.0060641468002823155,
        0.07900442540989353,
        22.039344284817066,
        383.90303722655165,
        6739.852234693855,
    ),
)
"""The stored fit (from :func:`refit_davenport`): 6 real poles, 5 real zeros. Achieved over the
whole :data:`NORMALIZED_FIT_RANGE` (20001 log-spaced points): max |error| 0.628 dB,
RMS 0.213 dB."""

FIT_ERROR_BOUND_DB = 0.35
"""Max |dB error| of the fit over 1e-3..50 Hz for L_u = 1200 m and vbar in 10..20 m/s
(the nine seed scenarios). Achieved over 2001 log-spaced frequencies: max 0.316 / 0.320 /
0.320 dB and RMS 0.200 / 0.201 / 0.202 dB at vbar = 10 / 15 / 20 m/s; the bound adds a
0.03 dB margin."""

FIT_ERROR_BOUND_WIDE_DB = 0.65
"""Max |dB error| of the fit over 1e-3..50 Hz anywhere in vbar 5..30 m/s, L_u 100..5000 m
(the whole :data:`NORMALIZED_FIT_RANGE`). Achieved: 0.628 dB (at the range ends); the bound
adds a 0.02 dB margin."""


# -------------------------------------------------------------------- the physical filter


@dataclass(frozen=True)
class FitError:
    """Error of a filter's PSD against the Davenport PSD, over a frequency band.

    Attributes
    ----------
    max_db : float
        Max over the band of ``|10 log10(S_model / S_v)|``, dB.
    rms_db : float
        RMS of ``10 log10(S_model / S_v)`` over log-spaced frequencies, dB.
    f_lo, f_hi : float
        The band, Hz.
    n_points : int
        Log-spaced frequencies evaluated.
    """

    max_db: float
    rms_db: float
    f_lo: float
    f_hi: float
    n_points: int


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a
