"""The bridge from NumPy objectives to IPOPT: a CasADi callback with an exact Jacobian, and the
progress callback type of the tuners.

Owns :class:`VectorCallback` (a vector function and its Jacobian, evaluated in NumPy, as a
CasADi Function that nlpsol can call) and :data:`ProgressFn`. Must not optimise: the tuners
(:mod:`lct_opt.tuning.optimizers`, :mod:`lct_opt.tuning.constrained_polish`) do.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

ProgressFn = Callable[[dict], None]
"""Called with one dict per optimiser update: ``stage`` (``start``, ``cma``, ``de``,
``ipopt``, ``score``), ``evals`` (evaluations done in that stage), ``best`` (the best EXACT
objective so far, arcsec: never a smoothed trial value) and, for IPOPT, ``smoothed`` (its
current smoothed trial value, arcsec) and ``budget``; for ``score``, ``total``."""


class VectorCallback(ca.Callback):
    """CasADi view of the per-scenario smoothed objective, with its exact Jacobian."""

    def __init__(self, name: str, fun, n: int, m: int, jac: bool = True) -> None:
        ca.Callback.__init__(self)
        self._fun, self._n, self._m, self._jac = fun, n, m, jac
        self._jac_cb: VectorCallback | None = None  # kept alive while CasADi holds it
        self.construct(name, {})

    def get_n_in(self) -> int:
        return 1 if self._jac else 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._n if i == 0 else self._m, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._m, 1) if self._jac else ca.Sparsity.dense(self._m, self._n)

    def eval(self, arg):
        F, J = self._fun(np.array(arg[0]).ravel())
        return [F if self._jac else J]

    def has_jacobian(self) -> bool:
        return self._jac

    def get_jacobian(self, name, inames, onames, opts):
        self._jac_cb = VectorCallback(name, self._fun, self._n, self._m, jac=False)
        return self._jac_cb
