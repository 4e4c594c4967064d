"""Minimum-phase rational filters with real poles and zeros: the fit and the realisation.

Owns what the Davenport gust fit and the aerodynamic-admittance fit share: the log-magnitude
of ``K prod(1 + s/z_i) / prod(1 + s/p_i)`` (one zero fewer than poles), its least-squares fit
to a target shape in dB, and the cascade realisation of such a filter as a lower-triangular
state-space system. Must not know what the shapes mean.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

LN10 = math.log(10.0)


def log_response_db(theta: np.ndarray, lx: np.ndarray) -> np.ndarray:
    """``10 log10 |G(jx)|^2`` of ``G = K prod(1 + s/z) / prod(1 + s/p)``, dB.

    Parameters
    ----------
    theta : ndarray, (2 n,)
        ``ln[K, p_1..p_n, z_1..z_{n-1}]``.
    lx : ndarray
        ``ln x`` of the frequencies, any shape.
    """
    n = theta.size // 2
    lp, lz = theta[1 : 1 + n], theta[1 + n :]
    lxc = lx[..., None]
    val = (
        2.0 * theta[0]
        + np.sum(np.logaddexp(0.0, 2.0 * (lxc - lz)), axis=-1)
        - np.sum(np.logaddexp(0.0, 2.0 * (lxc - lp)), axis=-1)
    )
    return val * (10.0 / LN10)


def fit_log_magnitude(
    target_db: Callable[[np.ndarray], np.ndarray],
    theta0: np.ndarray,
    x_range: tuple[float, float],
    n_points: int = 400,
    fix_gain: bool = False,
) -> np.ndarray:
    """Least-squares fit of :func:`log_response_db` to ``target_db`` over ``x_range``.

    Levenberg-Marquardt on the dB error at ``n_points`` log-spaced points, over the logs of
    the gain, poles and zeros, so every pole and zero stays real and negative. The start is
    the caller's, so the result is deterministic.

    Parameters
    ----------
    target_db : callable
        ``ln x -> 10 log10 |target|^2``, dB.
    theta0 : ndarray, (2 n,)
        Start, ``ln[K, p, z]``.
    x_range : tuple of float
        Fitted range of x.
    n_points : int
    fix_gain : bool
        Hold ``K`` at ``exp(theta0[0])`` (a unit DC gain, for instance).

    Returns
    -------
    ndarray, (2 n,)
        The fitted ``ln[K, p, z]``.
    """
    import scipy.optimize  # only needed to refit; kept out of the import of this module

    lx = np.log(np.geomspace(*x_range, n_points))
    target = target_db(lx)
    k0 = theta0[:1]

    def resid(th: np.ndarray) -> np.ndarray:
        full = np.concatenate([k0, th]) if fix_gain else th
        return log_response_db(full, lx) - target

    start = theta0[1:] if fix_gain else theta0
    sol = scipy.optimize.least_squares(
        resid, start, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=50_000
    )
    return np.concatenate([k0, sol.x]) if fix_gain else sol.x


def cascade(
    gain: float, poles: np.ndarray, zeros: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State-space realisation of ``gain prod(1 + s/z_i) / prod(1 + s/p_i)``, poles in rad/s.

    Section 0 is the low-pass ``p/(s + p)`` with the largest pole; sections 1..n-1 are
    lead-lags ``(1 + s/z)/(1 + s/p)`` pairing the ascending zeros with the remaining
    ascending poles. ``A`` is lower triangular with the poles on its diagonal, and every state
    is a low-pass of its section's input with unit DC gain.

    Parameters
    ----------
    gain : float
    poles : ndarray, (n,)
        Pole magnitudes p_i > 0, rad/s, ascending.
    zeros : ndarray, (n - 1,)
        Zero magnitudes z_i > 0, rad/s, ascending.

    Returns
    -------
    A, B, C : ndarray
        (n, n), (n, 1), (1, n).
    """
    poles = np.asarray(poles, dtype=float)
    zeros = np.asarray(zeros, dtype=float)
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
    return A, B, gain * c[None, :]
