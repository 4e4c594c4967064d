"""The tuning objective: RMS pointing error over training seeds, exact and with its gradient.

Owns the map from optimiser coordinates (the unit box) to gain sets and compiled-loop
inputs, the exact-switch evaluation and the smoothed-switch gradient (IFT through the ARE
for Q and R). Must not choose optimisers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lct_opt.controllers import lqr_dob_sensitivity
from lct_opt.controllers.gains import GainSet
from lct_opt.controllers.parameters import IN_LOOP, THROUGH_RICCATI, TUNABLE
from lct_opt.loop.runs import wind_torque_batch
from lct_opt.loop.setup import ControllerSetup, setup_controller
from lct_opt.loop.simulator import SimOptions, Simulator
from lct_opt.loop.structure import CI
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.tuning.spec import MODEL_OBJECTIVES, Penalties, TuningSpec, check_sampling

if TYPE_CHECKING:
    from lct_opt.analysis.robust_spec import RobustSpec

C_PARAMS = tuple(n for n in TUNABLE if n in IN_LOOP)
"""Tunable parameters that enter the compiled loop directly as entries of ``c``."""

DIVERGED_COST = 1.0e4
"""Objective (arcsec) given to a diverged candidate so global optimisers can rank it."""


@dataclass(frozen=True)
class Evaluation:
    """The objective at one point, with the exact switch.

    Attributes
    ----------
    value : float
        Aggregated objective, arcsec (with penalties).
    per_scenario : ndarray
        Mean RMS over training seeds per scenario, arcsec (NaN if diverged).
    per_seed : list of ndarray
        RMS per seed, per scenario, arcsec.
    diverged : bool
    """

    value: float
    per_scenario: np.ndarray
    per_seed: list[np.ndarray]
    diverged: bool


def check_start_in_bounds(spec: TuningSpec, base: GainSet) -> None:
    """Refuse a spec whose bounds exclude the base gain set's value of a tuned parameter (the
    optimiser starts there and the baseline scores are made there)."""
    from lct_opt.io.errors import ConfigError

    for p in spec.params:
        v = getattr(base, p.name)
        if not (isinstance(v, int | float) and p.lower <= v <= p.upper):
            raise ConfigError(
                spec.path,
                f"params.{p.name}",
                f"the bounds [{p.lower:g}, {p.upper:g}] exclude the starting value {v!r} of "
                "the base gain set",
                "widen the bounds to include it, or start from another gain set (--gains)",
            )


class TuningObjective:
    """RMS objective over scenarios x training seeds for one tuning spec.

    Parameters
    ----------
    spec : TuningSpec
    scenarios : list of Scenario
    model : ModelData
    base : GainSet
        Values of the parameters not tuned, and the starting point.
    hinf : optional
        H-inf controller for ``hinf`` controllers.
    seeds : tuple of int, optional
        Seeds to score on; the spec's training seeds by default.
    """

    def __init__(
        self,
        spec: TuningSpec,
        scenarios: list[Scenario],
        model: ModelData,
        base: GainSet,
        hinf=None,
        seeds: tuple[int, ...] | None = None,
    ) -> None:
        self.spec = spec
        self.scenarios = scenarios
        self.model = model
        self.base = base
        self.seeds = tuple(spec.train_seeds if seeds is None else seeds)
        check_sampling(spec.sampling, scenarios[0].dt, spec.path)
        check_start_in_bounds(spec, base)
        sampling = spec.sampling.sampling(scenarios[0].dt)
        self.setup: ControllerSetup = setup_controller(
            spec.controller, base, hinf, sampling, model=model
        )
        opts = SimOptions(keep_traces=False)
        self.sims = [Simulator(self.setup.structure, sc.dt, sc.n_steps, opts) for sc in scenarios]
        self.winds = [wind_torque_batch(sc, model, list(self.seeds)) for sc in scenarios]
        self.n_evals = 0
        self.n_grads = 0
        self._robust_spec: RobustSpec | None = None
        if spec.objective.startswith("robust"):
            from lct_opt.analysis.robust_spec import load_robust_spec

            self._robust_spec = load_robust_spec(spec.robust_spec)

    # -- coordinates -------------------------------------------------------------------
    def gains(self, u: np.ndarray) -> GainSet:
        """Gain set at unit-box point ``u``."""
        vals = {p.name: p.from_unit(float(x)) for p, x in zip(self.spec.params, u, strict=True)}
        return self.base.replace(**vals)

    def start(self) -> np.ndarray:
        """Unit-box coordinates of the base gain set (clipped into the bounds)."""
        return np.array(
            [min(max(p.to_unit(getattr(self.base, p.name)), 0.0), 1.0) for p in self.spec.params]
        )

    # -- exact evaluation ----------------------------------------------------------------
    def _model_objective(self, setup: ControllerSetup) -> Evaluation:
        """Exact stationary RMS (or its mean/p90 over sampled plants), no simulation."""
        if self._robust_spec is None:  # "stationary": the robust objectives load their spec
            from lct_opt.analysis.stationary import stationary_objective

            value = stationary_objective(setup, self.model, self.scenarios)
        else:
            from lct_opt.analysis.robust import robust_objective

            stat = "p90" if self.spec.objective == "robust-p90" else "mean"
            value = robust_objective(setup, self.model, self._robust_spec, statistic=stat)
        self.n_evals += 1
        diverged = not value < DIVERGED_COST
        value = DIVERGED_COST if diverged else float(value)
        S = len(self.scenarios)
        return Evaluation(value, np.full(S, value), [np.array([value])] * S, diverged)

    def evaluate_gains(self, gains: GainSet, simulated: bool = False) -> Evaluation:
        """The objective at a gain set; ``simulated`` forces the simulated RMS whatever the
        spec's objective (the reported numbers always are)."""
        setup = ControllerSetup(self.setup.name, gains, self.setup.structure, self.setup.hinf)
        if not simulated and self.spec.objective in MODEL_OBJECTIVES:
            return self._model_objective(setup)
        per_scen, per_seed, diverged, pen = [], [], False, 0.0
        for sc, sim, W in zip(self.scenarios, self.sims, self.winds, strict=True):
            res = sim.run(setup.inputs(self.model, sc), W, sc.window)
            rms = np.array([s.rms_arcsec for s in res.scores])
            per_seed.append(rms)
            if any(s.diverged for s in res.scores):
                diverged = True
                per_scen.append(float("nan"))
                continue
            per_scen.append(float(np.mean(rms)))
            pen += _penalty(self.spec.penalties, res.scores, sc)
        self.n_evals += 1
        arr = np.array(per_scen)
        if diverged:
            value = DIVERGED_COST
        else:
            agg = np.max(arr) if self.spec.objective == "worst" else np.mean(arr)
            value = float(agg) + pen / len(self.scenarios)
        return Evaluation(value, arr, per_seed, diverged)

    def evaluate(self, u: np.ndarray) -> Evaluation:
        return self.evaluate_gains(self.gains(u))

    # -- smoothed value and gradient -----------------------------------------------------
    def value_and_jacobian(
        self, u: np.ndarray, smooth_eps: float, smooth_rel: float = 0.25
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-scenario mean RMS (arcsec) with the smoothed switch, and d/du, (S,), (S, d).

        The sigmoid width is eps = min(smooth_eps, smooth_rel * delta_h) deg, so a small
        threshold is not blurred away; where the relative width is active its dependence on
        delta_h is part of the gradient. Returns NaN rows for scenarios whose smoothed run
        diverges.
        """
        gains = self.gains(u)
        rel_active = smooth_rel * gains.delta_h < smooth_eps
        eps = smooth_rel * gains.delta_h if rel_active else smooth_eps
        names = self.spec.names
        need_qr = any(n in THROUGH_RICCATI for n in names)
        if need_qr:
            dt_c = self.scenarios[0].dt * self.setup.structure.sampling.every
            _, dK1, dKr = lqr_dob_sensitivity(
                self.model.plant, gains.Q, gains.R, dt_c, gains.feedforward_gain
            )
        setup = ControllerSetup(self.setup.name, gains, self.setup.structure, self.setup.hinf)
        F = np.zeros(len(self.scenarios))
        Jac = np.zeros((len(self.scenarios), len(names)))
        for s, (sc, sim, W) in enumerate(zip(self.scenarios, self.sims, self.winds, strict=True)):
            inp = setup.inputs(self.model, sc, smooth_eps=eps)
            acc_f, acc_g = 0.0, np.zeros(len(names))
            for k in range(W.shape[0]):
                J, dc, dk1 = sim.objective(inp, W[k], sc.window)
                if not math.isfinite(J) or J > (DIVERGED_COST * 10) ** 2:
                    acc_f = float("nan")
                    break
                rms = math.sqrt(J)
                acc_f += rms
                scale = 0.5 / max(rms, 1e-12)
                for j, name in enumerate(names):
                    if name in C_PARAMS:
                        g = dc[CI[name]]
                        if name == "delta_h" and rel_active:
                            g += smooth_rel * dc[CI["smooth_eps"]]
                    else:
                        row = THROUGH_RICCATI.index(name)
                        g = float(dk1 @ dK1[row]) + dc[CI["K_r"]] * dKr[row]
                    acc_g[j] += scale * g
            F[s] = acc_f / W.shape[0]
            Jac[s] = acc_g / W.shape[0]
        dv = np.array([p.dvalue_du(float(x)) for p, x in zip(self.spec.params, u, strict=True)])
        self.n_grads += 1
        return F, Jac * dv[None, :]


def _penalty(pen: Penalties, scores, sc: Scenario) -> float:
    if not pen.any:
        return 0.0
    out = 0.0
    for s in scores:
        out += pen.peak_u * s.peak_u + pen.sat_time * s.sat_fraction
        if pen.settling and s.t_switch is not None:
            out += pen.settling * s.t_switch
    return out / len(scores)
