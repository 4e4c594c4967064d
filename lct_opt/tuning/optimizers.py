"""Optimisers behind one interface: CMA-ES or differential evolution, IPOPT, and two-stage.

Owns the search over the unit box, checkpoints and resume, and the TuneResult. Builds on
lct_opt.tuning.objective for every number; reports use the exact (unsmoothed) switch only.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from lct_opt.controllers.gains import GainSet
from lct_opt.controllers.parameters import MOVES_SWITCH, TUNABLE
from lct_opt.io.errors import ConfigError
from lct_opt.tuning.checkpoint import Checkpoint, CheckpointState, Generation
from lct_opt.tuning.constraint_report import ConstraintReport, InfeasibleError
from lct_opt.tuning.ipopt_callback import ProgressFn, VectorCallback
from lct_opt.tuning.objective import INFEASIBLE_COST, TuningObjective, candidate_record
from lct_opt.tuning.spec import MODEL_OBJECTIVES, TuningSpec

_CK_FIX = "delete the checkpoint, or run without --resume"


@dataclass(frozen=True)
class TuneResult:
    """Outcome of one tuning run.

    Attributes
    ----------
    gains : GainSet
        The tuned gain set.
    scenarios : list of str
    train_rms, heldout_rms : dict
        Scenario to per-seed RMS (arcsec) of the tuned set, exact switch.
    baseline_train_rms, baseline_heldout_rms : dict
        The same for the base gain set.
    objective, baseline_objective : float
        Training objective, arcsec (tuned, base).
    method : str
    n_evals, n_grads : int
        Exact evaluations and gradient evaluations.
    stages : list of dict
        What each stage did.
    wall_s : float
    hinf : StateSpaceController or None
        The H-inf controller of the tuned set (re-synthesised when weights are co-tuned;
        None: the base one).
    cotuned : dict
        The co-tuned weights, the H-inf gain below 1 rad/s beside K_p, and the synthesis
        statistics (empty without co-tuning).
    constraints : ConstraintReport or None
        The refined hard constraints of the tuned set (specs with ``[constraints]``).
    constraint_provenance : dict
        The constraint spec and the ensemble drawn (empty without constraints).
    search_objective : float
        The spec's own objective at the tuned point, arcsec (for ``stationary`` the exact
        stationary RMS, with the quantisation noise when the spec adds it).
    """

    gains: GainSet
    scenarios: list[str]
    train_rms: dict[str, list[float]]
    heldout_rms: dict[str, list[float]]
    baseline_train_rms: dict[str, list[float]]
    baseline_heldout_rms: dict[str, list[float]]
    objective: float
    baseline_objective: float
    method: str
    n_evals: int
    n_grads: int
    stages: list[dict] = field(default_factory=list)
    wall_s: float = 0.0
    hinf: Any = None
    cotuned: dict = field(default_factory=dict)
    constraints: ConstraintReport | None = None
    constraint_provenance: dict = field(default_factory=dict)
    search_objective: float = math.nan

    @staticmethod
    def _mean(d: dict[str, list[float]], worst: bool = False) -> float:
        vals = [float(np.mean(v)) for v in d.values()]
        return float(np.max(vals) if worst else np.mean(vals))

    @property
    def heldout(self) -> float:
        return self._mean(self.heldout_rms)

    @property
    def baseline_heldout(self) -> float:
        return self._mean(self.baseline_heldout_rms)


def _new_cma(spec: TuningSpec, x0: np.ndarray):
    """A fresh CMA-ES instance in the unit box, seeded from the spec (deterministic)."""
    import cma

    opt = spec.optimizer
    opts = {
        "bounds": [0.0, 1.0],
        "seed": opt.seed,
        "verbose": -9,
        "maxfevals": opt.global_evals,
        "tolx": 1e-4,
        "tolfun": 1e-5,
    }
    if opt.popsize:
        opts["popsize"] = opt.popsize
    np.random.seed(opt.seed)  # noqa: NPY002  (cma draws from the global generator)
    return cma.CMAEvolutionStrategy(list(x0), opt.sigma0, opts)


def _replay(es, state: CheckpointState, ck: Checkpoint) -> list[Generation]:
    """Feed the stored generations to a fresh CMA-ES made with the same seed.

    The optimiser asks for the same points again (it is deterministic), and is told the
    stored values instead of evaluating them; a checkpoint whose points differ from what
    the optimiser asks for is not this run's and is refused.
    """
    for i, g in enumerate(state.generations):
        X = es.ask()
        if np.asarray(X).shape != np.shape(g.X) or not np.array_equal(np.asarray(X), g.X):
            raise ConfigError(
                ck.path,
                f"generations[{i}].X",
                "the stored points are not those this run's optimiser asks for",
                _CK_FIX,
            )
        es.tell(X, list(g.f))
    return list(state.generations)


def _global_cma(
    obj: TuningObjective,
    spec: TuningSpec,
    x0: np.ndarray,
    ck: Checkpoint,
    state: CheckpointState | None,
    progress: ProgressFn | None,
) -> tuple[np.ndarray, float, dict]:
    opt = spec.optimizer
    es = _new_cma(spec, x0)
    if state is not None and state.stage == "global" and state.f0 is not None:
        f0, gens = state.f0, _replay(es, state, ck)
    else:
        f0, gens = obj.evaluate(x0).value, []
    best_x, best_f, evals = x0.copy(), f0, 1
    for g in gens:
        evals += len(g.f)
        k = int(np.argmin(g.f))
        if g.f[k] < best_f:
            best_x, best_f = np.array(g.X[k]), float(g.f[k])
    while not es.stop() and evals < opt.global_evals:
        X = es.ask()
        fs = [float(obj.evaluate(np.asarray(x)).value) for x in X]
        es.tell(X, fs)
        evals += len(X)
        k = int(np.argmin(fs))
        if fs[k] < best_f:
            best_x, best_f = np.asarray(X[k]).copy(), float(fs[k])
        gens.append(Generation(tuple(tuple(float(v) for v in x) for x in X), tuple(fs)))
        ck.save(CheckpointState("global", f0=float(f0), generations=tuple(gens)))
        if progress:
            progress({"stage": "cma", "evals": evals, "best": best_f})
    return best_x, best_f, {"stage": "cma", "evals": evals, "best": best_f}


def _global_de(
    obj: TuningObjective,
    spec: TuningSpec,
    x0: np.ndarray,
    ck: Checkpoint,
    state: CheckpointState | None,
    progress: ProgressFn | None,
) -> tuple[np.ndarray, float, dict]:
    import scipy.optimize

    opt = spec.optimizer
    d = len(x0)
    pop = max(opt.popsize or 10, 5)
    maxiter = max(1, opt.global_evals // (pop * d) - 1)
    best_f, evals = math.inf, 0

    def f(x: np.ndarray) -> float:
        nonlocal best_f, evals
        v = obj.evaluate(x).value
        evals += 1
        best_f = min(best_f, v)
        if progress:
            progress({"stage": "de", "evals": evals, "best": best_f})
        return v

    res = scipy.optimize.differential_evolution(
        f,
        [(0.0, 1.0)] * d,
        popsize=pop,
        maxiter=maxiter,
        seed=opt.seed,
        polish=False,
        x0=x0,
        tol=1e-6,
        updating="immediate",
    )
    return (
        np.asarray(res.x),
        float(res.fun),
        {"stage": "de", "evals": evals, "best": float(res.fun)},
    )


SWITCH_PARAMS = tuple(n for n in TUNABLE if n in MOVES_SWITCH)
"""Parameters that move the CSP switch time (held in an exact-switch polish)."""


def _polish_ipopt(
    obj: TuningObjective,
    spec: TuningSpec,
    x0: np.ndarray,
    progress: ProgressFn | None,
    best_exact: float = math.nan,
) -> tuple[np.ndarray, dict]:
    """IPOPT on the smoothed objective with the exact gradient (L-BFGS Hessian).

    Bounded by iterations and by a deterministic budget of objective evaluations (a line
    search that meets diverging runs can otherwise call the objective many times per
    iteration); on exhausting the budget the best point seen is returned. Progress reports
    carry ``best_exact`` (arcsec), the best exact objective before this stage, as ``best``.
    """
    opt = spec.optimizer
    worst = spec.objective == "worst" and len(obj.scenarios) > 1
    if opt.polish_switch == "exact":
        # The switch time depends on delta_h (and the hysteresis) only: with the exact switch
        # the objective is smooth in the other parameters, and delta_h stays where the global
        # stage put it. A sigmoid of width 1e-9 deg is the exact switch to working precision.
        free = np.array([p.name not in SWITCH_PARAMS for p in spec.params])
        eps, rel = 1e-9, 1.0
    else:
        free = np.ones(len(spec.params), dtype=bool)
        eps, rel = opt.smooth_eps, opt.smooth_rel
    fun = _PolishObjective(obj, x0, free, eps, rel, opt.ipopt_evals, worst, progress, best_exact)
    if int(free.sum()) == 0:
        return x0, {
            "stage": "ipopt",
            "status": "nothing to polish",
            "iterations": 0,
            "gradient_evaluations": 0,
            "smoothed_objective": float("nan"),
        }
    try:
        status, iters = _run_ipopt(fun, x0[free], len(obj.scenarios), worst, opt.ipopt_iter)
    except RuntimeError as exc:
        if fun.n < opt.ipopt_evals:
            raise
        status, iters = f"evaluation budget ({opt.ipopt_evals}) used: {type(exc).__name__}", None
    return fun.best_x, {
        "stage": "ipopt",
        "switch": opt.polish_switch,
        "polished": [p.name for p, f in zip(spec.params, free, strict=True) if f],
        "status": status,
        "iterations": iters,
        "gradient_evaluations": int(fun.n),
        "smoothed_objective": float(fun.best_f),
    }


class _PolishObjective:
    """The IPOPT stage's objective over the free unit-box coordinates.

    Called with the free coordinates, it returns the per-scenario smoothed RMS (arcsec) and
    its Jacobian; it keeps the last point (IPOPT asks for the value and the gradient apart),
    counts evaluations against ``budget`` and remembers the best full point seen.

    Attributes
    ----------
    n : int
        Evaluations so far.
    best_f : float
        Best aggregate (mean, or max when ``worst``) smoothed objective seen, arcsec.
    best_x : ndarray
        The full unit-box point where it was seen.
    """

    def __init__(
        self,
        obj: TuningObjective,
        x0: np.ndarray,
        free: np.ndarray,
        eps: float,
        rel: float,
        budget: int,
        worst: bool,
        progress: ProgressFn | None,
        best_exact: float = math.nan,
    ) -> None:
        self._obj, self._free, self._eps, self._rel = obj, free, eps, rel
        self._budget, self._worst, self._progress = budget, worst, progress
        self._best_exact = best_exact
        self._x_full = x0.copy()
        self._cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.n = 0
        self.best_f = float(np.inf)
        self.best_x = x0.copy()

    def __call__(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = v.tobytes()
        if key not in self._cache:
            if self.n >= self._budget:
                # Budget used: answer "cannot evaluate" at no cost, so IPOPT stops its line
                # search; the best point seen is what the stage returns.
                n_s = len(self._obj.scenarios)
                return np.full(n_s, np.nan), np.zeros((n_s, int(self._free.sum())))
            uc = self._x_full.copy()
            uc[self._free] = np.clip(v, 0.0, 1.0)
            F, J = self._obj.value_and_jacobian(uc, self._eps, self._rel)
            J = J[:, self._free]
            self.n += 1
            if not np.all(np.isfinite(F)):
                F = np.full_like(F, np.nan)
            else:
                agg = float(np.max(F) if self._worst else np.mean(F))
                if agg < self.best_f:
                    self.best_f, self.best_x = agg, uc.copy()
            self._cache.clear()
            self._cache[key] = (F, J)
            if self._progress:
                self._progress(
                    {
                        "stage": "ipopt",
                        "evals": self.n,
                        "budget": self._budget,
                        "grads": self._obj.n_grads,
                        "smoothed": float(np.nanmean(F)),
                        "best": self._best_exact,
                    }
                )
        return self._cache[key]


def _run_ipopt(
    fun: _PolishObjective, v0: np.ndarray, n_scenarios: int, worst: bool, max_iter: int
) -> tuple[str | None, int | None]:
    """Minimise the mean (or, when ``worst``, the max) of ``fun`` over [0, 1]^d from ``v0``.

    Returns IPOPT's return status and iteration count (None where it reports none). The max
    is posed in epigraph form: minimise t subject to F(u) <= t.
    """
    d = len(v0)
    cb = VectorCallback("lct_tune_obj", fun, d, n_scenarios)
    u = ca.MX.sym("u", d)
    F = cb(u)
    ipopt_opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "show_eval_warnings": False,
        "ipopt.sb": "yes",
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.max_iter": max_iter,
        "ipopt.tol": 1e-8,
        "ipopt.acceptable_tol": 1e-5,
    }
    if worst:
        t = ca.MX.sym("t")
        nlp = {"x": ca.vertcat(u, t), "f": t, "g": F - t}
        f0 = fun(v0)[0]
        solver = ca.nlpsol("lct_polish", "ipopt", nlp, ipopt_opts)
        solver(
            x0=np.r_[v0, np.nanmax(f0)],
            lbx=np.r_[np.zeros(d), -np.inf],
            ubx=np.r_[np.ones(d), np.inf],
            ubg=0.0,
        )
    else:
        nlp = {"x": u, "f": ca.sum1(F) / n_scenarios}
        solver = ca.nlpsol("lct_polish", "ipopt", nlp, ipopt_opts)
        solver(x0=v0, lbx=0.0, ubx=1.0)
    stats = solver.stats()
    return stats.get("return_status"), stats.get("iter_count")


def run_key(spec: TuningSpec, obj: TuningObjective) -> str:
    """Identity of a run for its checkpoint: spec, model, scenarios, base gains."""
    h = hashlib.sha256()
    h.update(spec.hash.encode())
    h.update(obj.model.hash.encode())
    for sc in obj.scenarios:
        h.update(sc.hash.encode())
    h.update(repr(obj.base.as_dict()).encode())
    return h.hexdigest()


def tune(
    obj: TuningObjective,
    heldout: TuningObjective,
    checkpoint: Path | None = None,
    resume: bool = False,
    progress: ProgressFn | None = None,
) -> TuneResult:
    """Run the spec's optimiser on ``obj`` and score the result on ``heldout``.

    Parameters
    ----------
    obj : TuningObjective
        On the training seeds.
    heldout : TuningObjective
        The same problem on the held-out seeds (scoring only).
    checkpoint : Path, optional
        Where to keep resumable state.
    resume : bool
        Continue from the checkpoint if it matches this run; otherwise start afresh.
    """
    t0 = time.perf_counter()
    spec = obj.spec
    ck = Checkpoint(checkpoint, run_key(spec, obj))
    if not resume:
        ck.clear()
    state = ck.load() if resume else None
    x_best, stages, fallbacks = _search(obj, ck, state, progress)
    x_best, report = _final_point(obj, [x_best, *fallbacks])
    cand = obj.candidate(x_best)
    K = obj.hinf_for(cand) if obj.synth is not None else None
    gains = cand.gains
    base = obj.base
    names = [sc.name for sc in obj.scenarios]
    scored = []
    jobs = ((obj, gains, K), (obj, base, None), (heldout, gains, K), (heldout, base, None))
    for k, (o, g, kk) in enumerate(jobs):
        if progress:
            progress({"stage": "score", "evals": k, "total": 4, "best": math.nan})
        scored.append(_per_seed(o, g, names, kk) if kk is not None else _per_seed(o, g, names))
    if progress:
        progress({"stage": "score", "evals": 4, "total": 4, "best": math.nan})
    (tr, ftr), (btr, fb), (ho, _), (bho, _) = scored
    ck.clear()
    return TuneResult(
        gains,
        names,
        tr,
        ho,
        btr,
        bho,
        ftr,
        fb,
        spec.optimizer.method,
        obj.n_evals,
        obj.n_grads,
        stages,
        time.perf_counter() - t0,
        hinf=K,
        cotuned=candidate_record(obj, x_best),
        constraints=report,
        constraint_provenance=obj.constraints.provenance() if obj.constraints else {},
        search_objective=float(obj.evaluate(x_best).value),
    )


def _final_point(
    obj: TuningObjective, points: list[np.ndarray]
) -> tuple[np.ndarray, ConstraintReport | None]:
    """The first of ``points`` whose refined constraints hold (and whose synthesis succeeds).

    Raises
    ------
    InfeasibleError
        When none does: the message names the violated constraints at the least violating
        point.
    """
    if obj.constraints is None and obj.synth is None:
        return points[0], None
    reports = []
    for u in points:
        if obj.constraints is None:  # co-tuned weights only: the synthesis must succeed
            if obj.evaluate(u).value < INFEASIBLE_COST:
                return u, None
            continue
        rep = obj.constraint_report(u, refined=True)
        if rep is not None and rep.feasible:
            return u, rep
        reports.append(rep)
    spec = obj.spec
    where = f" of {spec.path.name}" if spec.path is not None else ""
    if not reports:
        raise InfeasibleError(
            f"no feasible point: the H-inf synthesis failed at every candidate{where}"
        )
    worst = min((r for r in reports if r is not None), key=lambda r: r.violation)
    raise InfeasibleError(
        f"no feasible point satisfies the hard constraints{where} after "
        f"{obj.n_evals} evaluations; the least violating candidate has "
        f"{worst.failure_text()}. Relax the bound, widen the parameter bounds, or raise "
        "global_evals",
        worst,
    )


def _search(
    obj: TuningObjective,
    ck: Checkpoint,
    state: CheckpointState | None,
    progress: ProgressFn | None,
) -> tuple[np.ndarray, list[dict], list[np.ndarray]]:
    """The spec's stages from the start point (or from ``state``, a checkpoint taken after the
    global stage): the best unit-box point by the exact objective, what each stage did, and
    the fall-back points (the global stage's best, the start) in order of preference."""
    spec = obj.spec
    method = spec.optimizer.method
    x0 = obj.start()
    stages: list[dict] = []
    if progress:
        progress({"stage": "start", "evals": 0, "best": math.nan})
    x_best, f_best = x0, obj.evaluate(x0).value
    if progress:
        progress({"stage": "start", "evals": 1, "best": f_best})
    if state is not None and state.stage == "polish" and state.best_x is not None:
        if len(state.best_x) != len(x0):
            raise ConfigError(
                ck.path, "best_x", "has another number of parameters than the spec", _CK_FIX
            )
        x_best, f_best = np.array(state.best_x), float(state.best_f or 0.0)
        stages = [dict(s) for s in state.stages]
    elif method in ("two-stage", "cma", "de"):
        # CMA-ES needs two dimensions at least; one parameter goes to differential evolution.
        glob = _global_de if (method == "de" or len(x0) < 2) else _global_cma
        xg, fg, info = glob(obj, spec, x0, ck, state, progress)
        stages.append(info)
        if fg < f_best:
            x_best, f_best = xg, fg
        ck.save(
            CheckpointState(
                "polish",
                best_x=tuple(float(v) for v in x_best),
                best_f=float(f_best),
                stages=tuple(stages),
            )
        )
    fallbacks = [x_best, x0]
    polish_model = spec.objective == "stationary" and spec.polishes_stationary
    if method in ("two-stage", "ipopt") and spec.objective in MODEL_OBJECTIVES and not polish_model:
        stages.append(
            {
                "stage": "ipopt",
                "status": f"skipped: the {spec.objective} objective "
                "has no compiled gradient; the global stage's best is kept",
            }
        )
    elif method in ("two-stage", "ipopt"):
        if obj.constraints is not None or polish_model or obj.synth is not None:
            from lct_opt.tuning.constrained_polish import polish_constrained

            xp, info = polish_constrained(obj, spec, x_best, progress)
        else:
            xp, info = _polish_ipopt(obj, spec, x_best, progress, f_best)
        fp = obj.evaluate(xp).value
        if progress:
            progress(
                {
                    "stage": "ipopt",
                    "evals": info["gradient_evaluations"],
                    "budget": spec.optimizer.ipopt_evals,
                    "best": min(fp, f_best),
                }
            )
        info["exact_objective"] = fp
        info["kept"] = bool(fp < f_best)
        stages.append(info)
        if fp < f_best:
            x_best = xp
    return x_best, stages, [x for x in fallbacks if x is not x_best]


def _per_seed(
    o: TuningObjective, g: GainSet, names: list[str], hinf=None
) -> tuple[dict[str, list[float]], float]:
    """Simulated RMS of gain set ``g`` (with ``hinf``, else the base H-inf controller) on
    ``o``'s seeds, per scenario of ``names`` (arcsec), and ``o``'s objective value for it."""
    ev = o.evaluate_gains(g, simulated=True, hinf=hinf)
    return {n: [float(v) for v in ev.per_seed[i]] for i, n in enumerate(names)}, ev.value
