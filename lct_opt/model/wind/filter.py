"""The gust filter: the rational Davenport fit scaled to a wind, and its exact discretisation.

Owns the continuous state-space gust filter and its zero-order-hold sampled form. Must not
draw random numbers or know the plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from lct_opt.io.errors import ConfigError
from lct_opt.model.wind.spectrum import (
    DAVENPORT_FIT,
    DavenportFit,
    FitError,
    _readonly,
    davenport_psd,
)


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
