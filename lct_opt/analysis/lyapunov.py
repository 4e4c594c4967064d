"""Discrete Lyapunov equations solved accurately for lightly damped loops.

Owns the solvers (Smith doubling, SciPy) and the output variance. Must not know the loop.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

LYAPUNOV_METHODS = ("doubling", "scipy")
"""Solvers of :func:`discrete_lyapunov`."""


def discrete_lyapunov(F: np.ndarray, W: np.ndarray, method: str = "doubling") -> np.ndarray:
    """Stationary covariance ``Pi = F Pi F^T + W`` of a stable discrete system.

    The state basis is first balanced (``scipy.linalg.matrix_balance``): the loop's states
    span many orders of magnitude (rad next to N m), and an unscaled solve loses the small
    pointing-error variance in round-off.

    ``method = "doubling"`` (default) sums the series ``Pi = sum_k F^k W F^kT`` by squaring,
    ``Pi_{j+1} = Pi_j + F_j Pi_j F_j^T``, ``F_{j+1} = F_j^2`` (Smith's method), until
    ``F_j`` vanishes: every term is positive semidefinite, so nothing cancels, and it stays
    accurate when eigenvalues crowd the unit circle (the H-inf loops have 1 - 1e-6, the gust
    filter 1 - 2e-6; about 27 squarings). ``method = "scipy"`` calls
    ``scipy.linalg.solve_discrete_lyapunov`` (bilinear transformation to a continuous
    equation), which loses about six digits there: on the H-inf loop the two differ by
    5e-6 relative, and the doubling agrees with a frequency-domain integral to 4e-11.

    Parameters
    ----------
    F : ndarray, (n, n)
        Transition matrix, spectral radius < 1.
    W : ndarray, (n, n)
        Drive covariance, symmetric positive semidefinite.
    method : {"doubling", "scipy"}

    Returns
    -------
    ndarray, (n, n)
        Pi, symmetric.

    Raises
    ------
    ValueError
        Unknown method, or the doubling did not converge in 64 squarings (F not stable).
    """
    if method not in LYAPUNOV_METHODS:
        raise ValueError(f"method must be one of {LYAPUNOV_METHODS}")
    _, (d, _) = scipy.linalg.matrix_balance(F, permute=False, separate=True)
    d = np.asarray(d, dtype=float)
    Fs = F * d[None, :] / d[:, None]
    Pi = W / np.outer(d, d)
    if method == "scipy":
        Pi = scipy.linalg.solve_discrete_lyapunov(Fs, Pi)
    else:
        M = Fs
        for _ in range(64):
            Pi = Pi + M @ Pi @ M.T
            M = M @ M
            if not np.all(np.isfinite(M)):
                break
            if float(np.max(np.abs(M))) < 1e-20:
                break
        else:
            raise ValueError("the doubling did not converge: is F stable (spectral radius < 1)?")
        if not np.all(np.isfinite(Pi)):
            raise ValueError("the doubling overflowed: is F stable (spectral radius < 1)?")
    Pi = 0.5 * (Pi + Pi.T)
    return Pi * np.outer(d, d)


def _output_variance(F: np.ndarray, W: np.ndarray, H: np.ndarray) -> float:
    """``H Pi H^T`` with ``Pi = F Pi F^T + W`` (:func:`discrete_lyapunov`), unit of H^2."""
    Pi = discrete_lyapunov(F, W)
    return max(float((H @ Pi @ H.T).item()), 0.0)
