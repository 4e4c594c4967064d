"""cvxpy plumbing of the LMI modules: lazy import, Clarabel solve, helpers; formulates no SDP.

Owns the one place cvxpy is imported and solved with. Must not formulate a synthesis problem
(that is :mod:`lct_opt.synth.lmi`, :mod:`lct_opt.synth.lmi_df` and
:mod:`lct_opt.synth.lqr_sdp`), and must not be imported outside those modules.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from lct_opt.io.errors import SynthesisError

SOLVED = ("optimal", "optimal_inaccurate")
"""Clarabel statuses whose solution is used (every candidate is checked independently)."""


def load_cvxpy() -> Any:
    """Import cvxpy lazily and check that Clarabel is available.

    Returns
    -------
    module
        The ``cvxpy`` module.

    Raises
    ------
    SynthesisError
        When cvxpy or Clarabel is missing, saying what to install.
    """
    try:
        import cvxpy as cp
    except ImportError as exc:  # pragma: no cover - cvxpy is a dependency
        raise SynthesisError(
            "the LMI route needs cvxpy and clarabel: pip install cvxpy clarabel"
        ) from exc
    if "CLARABEL" not in cp.installed_solvers():  # pragma: no cover
        raise SynthesisError("the LMI route needs the Clarabel solver: pip install clarabel")
    return cp


def solve_sdp(problem: Any, cp: Any, time_limit_s: float) -> str:
    """Solve with Clarabel; return the status (never raises on solver failure).

    cvxpy's "solution may be inaccurate" warning is silenced: every candidate is checked
    independently afterwards, and the status is kept in the result.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            problem.solve(solver=cp.CLARABEL, time_limit=time_limit_s, max_iter=400)
        except cp.error.SolverError:
            return "solver_error"
    return str(problem.status)


def sym(M: Any) -> Any:
    """Symmetric part (M + M^T) / 2 of a cvxpy expression or an array."""
    return (M + M.T) / 2


def whiten(Y: np.ndarray, floor: float = 1e-12) -> np.ndarray:
    """T with T T^T = Y (eigenvalues floored at floor * max)."""
    w, U = np.linalg.eigh((Y + Y.T) / 2)
    w = np.maximum(w, w.max() * floor)
    return U * np.sqrt(w)[None, :]


def psd_sqrt(M: np.ndarray) -> np.ndarray:
    """Symmetric square root of the positive semidefinite part of M."""
    w, U = np.linalg.eigh((M + M.T) / 2)
    return (U * np.sqrt(np.clip(w, 0.0, None))[None, :]) @ U.T
