"""Exact derivatives of the linear fine-tracking loop's matrices with respect to the tuned gains.

Owns the CasADi Jacobians of the controller's discrete matrices (Ac, Bc, Cc, Dc) with respect
to the loop's scalar parameters and the LQR-DOB gain K1, chained through the Riccati equation
for Q and R (implicit function theorem, :func:`lct_opt.controllers.lqr_dob_sensitivity`), and the
closed loop around any plant with its derivative. Must not evaluate objectives or constraints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from lct_opt.controllers import lqr_dob_sensitivity
from lct_opt.controllers.parameters import IN_LOOP, THROUGH_RICCATI, TUNABLE
from lct_opt.loop.inputs import DiscretePlant
from lct_opt.loop.step import controller_step_expr
from lct_opt.loop.structure import C_NAMES, CI, LoopStructure
from lct_opt.model.plant import RAD2ARCSEC

SMOOTH_PARAMS = tuple(n for n in TUNABLE if n in IN_LOOP or n in THROUGH_RICCATI)
"""Gain parameters with a derivative through the linear loop (delta_h has a zero one: the
linear loop is in fine tracking for good)."""

_CTRL_MATS = ("AK", "BK", "CK", "DK", "CKpinv", "Agd", "Bgd", "K1")
"""The matrix inputs of the controller step (the plant's are not used by it)."""


@dataclass(frozen=True, eq=False)
class ControllerLinearization:
    """The discrete controller of a fine-tracking loop and its derivatives.

    ``x_c+ = Ac x_c + Bc y``, ``u_c = Cc x_c + Dc y`` with y = [theta_A (rad), omega_A (rad/s),
    theta_m (rad)] and u_c in V, on the controller's active states; the reference is zero.

    Attributes
    ----------
    Ac, Bc, Cc, Dc : ndarray
        (n, n), (n, 3), (1, n), (1, 3).
    dAc, dBc, dCc, dDc : ndarray
        Their derivatives with respect to each of ``names``, stacked first: (d, n, n), ...
    names : tuple of str
        Parameters the derivatives are taken with respect to (gain-set units).
    dt : float
        Controller step, s.
    """

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    dAc: np.ndarray
    dBc: np.ndarray
    dCc: np.ndarray
    dDc: np.ndarray
    names: tuple[str, ...]
    dt: float

    @property
    def order(self) -> int:
        return int(self.Ac.shape[0])

    def closed_loop(self, plant: DiscretePlant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closed loop [x; x_c] around ``plant``: (A, Bd per N m, Ce to the error in arcsec)."""
        n, n_c = plant.n_states, self.order
        A = np.zeros((n + n_c, n + n_c))
        A[:n, :n] = plant.Ad + plant.Bu @ self.Dc @ plant.Cy
        A[:n, n:] = plant.Bu @ self.Cc
        A[n:, :n] = self.Bc @ plant.Cy
        A[n:, n:] = self.Ac
        Bd = np.vstack([plant.Bw, np.zeros((n_c, 1))])
        Ce = np.hstack([-RAD2ARCSEC * plant.Cy[:1], np.zeros((1, n_c))])
        return A, Bd, Ce

    def closed_loop_derivative(self, plant: DiscretePlant) -> np.ndarray:
        """d A / d names, (d, n + n_c, n + n_c), for the closed loop of :meth:`closed_loop`."""
        n, n_c, d = plant.n_states, self.order, len(self.names)
        dA = np.zeros((d, n + n_c, n + n_c))
        dA[:, :n, :n] = plant.Bu[None] @ self.dDc @ plant.Cy[None]
        dA[:, :n, n:] = plant.Bu[None] @ self.dCc
        dA[:, n:, :n] = self.dBc @ plant.Cy[None]
        dA[:, n:, n:] = self.dAc
        return dA

    def noise_input(self, plant: DiscretePlant, channel: int) -> tuple[np.ndarray, np.ndarray]:
        """Closed-loop input of noise on measurement ``channel`` and its derivative.

        Returns ``b`` (n + n_c,) and ``db`` (d, n + n_c): ``[Bu Dc[:, j]; Bc[:, j]]``.
        """
        b = np.concatenate([plant.Bu[:, 0] * self.Dc[0, channel], self.Bc[:, channel]])
        db = np.concatenate(
            [plant.Bu[None, :, 0] * self.dDc[:, 0, channel][:, None], self.dBc[:, :, channel]],
            axis=1,
        )
        return b, db


@lru_cache(maxsize=32)
def _jacobian_function(structure: LoopStructure, dt: float, derivatives: bool) -> ca.Function:
    """``(*mats, c) -> (Jcc, Jcy, Juc, Juy[, their d/dc, their d/dvec(K1)])`` of the linear
    step (the derivatives only when asked for)."""
    nk = structure.nk
    shapes = {
        "AK": (nk, nk),
        "BK": (nk, 1),
        "CK": (1, nk),
        "DK": (1, 1),
        "CKpinv": (nk, 1),
        "Agd": (3, 3),
        "Bgd": (3, 1),
        "K1": (1, 3),
    }
    m = {n: ca.SX.sym(n, *shapes[n]) for n in _CTRL_MATS}
    cs = ca.SX.sym("cs", structure.n_ctrl)
    y = ca.SX.sym("y", 3)
    c = ca.SX.sym("c", len(C_NAMES))
    u, cs_next, _ = controller_step_expr(structure, cs, y, m, c, dt, "linear")
    J = [ca.jacobian(cs_next, cs), ca.jacobian(cs_next, y), ca.jacobian(u, cs), ca.jacobian(u, y)]
    outs = list(J)
    if derivatives:
        outs += [ca.jacobian(ca.vec(M), c) for M in J]
        outs += [ca.jacobian(ca.vec(M), ca.vec(m["K1"])) for M in J]
    return ca.Function("lct_ctrl_sens", [*[m[n] for n in _CTRL_MATS], c], outs)


def _unvec(cols: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Columns of d vec(M) (CasADi's column-major vec) as a stack of (rows, cols) matrices."""
    return np.stack([np.reshape(cols[:, k], shape, order="F") for k in range(cols.shape[1])])


def linearize_controller(setup, model, dt: float, names: Sequence[str]) -> ControllerLinearization:
    """The discrete controller of ``setup`` in fine tracking, with exact d/d ``names``.

    Ideal sampling only (the controller at the plant step ``dt``).

    Parameters
    ----------
    setup : lct_opt.loop.setup.ControllerSetup
    model : lct_opt.model.params.ModelData
        The nominal model (the controller's constants).
    dt : float
        Step, s.
    names : sequence of str
        Parameters of :data:`SMOOTH_PARAMS` to differentiate with respect to.

    Raises
    ------
    ValueError
        For a sampled-data structure or a parameter without a derivative.
    """
    from lct_opt.model.scenario import Scenario

    structure = setup.structure
    if not structure.sampling.ideal:
        raise ValueError("the linear-loop derivatives need ideal sampling")
    bad = [n for n in names if n not in SMOOTH_PARAMS]
    if bad:
        raise ValueError(f"no loop derivative for {bad}; use {SMOOTH_PARAMS}")
    sc = Scenario("linear", 0.0, 0.0, 0, dt=dt, horizon=max(20.0, 10 * dt))
    inputs = setup.inputs(model, sc).with_c(r=0.0)
    f = _jacobian_function(structure, dt, bool(names))
    res = f(*[inputs.mats[n] for n in _CTRL_MATS], inputs.c)
    out = [np.array(M, dtype=float) for M in (res if isinstance(res, list | tuple) else [res])]
    Jcc, Jcy, Juc, Juy = out[:4]
    idx = [i - structure.n_plant for i in structure.active_states() if i >= structure.n_plant]
    sel = np.ix_(idx, idx)
    if not names:
        n_a = len(idx)
        return ControllerLinearization(
            Jcc[sel],
            Jcy[idx, :],
            Juc[:, idx],
            Juy,
            np.zeros((0, n_a, n_a)),
            np.zeros((0, n_a, 3)),
            np.zeros((0, 1, n_a)),
            np.zeros((0, 1, 3)),
            (),
            dt,
        )
    dAc, dBc, dCc, dDc = _derivatives(setup, model, dt, names, out[4:], idx)
    return ControllerLinearization(
        Ac=Jcc[sel],
        Bc=Jcy[idx, :],
        Cc=Juc[:, idx],
        Dc=Juy,
        dAc=dAc,
        dBc=dBc,
        dCc=dCc,
        dDc=dDc,
        names=tuple(names),
        dt=dt,
    )


def _derivatives(
    setup, model, dt: float, names: Sequence[str], jac: list[np.ndarray], idx: list[int]
) -> tuple[np.ndarray, ...]:
    """d(Ac, Bc, Cc, Dc)/d names on the active states ``idx``, stacked per name.

    ``jac`` holds the CasADi Jacobians of vec(Jcc, Jcy, Juc, Juy) with respect to ``c`` and
    then to vec(K1); Q and R reach the loop through K1 and K_r (their implicit-function
    derivatives from :func:`lct_opt.controllers.lqr_dob_sensitivity`).
    """
    n_full = setup.structure.n_ctrl
    shapes = [(n_full, n_full), (n_full, 3), (1, n_full), (1, 3)]
    dc = [_unvec(M, s) for M, s in zip(jac[:4], shapes, strict=True)]
    dk = [_unvec(M, s) for M, s in zip(jac[4:8], shapes, strict=True)]
    g = setup.gains
    if any(n in THROUGH_RICCATI for n in names):
        _, dK1, dKr = lqr_dob_sensitivity(model.plant, g.Q, g.R, dt, g.feedforward_gain)
    per_name = []
    for name in names:
        if name in THROUGH_RICCATI:
            row = THROUGH_RICCATI.index(name)
            per_name.append(
                [
                    np.tensordot(dK1[row], k, axes=(0, 0)) + dKr[row] * cc[CI["K_r"]]
                    for cc, k in zip(dc, dk, strict=True)
                ]
            )
        else:
            per_name.append([cc[CI[name]] for cc in dc])
    out = []
    for k, (rows, cols) in enumerate(((True, True), (True, False), (False, True), (False, False))):
        arr = np.stack([p[k] for p in per_name])
        if rows:
            arr = arr[:, idx, :]
        if cols:
            arr = arr[:, :, idx]
        out.append(arr)
    return tuple(out)
