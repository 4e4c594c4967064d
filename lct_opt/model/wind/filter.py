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
from lct_opt.model.params import WindParams
from lct_opt.model.wind.admittance import AdmittanceFilter, admittance_filter
from lct_opt.model.wind.rational import cascade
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
    A, B, C = cascade(gain, poles, zeros)
    return DavenportFilter(mean_speed, L_u, kappa, A, B, C)


# ------------------------------------------------------- the gust with its admittance


@dataclass(frozen=True, eq=False)
class GustFilter:
    r"""The wind-load filter of one wind: the Davenport gust filter, then the admittance.

    .. math::

        x' = A x + B w, \qquad dv = C x, \qquad dv_e = C_e x

    ``dv`` is the free-stream gust at the dish (m/s, the speed Eq. 35 measures) and ``dv_e``
    the effective gust the dish feels (the admittance-filtered speed that the quasi-steady law
    turns into torque). The states are the Davenport filter's, then the admittance's; ``A``
    is lower triangular. Without an admittance ``C_e = C``.

    Attributes
    ----------
    davenport : DavenportFilter
    admittance : AdmittanceFilter or None
    A, B, C, C_e : ndarray
        (n, n), 1/s; (n, 1), 1/s; (1, n) and (1, n), m/s per unit state (m s^-1/2).
    """

    davenport: DavenportFilter
    admittance: AdmittanceFilter | None
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    C_e: np.ndarray

    def __post_init__(self) -> None:
        for name in ("A", "B", "C", "C_e"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def order(self) -> int:
        return int(self.A.shape[0])

    @property
    def mean_speed(self) -> float:
        return self.davenport.mean_speed

    def transfer(self, f_hz: np.ndarray, effective: bool = True) -> np.ndarray:
        """``C_e (j 2 pi f I - A)^-1 B`` (or with ``C``), m s^-1/2."""
        w = 2.0 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
        n = self.order
        M = 1j * w[:, None, None] * np.eye(n) - self.A
        X = np.linalg.solve(M, np.broadcast_to(self.B, (w.size, n, 1)))
        return ((self.C_e if effective else self.C) @ X)[:, 0, 0]

    def psd(self, f_hz: np.ndarray, effective: bool = True) -> np.ndarray:
        """One-sided PSD of the effective (or free-stream) gust, (m/s)^2/Hz."""
        return 2.0 * np.abs(self.transfer(f_hz, effective)) ** 2

    def stationary_covariance(self) -> np.ndarray:
        """State covariance P solving ``A P + P A^T + B B^T = 0``, (n, n), 1/s."""
        P = scipy.linalg.solve_continuous_lyapunov(self.A, -self.B @ self.B.T)
        return 0.5 * (P + P.T)


def gust_filter(mean_speed: float, wind: WindParams) -> GustFilter:
    """The wind-load filter of a mean speed and a model's wind constants.

    Parameters
    ----------
    mean_speed : float
        vbar, m/s, > 0.
    wind : WindParams
        ``L_u``, ``kappa`` and the admittance (kind, area, corners).
    """
    dav = davenport_filter(mean_speed, wind.L_u, wind.kappa)
    adm = admittance_filter(
        wind.admittance,
        mean_speed,
        wind.admittance_area,
        wind.admittance_poles_hz,
        wind.admittance_zeros_hz,
    )
    if adm is None:
        return GustFilter(dav, None, dav.A, dav.B, dav.C, dav.C)
    n, m = dav.order, adm.order
    A = np.zeros((n + m, n + m))
    A[:n, :n] = dav.A
    A[n:, :n] = adm.B @ dav.C
    A[n:, n:] = adm.A
    B = np.vstack([dav.B, np.zeros((m, 1))])
    C = np.hstack([dav.C, np.zeros((1, m))])
    C_e = np.hstack([np.zeros((1, n)), adm.C])
    return GustFilter(dav, adm, A, B, C, C_e)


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
        Output matrix, m/s per unit of w (m s^-1/2): the free-stream gust.
    C_e : ndarray, (1, n)
        The effective gust (``C`` for a filter without an admittance).
    """

    dt: float
    Ad: np.ndarray
    Qd: np.ndarray
    P: np.ndarray
    C: np.ndarray
    C_e: np.ndarray

    def __post_init__(self) -> None:
        for name in ("Ad", "Qd", "P", "C", "C_e"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))


def discretize_filter(filt: DavenportFilter | GustFilter, dt: float) -> DiscreteGustFilter:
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


def _discretize(filt: DavenportFilter | GustFilter, dt: float) -> DiscreteGustFilter:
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
    C_e = filt.C_e if isinstance(filt, GustFilter) else filt.C
    return DiscreteGustFilter(dt, Ad, Qd, filt.stationary_covariance(), filt.C, C_e)


def _psd_factor(M: np.ndarray) -> np.ndarray:
    """L with ``L L^T = M`` for a symmetric positive semidefinite M (eigen-decomposition)."""
    w, V = np.linalg.eigh(M)
    return V * np.sqrt(np.clip(w, 0.0, None))
