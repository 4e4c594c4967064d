"""The IPOPT stage under hard constraints, and of the stationary objective.

Owns the nonlinear programme IPOPT solves after the global stage: the objective with its exact
gradient (the stationary RMS by Lyapunov sensitivities, or the simulated RMS by the adjoint),
the smooth constraint rows of lct_opt.tuning.smooth with their exact Jacobians, the
deterministic evaluation budget, and the best feasible point seen. Co-tuned weights are held
(the synthesis has no derivative). Must not evaluate loops itself: every number comes from
lct_opt.tuning.objective.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from lct_opt.controllers.parameters import MOVES_SWITCH
from lct_opt.io.errors import SynthesisError
from lct_opt.tuning.constraints import SmoothLayout
from lct_opt.tuning.ipopt_callback import ProgressFn, VectorCallback
from lct_opt.tuning.sensitivity import SMOOTH_PARAMS
from lct_opt.tuning.smooth import make_layout
from lct_opt.tuning.spec import TuningSpec

FEASIBILITY_TOL = 1e-9
"""A point is feasible for the polish when every (normalised) row is >= -FEASIBILITY_TOL."""


class _Problem:
    """Objective, constraint rows and their Jacobians over the free unit-box coordinates.

    Evaluates everything at once per point (IPOPT asks for values and derivatives apart),
    counts evaluations against the budget, and keeps the best feasible full point.
    """

    def __init__(self, obj, spec: TuningSpec, x0: np.ndarray, free: np.ndarray, K, progress):
        self.obj, self.spec, self.free, self.K = obj, spec, free, K
        self.x_full = x0.copy()
        self.layout: SmoothLayout | None = None
        self.budget = spec.optimizer.ipopt_evals
        self.progress = progress
        self.worst = spec.objective == "worst" and len(obj.scenarios) > 1
        self.n = 0
        self.best_f = np.inf
        self.best_x: np.ndarray | None = None
        self._key: bytes | None = None
        self._val: tuple[np.ndarray, ...] = ()

    def full(self, v: np.ndarray) -> np.ndarray:
        u = self.x_full.copy()
        u[self.free] = np.clip(v, 0.0, 1.0)
        return u

    def objective(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        obj = self.obj
        if self.spec.objective == "stationary":
            return obj.stationary_value_and_jacobian(u, hinf=self.K)
        return obj.value_and_jacobian(u, 1e-9, 1.0, hinf=self.K)  # the exact switch

    def __call__(self, v: np.ndarray) -> tuple[np.ndarray, ...]:
        key = v.tobytes()
        if key == self._key:
            return self._val
        S, m, d = (
            len(self.obj.scenarios),
            self.layout.size if self.layout else 0,
            int(self.free.sum()),
        )
        if self.n >= self.budget:  # budget used: "cannot evaluate", at no cost
            return (np.full(S, np.nan), np.zeros((S, d)), np.full(m, np.nan), np.zeros((m, d)))
        u = self.full(v)
        try:
            F, JF = self.objective(u)
            G, JG = np.zeros(0), np.zeros((0, len(u)))
            if self.layout is not None and self.layout.size:
                G, JG = self.obj.constraint_rows(u, self.layout, hinf=self.K)
        except (ValueError, np.linalg.LinAlgError):
            # a loop on the edge of stability (a Lyapunov series that does not converge, a
            # singular solve): "cannot evaluate here", as for an unstable loop
            F, JF = np.full(S, np.nan), np.zeros((S, len(u)))
            G, JG = np.full(m, np.nan), np.zeros((m, len(u)))
        self.n += 1
        finite = all(np.all(np.isfinite(a)) for a in (F, G, JF[:, self.free], JG[:, self.free]))
        if not finite:
            # "cannot evaluate here" (an unstable loop): IPOPT cuts its step back
            F, JF = np.full(S, np.nan), np.zeros_like(JF)
            G, JG = np.full(G.size, np.nan), np.zeros_like(JG)
        else:
            agg = float(np.max(F) if self.worst else np.mean(F))
            feasible = not G.size or float(np.min(G)) >= -FEASIBILITY_TOL
            if feasible and agg < self.best_f:
                self.best_f, self.best_x = agg, u.copy()
        self._key = key
        self._val = (F, JF[:, self.free], G, JG[:, self.free])
        if self.progress:
            self.progress(
                {"stage": "ipopt", "grads": self.obj.n_grads, "smoothed": float(np.nanmean(F))}
            )
        return self._val


def _solve(prob: _Problem, v0: np.ndarray, max_iter: int) -> dict[str, Any]:
    """One IPOPT run from ``v0`` on the current layout: status, iterations, multipliers."""
    d, S = v0.size, len(prob.obj.scenarios)
    m = prob.layout.size if prob.layout is not None else 0
    fcb = VectorCallback("lct_cpolish_f", lambda v: prob(v)[:2], d, S)
    u = ca.MX.sym("u", d)
    F = fcb(u)
    g_parts, lbg, ubg = [], [], []
    gcb = None
    if m:
        gcb = VectorCallback("lct_cpolish_g", lambda v: prob(v)[2:], d, m)
        g_parts.append(gcb(u))
        lbg.append(np.zeros(m))
        ubg.append(np.full(m, np.inf))
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "show_eval_warnings": False,
        "ipopt.sb": "yes",
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.max_iter": max_iter,
        "ipopt.tol": 1e-8,
        "ipopt.acceptable_tol": 1e-5,
    }
    x0, lbx, ubx = v0, np.zeros(d), np.ones(d)
    if prob.worst:
        t = ca.MX.sym("t")
        x = ca.vertcat(u, t)
        g_parts.insert(0, F - t)
        lbg.insert(0, np.full(S, -np.inf))
        ubg.insert(0, np.zeros(S))
        f = t
        f0 = prob(v0)[0]
        x0 = np.r_[v0, np.nanmax(f0) if np.any(np.isfinite(f0)) else 0.0]
        lbx, ubx = np.r_[lbx, -np.inf], np.r_[ubx, np.inf]
    else:
        x, f = u, ca.sum1(F) / S
    nlp = {"x": x, "f": f, "g": ca.vertcat(*g_parts) if g_parts else ca.MX(0, 1)}
    solver = ca.nlpsol("lct_cpolish", "ipopt", nlp, opts)
    try:
        sol = solver(
            x0=x0,
            lbx=lbx,
            ubx=ubx,
            lbg=np.concatenate(lbg) if lbg else [],
            ubg=np.concatenate(ubg) if ubg else [],
        )
        lam = np.array(sol["lam_g"]).ravel()[S if prob.worst else 0 :]
    except RuntimeError as exc:
        if prob.n < prob.budget:
            raise
        return {
            "status": f"evaluation budget ({prob.budget}) used: {type(exc).__name__}",
            "iterations": None,
        }
    stats = solver.stats()
    out: dict[str, Any] = {
        "status": stats.get("return_status"),
        "iterations": stats.get("iter_count"),
    }
    if m and prob.layout is not None:
        out["multipliers"] = _multipliers(prob.layout.labels, lam)
    return out


def _multipliers(labels, lam: np.ndarray) -> dict[str, float]:
    """The largest IPOPT multiplier per constraint (> 0 where a row is active at the end)."""
    out: dict[str, float] = {}
    for label, x in zip(labels, np.abs(lam), strict=False):
        name = label.split("@")[0].split(":")[0]
        out[name] = max(out.get(name, 0.0), float(x))
    return out


def free_coordinates(spec: TuningSpec) -> np.ndarray:
    """Which coordinates IPOPT moves: gains with a loop derivative; never co-tuned weights, and
    not the switch parameters (the exact switch is kept; the linear loop has none)."""
    return np.array([p.name in SMOOTH_PARAMS and p.name not in MOVES_SWITCH for p in spec.params])


def polish_constrained(
    obj, spec: TuningSpec, x0: np.ndarray, progress: ProgressFn | None
) -> tuple[np.ndarray, dict[str, Any]]:
    """IPOPT from ``x0`` with the spec's hard constraints as smooth inequalities.

    Returns the best point IPOPT visited where every row holds, once checked against every
    constraint as the global stage checks candidates (``x0`` when none), and what the stage
    did. IPOPT runs for at most ``ipopt_iter`` iterations and ``ipopt_evals`` evaluations.
    """
    opt = spec.optimizer
    free = free_coordinates(spec)
    info: dict[str, Any] = {
        "stage": "ipopt",
        "polished": [p.name for p, f in zip(spec.params, free, strict=True) if f],
    }
    if not free.any():
        return x0, {**info, "status": "nothing to polish", "iterations": 0}
    try:
        K = obj.hinf_for(obj.candidate(x0))
    except SynthesisError as exc:
        return x0, {**info, "status": f"skipped: synthesis failed at the start ({exc})"}
    prob = _Problem(obj, spec, x0, free, K, progress)
    if obj.constraints is not None:
        prob.layout = make_layout(obj.constraints)
    run = _solve(prob, x0[free], opt.ipopt_iter)
    if prob.n >= prob.budget:
        run["status"] = f"evaluation budget ({prob.budget}) used; IPOPT said {run['status']}"
    best, best_f = x0, np.inf
    if prob.best_x is not None:
        # judged by every constraint, as the global stage judges candidates
        ev = obj.evaluate(prob.best_x)
        if ev.feasible:
            best, best_f = prob.best_x, float(ev.value)
    return best, {
        **info,
        "status": run["status"],
        "iterations": run["iterations"],
        "multipliers": run.get("multipliers", {}),
        "gradient_evaluations": int(prob.n),
        "verified_objective": float(best_f),
        "constraint_rows": prob.layout.size if prob.layout is not None else 0,
    }
