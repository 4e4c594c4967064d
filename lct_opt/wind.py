"""Wind disturbance: Davenport spectrum, its rational filter, realisations, torque, replay.

Owns the gust model of seed §4.1 (Eq. 35) and the wind-to-torque conversion. Must not know
about the plant, the controllers or the simulator; it only produces T_d on a time grid.

Conventions used throughout
---------------------------
* Frequencies ``f`` are in Hz, angular frequencies ``omega = 2 pi f`` in rad/s.
* The Davenport spectrum ``S_v(f)`` is **one-sided**: the gust variance is
  ``int_0^inf S_v(f) df``, (m/s)^2.
* The filters are driven by continuous white noise ``w`` of **unit intensity**,
  ``E[w(t) w(t + tau)] = delta(tau)``; its two-sided PSD is 1 per Hz on ``(-inf, inf)``, so its
  one-sided PSD is 2 per Hz. A filter ``H(s)`` therefore produces the one-sided output PSD
  ``2 |H(j 2 pi f)|^2`` and the stationary covariance ``P`` solving
  ``A P + P A^T + B B^T = 0`` (variance ``C P C^T``).
"""

from __future__ import annotations

import csv
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg

from lct_opt.errors import ConfigError
from lct_opt.params import WindParams
from lct_opt.scenario import Scenario

__all__ = [
    "DAVENPORT_FIT",
    "EXPECTED_AMPLITUDE_SAMPLES",
    "EXPECTED_AMPLITUDE_SEED",
    "FIT_ERROR_BOUND_DB",
    "FIT_ERROR_BOUND_WIDE_DB",
    "FIT_ORDER",
    "NORMALIZED_FIT_RANGE",
    "SPEED_COLUMNS",
    "TIME_COLUMNS",
    "TORQUE_COLUMNS",
    "AmplitudeEstimate",
    "DavenportFilter",
    "DavenportFit",
    "DiscreteGustFilter",
    "FitError",
    "WindRealization",
    "WindRecord",
    "davenport_band_variance",
    "davenport_filter",
    "davenport_psd",
    "discretize_filter",
    "expected_gust_amplitude",
    "gust_amplitude",
    "gust_batch",
    "gust_realization",
    "load_wind_record",
    "realize",
    "realize_batch",
    "record_torque",
    "refit_davenport",
    "resample_record",
    "run_rng",
    "wind_torque",
]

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

_LN10 = math.log(10.0)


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
        return _fit_log_response(self._theta(), np.log(np.asarray(x, dtype=float)))

    def error_db(self, x: np.ndarray) -> np.ndarray:
        """Fit error ``10 log10(|G(jx)|^2 / h(x))``, dB, for x (1) of any shape."""
        lx = np.log(np.asarray(x, dtype=float))
        return _fit_log_response(self._theta(), lx) - _log_shape_db(lx)

    def _theta(self) -> np.ndarray:
        return np.log(np.concatenate([[self.gain], self.poles, self.zeros]))


def _log_shape_db(lx: np.ndarray) -> np.ndarray:
    """``10 log10 h(x)`` for ``lx = ln x``, dB."""
    return (lx - (4.0 / 3.0) * np.logaddexp(0.0, 2.0 * lx)) * (10.0 / _LN10)


def _fit_log_response(theta: np.ndarray, lx: np.ndarray) -> np.ndarray:
    """``10 log10 |G(jx)|^2`` for ``theta = ln[K, p_1..p_n, z_1..z_{n-1}]``, dB."""
    n = (theta.size) // 2
    lp, lz = theta[1 : 1 + n], theta[1 + n :]
    lxc = lx[..., None]
    val = (
        2.0 * theta[0]
        + np.sum(np.logaddexp(0.0, 2.0 * (lxc - lz)), axis=-1)
        - np.sum(np.logaddexp(0.0, 2.0 * (lxc - lp)), axis=-1)
    )
    return val * (10.0 / _LN10)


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
    ``python -c "from lct_opt.wind import refit_davenport; print(refit_davenport())"``
    and paste the values into :data:`DAVENPORT_FIT`.

    Parameters
    ----------
    order : int
        Number of poles, >= 3.

    Returns
    -------
    DavenportFit
    """
    import scipy.optimize  # only needed here; kept out of the import of this module

    if order < 3:
        raise ValueError("the Davenport fit needs order >= 3")
    x_lo, x_hi = NORMALIZED_FIT_RANGE
    lx = np.log(np.geomspace(x_lo, x_hi, _FIT_POINTS))
    target = _log_shape_db(lx)
    sol = scipy.optimize.least_squares(
        lambda th: _fit_log_response(th, lx) - target,
        _fit_initial_guess(order, x_lo, x_hi),
        method="lm",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=50_000,
    )
    th = sol.x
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


@dataclass(frozen=True, eq=False)
class DavenportFilter:
    """Continuous gust filter ``x' = A x + B w``, ``dv = C x``, for one (vbar, L_u, kappa).

    .. math::

        H(s) = \\sqrt{2 \\kappa \\bar v L_u}\\; G\\!\\left(\\frac{s L_u}{2 \\pi \\bar v}\\right),
        \\qquad 2 |H(j 2 \\pi f)|^2 \\approx S_v(f)

    with ``G`` the normalised fit :data:`DAVENPORT_FIT` and ``w`` white noise of unit intensity
    (see the module docstring): the one-sided output PSD ``2 |H|^2`` approximates the one-sided
    Davenport PSD. The realisation is a cascade of one low-pass and ``n - 1`` lead-lag
    first-order sections, so ``A`` is lower triangular with the poles on its diagonal.

    Build it with :func:`davenport_filter`.

    Attributes
    ----------
    mean_speed : float
        vbar, m/s.
    L_u : float
        Length scale, m.
    kappa : float
        Surface drag coefficient, 1.
    A : ndarray, (n, n)
        State matrix, 1/s.
    B : ndarray, (n, 1)
        Input matrix, 1/s. The input w is unit-intensity white noise (unit s^-1/2); every
        state is a low-pass of its section's input with unit DC gain, so states share the unit
        of w.
    C : ndarray, (1, n)
        Output matrix, m/s per unit of w (m s^-1/2).
    """

    mean_speed: float
    L_u: float
    kappa: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    def __post_init__(self) -> None:
        n = self.A.shape[0]
        if self.A.shape != (n, n) or self.B.shape != (n, 1) or self.C.shape != (1, n):
            raise ValueError("need A (n, n), B (n, 1), C (1, n)")
        for name in ("A", "B", "C"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def order(self) -> int:
        """Number of states n."""
        return self.A.shape[0]

    def transfer(self, f_hz: np.ndarray) -> np.ndarray:
        """Frequency response ``H(j 2 pi f) = C (j 2 pi f I - A)^-1 B``.

        Parameters
        ----------
        f_hz : ndarray, (m,)
            Frequencies, Hz.

        Returns
        -------
        ndarray of complex, (m,)
            Output per unit of w, m s^-1/2.
        """
        w = 2.0 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
        n = self.order
        M = 1j * w[:, None, None] * np.eye(n) - self.A
        X = np.linalg.solve(M, np.broadcast_to(self.B, (w.size, n, 1)))
        return (self.C @ X)[:, 0, 0]

    def psd(self, f_hz: np.ndarray) -> np.ndarray:
        """One-sided PSD of the filter output, ``2 |H(j 2 pi f)|^2``, (m/s)^2/Hz, shape (m,)."""
        return 2.0 * np.abs(self.transfer(f_hz)) ** 2

    def target_psd(self, f_hz: np.ndarray) -> np.ndarray:
        """The Davenport PSD the filter approximates, (m/s)^2/Hz (:func:`davenport_psd`)."""
        return davenport_psd(f_hz, self.mean_speed, self.L_u, self.kappa)

    def stationary_covariance(self) -> np.ndarray:
        """State covariance P solving ``A P + P A^T + B B^T = 0``, (n, n), 1/s (unit of w^2)."""
        P = scipy.linalg.solve_continuous_lyapunov(self.A, -self.B @ self.B.T)
        return 0.5 * (P + P.T)

    @property
    def variance(self) -> float:
        """Stationary variance of the output ``C P C^T``, (m/s)^2."""
        return float((self.C @ self.stationary_covariance() @ self.C.T)[0, 0])

    def fit_error_db(
        self, f_lo: float = 1e-3, f_hi: float = 50.0, n_points: int = 2001
    ) -> FitError:
        """Error of :meth:`psd` against :meth:`target_psd` over ``[f_lo, f_hi]``.

        Parameters
        ----------
        f_lo, f_hi : float
            Band, Hz.
        n_points : int
            Log-spaced evaluation frequencies.

        Returns
        -------
        FitError
            For L_u = 1200 m and vbar 10..20 m/s the max error over 1e-3..50 Hz is below
            :data:`FIT_ERROR_BOUND_DB`; anywhere in vbar 5..30 m/s and L_u 100..5000 m it is
            below :data:`FIT_ERROR_BOUND_WIDE_DB`.
        """
        f = np.geomspace(f_lo, f_hi, n_points)
        err = 10.0 * np.log10(self.psd(f) / self.target_psd(f))
        return FitError(
            max_db=float(np.max(np.abs(err))),
            rms_db=float(np.sqrt(np.mean(err**2))),
            f_lo=float(f_lo),
            f_hi=float(f_hi),
            n_points=int(n_points),
        )


def _check_wind(mean_speed: float, L_u: float, kappa: float) -> None:
    for name, val, unit in (
        ("mean_speed", mean_speed, "m/s"),
        ("L_u", L_u, "m"),
        ("kappa", kappa, "1"),
    ):
        if not (math.isfinite(val) and val > 0):
            raise ConfigError(
                None,
                f"wind.{name}",
                f"the Davenport filter needs {name} > 0, got {val!r} {unit}",
                f"give a positive {name} ({unit})",
            )


def davenport_filter(
    mean_speed: float, L_u: float, kappa: float, fit: DavenportFit = DAVENPORT_FIT
) -> DavenportFilter:
    """The gust filter for one wind: the normalised fit scaled in frequency and gain.

    Physical poles are ``-a p_i`` and zeros ``-a z_i`` rad/s with ``a = 2 pi vbar / L_u``
    (rad/s per unit x); the gain is ``K sqrt(2 kappa vbar L_u)`` (m/s s^1/2).

    Parameters
    ----------
    mean_speed : float
        vbar, m/s, > 0.
    L_u : float
        Length scale, m, > 0.
    kappa : float
        Surface drag coefficient, 1, > 0.
    fit : DavenportFit
        Normalised fit; the stored one by default.

    Returns
    -------
    DavenportFilter

    Raises
    ------
    ConfigError
        If a parameter is not positive.
    """
    _check_wind(mean_speed, L_u, kappa)
    a = 2.0 * math.pi * mean_speed / L_u
    gain = fit.gain * math.sqrt(2.0 * kappa * mean_speed * L_u)
    poles = a * np.asarray(fit.poles)
    zeros = a * np.asarray(fit.zeros)
    # Section 0: low-pass p/(s + p) with the largest pole; sections 1..n-1: lead-lags
    # (1 + s/z)/(1 + s/p) pairing the ascending zeros with the remaining ascending poles.
    lead_p, low_p = poles[:-1], poles[-1]
    n = poles.size
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    A[0, 0] = -low_p
    B[0, 0] = low_p
    c = np.zeros(n)
    c[0] = 1.0  # output row of the chain so far
    for i, (p, z) in enumerate(zip(lead_p, zeros, strict=True), start=1):
        # x_i' = -p x_i + p y_{i-1};  y_i = (p/z) y_{i-1} + (1 - p/z) x_i
        A[i, :] = p * c
        A[i, i] = -p
        d = p / z
        c = d * c
        c[i] = 1.0 - d
    return DavenportFilter(mean_speed, L_u, kappa, A, B, gain * c[None, :])


# ---------------------------------------------------------------- exact discretisation


@dataclass(frozen=True, eq=False)
class DiscreteGustFilter:
    """Exact sampling of a :class:`DavenportFilter` driven by unit-intensity white noise.

    .. math::

        x_{k+1} = A_d x_k + w_k, \\quad w_k \\sim N(0, Q_d), \\qquad
        A_d = e^{A\\,dt}, \\quad Q_d = \\int_0^{dt} e^{A\\tau} B B^T e^{A^T\\tau} d\\tau

    ``Q_d`` comes from Van Loan's block exponential; the initial state is drawn from the
    stationary covariance ``P`` (continuous Lyapunov equation), so a realisation has no
    start-up transient. ``A_d`` is lower triangular like ``A`` (its strictly upper round-off
    is set to zero).

    Attributes
    ----------
    dt : float
        Step, s.
    Ad : ndarray, (n, n)
        Transition matrix, 1.
    Qd : ndarray, (n, n)
        Process-noise covariance, 1/s (unit of w^2).
    P : ndarray, (n, n)
        Stationary state covariance, 1/s (unit of w^2).
    C : ndarray, (1, n)
        Output matrix, m/s per unit of w (m s^-1/2).
    """

    dt: float
    Ad: np.ndarray
    Qd: np.ndarray
    P: np.ndarray
    C: np.ndarray

    def __post_init__(self) -> None:
        for name in ("Ad", "Qd", "P", "C"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))


def discretize_filter(filt: DavenportFilter, dt: float) -> DiscreteGustFilter:
    """Exact discretisation of a gust filter (matrix exponential and Van Loan).

    Parameters
    ----------
    filt : DavenportFilter
    dt : float
        Step, s, > 0.

    Returns
    -------
    DiscreteGustFilter
    """
    if not dt > 0:
        raise ConfigError(
            None, "simulation.dt", f"step must be > 0 s, got {dt!r}", "give a positive dt"
        )
    return _discretize(filt, float(dt))


def _discretize(filt: DavenportFilter, dt: float) -> DiscreteGustFilter:
    A, B, n = filt.A, filt.B, filt.order
    Ad = np.tril(scipy.linalg.expm(A * dt))
    # Van Loan on a sub-step h = dt / 2^k with ||A|| h <= 1/2 (its -A block would overflow for
    # stiff A dt), then k exact doublings Q_2h = Q_h + Ad_h Q_h Ad_h^T, Ad_2h = Ad_h^2.
    norm = float(np.max(np.sum(np.abs(A), axis=1))) * dt
    k = math.ceil(math.log2(norm / 0.5)) if norm > 0.5 else 0
    h = dt / 2**k
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A * h
    M[:n, n:] = (B @ B.T) * h
    M[n:, n:] = A.T * h
    E = scipy.linalg.expm(M)
    Ad_h = np.tril(E[n:, n:].T)
    Qd = Ad_h @ E[:n, n:]
    Qd = 0.5 * (Qd + Qd.T)
    for _ in range(k):
        Qd = Qd + Ad_h @ Qd @ Ad_h.T
        Qd = 0.5 * (Qd + Qd.T)
        Ad_h = Ad_h @ Ad_h
    return DiscreteGustFilter(dt, Ad, Qd, filt.stationary_covariance(), filt.C)


def _psd_factor(M: np.ndarray) -> np.ndarray:
    """L with ``L L^T = M`` for a symmetric positive semidefinite M (eigen-decomposition)."""
    w, V = np.linalg.eigh(M)
    return V * np.sqrt(np.clip(w, 0.0, None))


def _lincomb(
    coef: np.ndarray,
    parts: Sequence[np.ndarray] | np.ndarray,
    out: np.ndarray | None = None,
    tmp: np.ndarray | None = None,
) -> np.ndarray:
    """``sum_j coef[j] parts[j]`` in a fixed order, elementwise (bitwise independent of how
    many runs are stacked, unlike a BLAS product).

    ``out`` and ``tmp`` (the parts' shape) are optional work arrays: with them the sum is
    formed in place, so the long wind records allocate nothing per term. That matters under
    allocators that return every large block to the system at once (Dask's workers set
    ``MALLOC_TRIM_THRESHOLD_``, which fixes glibc's mmap threshold at 128 KiB, so each
    temporary of a 20 000-sample record costs fresh pages). The bits are the same either way.
    """
    if out is None:
        out = np.empty_like(parts[0])
    if tmp is None:
        tmp = np.empty_like(parts[0])
    np.multiply(coef[0], parts[0], out=out)
    for j in range(1, len(parts)):
        np.multiply(coef[j], parts[j], out=tmp)
        np.add(out, tmp, out=out)
    return out


def _simulate(
    disc: DiscreteGustFilter, n_steps: int, rngs: Sequence[np.random.Generator]
) -> np.ndarray:
    """Output samples ``C x_k``, (n_steps, len(rngs)); one generator per run.

    Each generator draws, in this order, ``standard_normal(n)`` for the initial state and
    ``standard_normal((n_steps - 1, n))`` for the process noise. Because ``A_d`` is lower
    triangular, state i obeys the scalar recursion
    ``x_i[k+1] = Ad[i,i] x_i[k] + (sum_{j<i} Ad[i,j] x_j[k] + w_i[k])``, run with
    :func:`scipy.signal.lfilter` once the states j < i are known: the same recursion as
    ``x_{k+1} = A_d x_k + w_k``, evaluated state by state. Work arrays are allocated once
    per call and reused for every state.
    """
    import scipy.signal  # heavy (~0.5 s); imported on first use, not with this module

    n, R = disc.Ad.shape[0], len(rngs)
    Lp, Lq = _psd_factor(disc.P), _psd_factor(disc.Qd)
    z0 = np.empty((n, R))
    e = np.empty((n, R, n_steps - 1))  # e[j] contiguous (runs, time)
    draw = np.empty((n_steps - 1, n))
    for r, rng in enumerate(rngs):
        z0[:, r] = rng.standard_normal(n)
        rng.standard_normal(out=draw)  # the same stream as standard_normal((n_steps - 1, n))
        e[:, r, :] = draw.T
    seq = np.empty((R, n_steps))  # [x_i[0], drive_i[0..N-2]]
    acc = np.empty((R, n_steps - 1))
    tmp = np.empty((R, n_steps - 1))
    states: list[np.ndarray] = []
    for i in range(n):
        drive = _lincomb(Lq[i], e, seq[:, 1:], tmp)  # (R, N-1)
        if i > 0:
            coupled = _lincomb(disc.Ad[i, :i], [s[:, :-1] for s in states], acc, tmp)
            np.add(drive, coupled, out=drive)
        seq[:, 0] = _lincomb(Lp[i], z0)
        states.append(scipy.signal.lfilter([1.0], [1.0, -disc.Ad[i, i]], seq, axis=1))
    return _lincomb(disc.C[0], states, seq, np.empty_like(seq)).T


def gust_batch(
    filt: DavenportFilter, n_steps: int, dt: float, rngs: Sequence[np.random.Generator]
) -> np.ndarray:
    """Several stationary gust realisations, one per generator.

    Column r equals ``gust_realization(filt, n_steps, dt, rngs[r])`` to the last bit.

    Parameters
    ----------
    filt : DavenportFilter
    n_steps : int
        Samples per run, >= 2; sample k is at t_k = k dt.
    dt : float
        Step, s.
    rngs : sequence of numpy.random.Generator
        One per run.

    Returns
    -------
    ndarray, (n_steps, n_runs)
        Gust speed dv, m/s, unscaled (the filter's own intensity).
    """
    if n_steps < 2:
        raise ConfigError(
            None,
            "simulation.horizon",
            f"need at least 2 steps, got {n_steps}",
            "lengthen the horizon",
        )
    disc = discretize_filter(filt, dt)
    out = np.empty((n_steps, len(rngs)))
    chunk = 32  # runs per vectorised block (memory); results do not depend on it
    for r0 in range(0, len(rngs), chunk):
        out[:, r0 : r0 + chunk] = _simulate(disc, n_steps, rngs[r0 : r0 + chunk])
    return out


def gust_realization(
    filt: DavenportFilter, n_steps: int, dt: float, rng: np.random.Generator
) -> np.ndarray:
    """One stationary gust realisation by exact discretisation of the filter.

    Parameters
    ----------
    filt : DavenportFilter
    n_steps : int
        Samples, >= 2; sample k is at t_k = k dt.
    dt : float
        Step, s.
    rng : numpy.random.Generator
        Source of the white noise (see :func:`run_rng` for the seeding convention).

    Returns
    -------
    ndarray, (n_steps,)
        Gust speed dv, m/s, with the filter's own intensity (unscaled).
    """
    return gust_batch(filt, n_steps, dt, [rng])[:, 0]


def run_rng(scenario: Scenario, run_seed: int) -> np.random.Generator:
    """The generator of one run: ``default_rng(SeedSequence([scenario.seed, run_seed]))``."""
    if isinstance(run_seed, bool) or not isinstance(run_seed, int | np.integer) or run_seed < 0:
        raise ConfigError(
            None,
            "run_seed",
            f"expected an integer >= 0, got {run_seed!r}",
            "give a non-negative integer run seed",
        )
    return np.random.default_rng(np.random.SeedSequence([scenario.seed, int(run_seed)]))


# ------------------------------------------------------------------ amplitude (Eq. 35)

EXPECTED_AMPLITUDE_SAMPLES = 256
"""Monte Carlo runs behind :func:`expected_gust_amplitude`."""

EXPECTED_AMPLITUDE_SEED = 35
"""Entropy of the Monte Carlo runs: run i uses ``SeedSequence([35, i])`` (35: seed Eq. 35)."""


@dataclass(frozen=True)
class AmplitudeEstimate:
    """Monte Carlo estimate of the expected Eq. 35 amplitude of an unscaled gust filter.

    Attributes
    ----------
    mean : float
        Estimated ``E[(max dv - min dv) / 2]`` over the horizon, m/s.
    std_error : float
        Standard error of ``mean``: sample standard deviation / sqrt(n_samples), m/s.
    n_samples : int
        Runs averaged.
    """

    mean: float
    std_error: float
    n_samples: int


def gust_amplitude(dv: np.ndarray) -> np.ndarray | float:
    """Eq. 35 amplitude ``(max dv - min dv) / 2`` along axis 0, m/s (dv in m/s)."""
    return 0.5 * (np.max(dv, axis=0) - np.min(dv, axis=0))


@functools.lru_cache(maxsize=64)
def expected_gust_amplitude(
    mean_speed: float, L_u: float, kappa: float, n_steps: int, dt: float
) -> AmplitudeEstimate:
    """Expected Eq. 35 amplitude of the unscaled filter output over ``n_steps`` samples.

    Estimator: the mean of ``(max dv - min dv) / 2`` over :data:`EXPECTED_AMPLITUDE_SAMPLES`
    independent stationary realisations (:func:`gust_batch`, run i seeded with
    ``SeedSequence([EXPECTED_AMPLITUDE_SEED, i])``), on the same grid ``t_k = k dt``. It is
    deterministic and cached per (vbar, L_u, kappa, n_steps, dt). For the seed scenarios
    (20 s, dt = 1 ms, L_u = 1200 m, kappa = 0.005) it gives 3.12, 5.22 and 7.48 m/s at
    vbar = 10, 15 and 20 m/s, each with a relative standard error of 1.1 %.

    Parameters
    ----------
    mean_speed : float
        vbar, m/s.
    L_u : float
        Length scale, m.
    kappa : float
        Surface drag coefficient, 1.
    n_steps : int
        Samples per run.
    dt : float
        Step, s.

    Returns
    -------
    AmplitudeEstimate
    """
    filt = davenport_filter(mean_speed, L_u, kappa)
    rngs = [
        np.random.default_rng(np.random.SeedSequence([EXPECTED_AMPLITUDE_SEED, i]))
        for i in range(EXPECTED_AMPLITUDE_SAMPLES)
    ]
    amps = gust_amplitude(gust_batch(filt, n_steps, dt, rngs))
    return AmplitudeEstimate(
        mean=float(np.mean(amps)),
        std_error=float(np.std(amps, ddof=1) / math.sqrt(amps.size)),
        n_samples=int(amps.size),
    )


# --------------------------------------------------------------------- torque, realise


def wind_torque(v: np.ndarray | float, k_T: float) -> np.ndarray:
    """Wind torque on the azimuth axis ``T_d = k_T v |v|``.

    Parameters
    ----------
    v : float or ndarray, any shape
        Wind speed, m/s.
    k_T : float
        Conversion factor, N m s^2/m^2.

    Returns
    -------
    ndarray, same shape as ``v``
        Torque, N m.
    """
    v = np.asarray(v, dtype=float)
    return k_T * v * np.abs(v)


@dataclass(frozen=True, eq=False)
class WindRealization:
    """One realised wind on the simulation grid ``t_k = k dt``, k = 0..n_steps-1.

    The simulator holds ``T_d[k]`` over ``[t_k, t_k + dt)``.

    Attributes
    ----------
    t : ndarray, (n_steps,)
        Time, s.
    dv : ndarray, (n_steps,)
        Gust speed (scaled), m/s.
    v : ndarray, (n_steps,)
        Wind speed ``vbar + dv``, m/s.
    T_d : ndarray, (n_steps,)
        Torque ``k_T v |v|``, N m.
    scale : float
        Gain applied to the unscaled filter output, 1 (0 for a zero gust amplitude).
    amplitude : float
        Eq. 35 amplitude ``(max dv - min dv) / 2`` of ``dv``, m/s.
    k_T : float
        Conversion factor used, N m s^2/m^2.
    """

    t: np.ndarray
    dv: np.ndarray
    v: np.ndarray
    T_d: np.ndarray
    scale: float
    amplitude: float
    k_T: float

    def __post_init__(self) -> None:
        for name in ("t", "dv", "v", "T_d"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))


def _gust_scales(scenario: Scenario, wind_params: WindParams, raw: np.ndarray) -> np.ndarray:
    """Per-run gains turning unscaled gusts (n_steps, R) into the scenario's amplitude."""
    target = scenario.gust_amplitude
    if scenario.gust_scaling == "realization":
        return target / gust_amplitude(raw)
    est = expected_gust_amplitude(
        scenario.mean_speed, wind_params.L_u, wind_params.kappa, scenario.n_steps, scenario.dt
    )
    return np.full(raw.shape[1], target / est.mean)


def _scaled_gusts(
    scenario: Scenario, wind_params: WindParams, run_seeds: Sequence[int]
) -> tuple[np.ndarray, np.ndarray]:
    n = scenario.n_steps
    rngs = [run_rng(scenario, s) for s in run_seeds]  # validates the seeds
    if scenario.gust_amplitude == 0.0:
        return np.zeros((n, len(rngs))), np.zeros(len(rngs))
    if scenario.mean_speed <= 0.0:
        raise ConfigError(
            None,
            "wind.mean_speed",
            "the Davenport spectrum needs a mean speed > 0 m/s for a gust",
            "set mean_speed > 0 or gust_amplitude = 0",
        )
    filt = davenport_filter(scenario.mean_speed, wind_params.L_u, wind_params.kappa)
    raw = gust_batch(filt, n, scenario.dt, rngs)
    scales = _gust_scales(scenario, wind_params, raw)
    return raw * scales, scales


def realize(
    scenario: Scenario, wind_params: WindParams, run_seed: int, k_T: float | None = None
) -> WindRealization:
    """Realise the scenario's wind for one run (seed §4.1, Eq. 35).

    The unscaled gust is :func:`gust_realization` of the Davenport filter for
    (vbar, L_u, kappa) with the generator :func:`run_rng` ``(scenario, run_seed)``. It is then
    scaled by ``scale``:

    * ``gust_scaling = "realization"``: ``scale = A / ((max - min)/2 of the unscaled gust)``,
      so Eq. 35 gives exactly the scenario's amplitude A (to floating point);
    * ``gust_scaling = "expected"``: ``scale = A / expected amplitude``
      (:func:`expected_gust_amplitude`), the same for every run, so A holds on average.

    A zero amplitude gives a zero gust (and ``scale = 0``).

    Parameters
    ----------
    scenario : Scenario
        Wind case and grid (``n_steps``, ``dt``).
    wind_params : WindParams
        ``L_u``, ``kappa`` and the default ``k_T``.
    run_seed : int
        Run index, >= 0, combined with ``scenario.seed``.
    k_T : float, optional
        Conversion factor, N m s^2/m^2; ``wind_params.k_T`` when omitted.

    Returns
    -------
    WindRealization
    """
    dv, scales = _scaled_gusts(scenario, wind_params, [run_seed])
    kT = wind_params.k_T if k_T is None else float(k_T)
    t = np.arange(scenario.n_steps) * scenario.dt
    v = scenario.mean_speed + dv[:, 0]
    return WindRealization(
        t=t,
        dv=dv[:, 0],
        v=v,
        T_d=wind_torque(v, kT),
        scale=float(scales[0]),
        amplitude=float(gust_amplitude(dv[:, 0])),
        k_T=kT,
    )


def realize_batch(
    scenario: Scenario, wind_params: WindParams, run_seeds: Sequence[int], k_T: float | None = None
) -> np.ndarray:
    """Torques of many runs; column r equals ``realize(..., run_seeds[r]).T_d`` bitwise.

    Parameters
    ----------
    scenario : Scenario
    wind_params : WindParams
    run_seeds : sequence of int
        Run indices, >= 0.
    k_T : float, optional
        Conversion factor, N m s^2/m^2; ``wind_params.k_T`` when omitted.

    Returns
    -------
    ndarray, (n_steps, n_runs)
        T_d, N m, on ``t_k = k dt``.
    """
    dv, _ = _scaled_gusts(scenario, wind_params, list(run_seeds))
    kT = wind_params.k_T if k_T is None else float(k_T)
    return wind_torque(scenario.mean_speed + dv, kT)


# ------------------------------------------------------------------- measured records

TIME_COLUMNS = ("t", "time", "t_s", "time_s")
"""Accepted header names of the time column (s), compared case-insensitively."""

SPEED_COLUMNS = ("v", "v_w", "speed", "wind_speed")
"""Accepted header names of a wind-speed column (m/s), compared case-insensitively."""

TORQUE_COLUMNS = ("t_d", "td", "torque", "wind_torque")
"""Accepted header names of a torque column (N m), compared case-insensitively."""

GAP_FACTOR = 10.0
"""Default gap threshold: a time step above this many median steps is a gap."""


@dataclass(frozen=True, eq=False)
class WindRecord:
    """A measured wind-speed or torque record.

    Attributes
    ----------
    t : ndarray, (m,)
        Sample times, s, strictly increasing.
    values : ndarray, (m,)
        Wind speed, m/s (``kind == "speed"``), or torque, N m (``kind == "torque"``).
    kind : str
        ``"speed"`` or ``"torque"``.
    path : Path or None
        The file it was read from.
    time_column, value_column : str
        Header names as written in the file.
    lines : ndarray of int, (m,)
        File line (1-based) of each sample, for error messages.
    """

    t: np.ndarray
    values: np.ndarray
    kind: str
    path: Path | None = None
    time_column: str = "t"
    value_column: str = "v"
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    def __post_init__(self) -> None:
        t = _readonly(self.t)
        vals = _readonly(self.values)
        if self.kind not in ("speed", "torque"):
            raise ValueError("kind must be 'speed' or 'torque'")
        if t.ndim != 1 or t.shape != vals.shape or t.size < 2:
            raise ConfigError(
                self.path,
                self.time_column,
                "need at least two samples of time and value of equal length",
                "supply a longer record",
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(vals))):
            raise ConfigError(
                self.path, self.value_column, "non-finite samples", "remove NaN and inf values"
            )
        if np.any(np.diff(t) <= 0):
            raise ConfigError(
                self.path,
                self.time_column,
                "time is not strictly increasing",
                "sort the record by time and remove duplicate samples",
            )
        lines = np.asarray(self.lines, dtype=int)
        if lines.shape != t.shape:
            lines = np.arange(t.size) + 2  # header on line 1
        lines.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "values", vals)
        object.__setattr__(self, "lines", lines)

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]``, s."""
        return float(self.t[-1] - self.t[0])


def _classify_header(path: Path, header: list[str], line: int) -> tuple[int, int, str]:
    """(time column index, value column index, kind) from a header row."""
    names = [h.strip() for h in header]
    accepted = (
        f"time: {', '.join(TIME_COLUMNS)}; speed: {', '.join(SPEED_COLUMNS)}; "
        f"torque: {', '.join(TORQUE_COLUMNS)}"
    )
    i_t = i_v = -1
    kind = ""
    for i, name in enumerate(names):
        key = name.lower()
        if key in TIME_COLUMNS:
            role = "time"
        elif key in SPEED_COLUMNS:
            role = "speed"
        elif key in TORQUE_COLUMNS:
            role = "torque"
        else:
            raise ConfigError(
                path,
                name or f"<column {i + 1}>",
                f"unknown column {name!r} in the header (line {line})",
                f"use exactly two columns, named ({accepted}), case-insensitive",
            )
        if role == "time":
            if i_t >= 0:
                raise ConfigError(
                    path, name, f"a second time column (line {line})", "keep one time column"
                )
            i_t = i
        else:
            if i_v >= 0:
                raise ConfigError(
                    path,
                    name,
                    f"a second value column after {names[i_v]!r} (line {line})",
                    "keep one column: either wind speed or torque",
                )
            i_v, kind = i, role
    if i_t < 0:
        raise ConfigError(
            path,
            "t",
            f"no time column in the header (line {line})",
            f"add a time column named one of {', '.join(TIME_COLUMNS)} (s)",
        )
    if i_v < 0:
        raise ConfigError(
            path,
            "v",
            f"no wind-speed or torque column (line {line})",
            f"add a column named one of {', '.join(SPEED_COLUMNS)} (m/s) or "
            f"{', '.join(TORQUE_COLUMNS)} (N m)",
        )
    return i_t, i_v, kind


def load_wind_record(path: str | Path, max_gap: float | None = None) -> WindRecord:
    """Read a measured wind record from a CSV file.

    Format: comma-separated, one header row then one sample per row. Blank lines and lines
    starting with ``#`` are ignored. The header has exactly two columns, in either order:
    a time column (s), named one of :data:`TIME_COLUMNS`, and either a wind-speed column (m/s),
    named one of :data:`SPEED_COLUMNS`, or a torque column (N m), named one of
    :data:`TORQUE_COLUMNS`. Names are compared case-insensitively after stripping spaces, so
    ``t,v``, ``time,wind_speed``, ``t,T_d`` and ``Time, Torque`` are all accepted; units in the
    header (``time [s]``) are not. Times are used as written (not shifted to start at 0).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    max_gap : float, optional
        Largest accepted time step, s. By default ``GAP_FACTOR`` (10) times the median step.

    Returns
    -------
    WindRecord

    Raises
    ------
    ConfigError
        Naming the file and the column for: a missing file, a missing, unknown or duplicate
        column, a row with the wrong number of fields, a non-numeric or non-finite value (with
        its line), time not strictly increasing (with the line), fewer than two samples, or a
        gap larger than ``max_gap`` (with its times and lines).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError as exc:
        raise ConfigError(p, "<file>", "file not found", "check the path") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(p, "<file>", "not a UTF-8 text file", "save it as UTF-8 CSV") from exc
    rows = [(i + 1, row) for i, row in enumerate(csv.reader(text.splitlines()))]
    rows = [
        (ln, r)
        for ln, r in rows
        if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")
    ]
    if not rows:
        raise ConfigError(
            p,
            "<header>",
            "the file has no header and no data",
            "write a header such as 't,v' followed by samples",
        )
    head_line, header = rows[0]
    i_t, i_v, kind = _classify_header(p, header, head_line)
    names = [h.strip() for h in header]
    t_name, v_name = names[i_t], names[i_v]
    t_vals: list[float] = []
    v_vals: list[float] = []
    lines: list[int] = []
    for ln, row in rows[1:]:
        if len(row) != len(header):
            raise ConfigError(
                p,
                v_name,
                f"line {ln} has {len(row)} fields, the header {len(header)}",
                "write exactly one time and one value per row",
            )
        for idx, name, store in ((i_t, t_name, t_vals), (i_v, v_name, v_vals)):
            cell = row[idx].strip()
            try:
                val = float(cell)
            except ValueError:
                raise ConfigError(
                    p,
                    name,
                    f"line {ln}: {cell!r} is not a number",
                    "write plain decimal numbers, without units",
                ) from None
            if not math.isfinite(val):
                raise ConfigError(
                    p, name, f"line {ln}: {cell!r} is not finite", "remove or replace the sample"
                )
            store.append(val)
        lines.append(ln)
    if len(t_vals) < 2:
        raise ConfigError(
            p, t_name, f"only {len(t_vals)} sample(s)", "supply a record with at least two samples"
        )
    t = np.asarray(t_vals)
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = int(bad[0])
        raise ConfigError(
            p,
            t_name,
            f"time does not increase at line {lines[k + 1]} "
            f"(t = {t[k + 1]:g} s after t = {t[k]:g} s on line {lines[k]})",
            "sort the record by time and remove duplicate samples",
        )
    median = float(np.median(steps))
    if max_gap is None:
        limit, why = GAP_FACTOR * median, f"{GAP_FACTOR:g} x the median step {median:g} s"
    else:
        if not (math.isfinite(max_gap) and max_gap > 0):
            raise ConfigError(
                p, "max_gap", f"must be > 0 s, got {max_gap!r}", "give a positive max_gap"
            )
        limit, why = float(max_gap), "the max_gap option"
    gaps = np.flatnonzero(steps > limit)
    if gaps.size:
        k = int(gaps[0])
        raise ConfigError(
            p,
            t_name,
            f"gap of {steps[k]:g} s between t = {t[k]:g} s "
            f"(line {lines[k]}) and t = {t[k + 1]:g} s (line {lines[k + 1]}), "
            f"more than {limit:g} s ({why})",
            "fill the gap with measured samples or cut the record before it; "
            "pass a larger max_gap only if linear interpolation across it is "
            "acceptable",
        )
    return WindRecord(
        t=t,
        values=np.asarray(v_vals),
        kind=kind,
        path=p,
        time_column=t_name,
        value_column=v_name,
        lines=np.asarray(lines),
    )


def resample_record(record: WindRecord, t_grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of a record onto a simulation grid; never pads.

    Parameters
    ----------
    record : WindRecord
    t_grid : ndarray, (n,)
        Grid times, s, increasing (e.g. ``t_k = k dt``, k = 0..n_steps-1).

    Returns
    -------
    ndarray, (n,)
        The record's values on the grid, in the record's unit (m/s or N m).

    Raises
    ------
    ConfigError
        If the record does not cover ``[t_grid[0], t_grid[-1]]``; it names the file, the time
        column, the record's span and the span needed.
    """
    tg = np.asarray(t_grid, dtype=float)
    if tg.ndim != 1 or tg.size == 0 or np.any(np.diff(tg) <= 0):
        raise ValueError("t_grid must be a non-empty, strictly increasing 1-D array (s)")
    r0, r1 = float(record.t[0]), float(record.t[-1])
    g0, g1 = float(tg[0]), float(tg[-1])
    tol = 1e-9 * max(1.0, abs(g0), abs(g1))
    if r0 > g0 + tol or r1 < g1 - tol:
        raise ConfigError(
            record.path,
            record.time_column,
            f"the record spans t = {r0:g}..{r1:g} s ({r1 - r0:g} s long) but the simulation "
            f"grid needs t = {g0:g}..{g1:g} s ({g1 - g0:g} s)",
            f"supply a record covering at least {g0:g}..{g1:g} s (a record is never padded), "
            "or shorten the simulation horizon",
        )
    return np.interp(np.clip(tg, r0, r1), record.t, record.values)


def record_torque(record: WindRecord, t_grid: np.ndarray, k_T: float) -> np.ndarray:
    """Torque on the grid from a record: a speed record is interpolated, then converted.

    Parameters
    ----------
    record : WindRecord
    t_grid : ndarray, (n,)
        Grid times, s.
    k_T : float
        Conversion factor, N m s^2/m^2 (unused for a torque record).

    Returns
    -------
    ndarray, (n,)
        T_d, N m (``k_T v |v|`` for a speed record).
    """
    vals = resample_record(record, t_grid)
    return wind_torque(vals, k_T) if record.kind == "speed" else vals
