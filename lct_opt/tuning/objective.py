"""The tuning objective: RMS pointing error over training seeds, exact and with its gradient.

Owns the map from optimiser coordinates (the unit box) to candidates (a gain set, and the
H-inf controller of co-tuned weights), the exact-switch evaluation, the smoothed-switch
gradient (IFT through the ARE for Q and R), the stationary objective's exact gradient, and
the ranking of candidates that violate the spec's hard constraints (a feasibility rule). Must
not choose optimisers.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lct_opt.controllers import lqr_dob_sensitivity
from lct_opt.controllers.gains import GainSet
from lct_opt.controllers.parameters import IN_LOOP, THROUGH_RICCATI, TUNABLE
from lct_opt.io.errors import SynthesisError
from lct_opt.loop.runs import wind_torque_batch
from lct_opt.loop.setup import ControllerSetup, setup_controller
from lct_opt.loop.simulator import SimOptions, Simulator
from lct_opt.loop.structure import CI, LoopStructure
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.tuning.constraint_report import ConstraintReport, synthesis_failure
from lct_opt.tuning.hinf_cotune import WEIGHT_NAMES, WeightSynthesizer, snap
from lct_opt.tuning.spec import MODEL_OBJECTIVES, Penalties, TuningSpec, check_sampling

if TYPE_CHECKING:
    from lct_opt.analysis.robust_spec import RobustSpec
    from lct_opt.controllers.feedback import StateSpaceController
    from lct_opt.tuning.constraints import ConstraintSet

C_PARAMS = tuple(n for n in TUNABLE if n in IN_LOOP)
"""Tunable parameters that enter the compiled loop directly as entries of ``c``."""

DIVERGED_COST = 1.0e4
"""Objective (arcsec) given to a diverged candidate so global optimisers can rank it."""

INFEASIBLE_COST = 2.0e4
"""Ranking value of a candidate that violates a hard constraint: above every feasible value
(a diverged one included), plus :data:`VIOLATION_WEIGHT` per unit of normalised violation, so
a rank-based optimiser follows the feasibility rule (feasible before infeasible, less
violation before more)."""

VIOLATION_WEIGHT = 1.0e3
"""Ranking value per unit of normalised violation, arcsec."""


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
    constraints : ConstraintReport or None
        The hard constraints at the point (specs with ``[constraints]``, or a failed
        synthesis).
    """

    value: float
    per_scenario: np.ndarray
    per_seed: list[np.ndarray]
    diverged: bool
    constraints: ConstraintReport | None = None

    @property
    def feasible(self) -> bool:
        """Every hard constraint holds (True without constraints)."""
        return self.constraints is None or self.constraints.feasible


@dataclass(frozen=True)
class Candidate:
    """One point of the search: a gain set and the co-tuned weight quantities.

    Attributes
    ----------
    gains : GainSet
    weights : dict
        Weight quantity to value (units of :data:`lct_opt.tuning.hinf_cotune.WEIGHT_UNITS`);
        empty without co-tuned weights.
    """

    gains: GainSet
    weights: dict[str, float] = field(default_factory=dict)


def check_start_in_bounds(spec: TuningSpec, base: GainSet) -> None:
    """Refuse a spec whose bounds exclude the base gain set's value of a tuned parameter (the
    optimiser starts there and the baseline scores are made there). Co-tuned H-inf weight
    parameters start from the weight file, not the gain set, and are not checked here."""
    from lct_opt.io.errors import ConfigError

    for p in spec.params:
        if p.name in WEIGHT_NAMES:
            continue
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
        self.synth: WeightSynthesizer | None = None
        if spec.weight_names:
            self.synth = WeightSynthesizer(spec.hinf, model)  # type: ignore[arg-type]
        self._constraints: ConstraintSet | None = None
        self._sampled: dict[int, Any] = {}

    # -- coordinates -------------------------------------------------------------------
    def candidate(self, u: np.ndarray) -> Candidate:
        """Gain set and weights at unit-box point ``u`` (weight coordinates snapped to the
        ``[hinf]`` resolution, so nearby candidates share a cached controller)."""
        res = self.spec.hinf.resolution if self.spec.hinf is not None else 0
        vals, weights = {}, {}
        for p, x in zip(self.spec.params, u, strict=True):
            if p.name in WEIGHT_NAMES:
                weights[p.name] = p.from_unit(snap(float(x), res))
            else:
                vals[p.name] = p.from_unit(float(x))
        return Candidate(self.base.replace(**vals), weights)

    def gains(self, u: np.ndarray) -> GainSet:
        """Gain set at unit-box point ``u``."""
        return self.candidate(u).gains

    def start(self) -> np.ndarray:
        """Unit-box coordinates of the base gain set and weights (clipped into the bounds)."""
        out = []
        for p in self.spec.params:
            if p.name in WEIGHT_NAMES:
                w = self.synth.base  # type: ignore[union-attr]
                spec_w = getattr(w, p.name.split("_")[0])
                field_ = p.name.split("_", 1)[1]
                value = spec_w.lfg if field_ == "gain" else getattr(spec_w, field_)
            else:
                value = getattr(self.base, p.name)
            out.append(min(max(p.to_unit(value), 0.0), 1.0))
        return np.array(out)

    # -- candidates ----------------------------------------------------------------------
    @property
    def constraints(self) -> ConstraintSet | None:
        """The spec's hard constraints (built on first use: plants drawn once per run)."""
        if self._constraints is None and self.spec.constraints is not None:
            from lct_opt.tuning.constraints import ConstraintSet

            self._constraints = ConstraintSet(
                self.spec.constraints, self.model, self.scenarios[0].dt
            )
        return self._constraints

    def hinf_for(self, cand: Candidate) -> StateSpaceController | None:
        """The H-inf controller of a candidate: re-synthesised for co-tuned weights.

        Raises
        ------
        SynthesisError
            When the synthesis fails, or the controller's order is not the loop's.
        """
        if self.synth is None or not cand.weights:
            return self.setup.hinf
        K = self.synth.controller(cand.weights)
        if self.setup.hinf is not None and K.order != self.setup.structure.nk:
            raise SynthesisError(
                f"the synthesised controller has order {K.order}, the loop "
                f"{self.setup.structure.nk}"
            )
        return K

    def setup_for(self, gains: GainSet, hinf=None) -> ControllerSetup:
        """The controller setup of a gain set (and an H-inf controller; the base one if None)."""
        K = self.setup.hinf if hinf is None else hinf
        structure: LoopStructure = self.setup.structure
        return ControllerSetup(self.setup.name, gains, structure, K)

    def _infeasible(self, report: ConstraintReport) -> Evaluation:
        """The ranking of a candidate that violates its constraints (or failed synthesis)."""
        self.n_evals += 1
        S = len(self.scenarios)
        value = INFEASIBLE_COST + VIOLATION_WEIGHT * min(report.violation, 1e3)
        nan = np.full(S, np.nan)
        return Evaluation(value, nan, [np.array([np.nan])] * S, False, report)

    def constraint_report(self, u: np.ndarray, refined: bool = True) -> ConstraintReport | None:
        """The constraints at ``u`` (refined as reported, or on the optimiser's grid)."""
        cs = self.constraints
        if cs is None:
            return None
        cand = self.candidate(u)
        try:
            K = self.hinf_for(cand)
        except SynthesisError as exc:
            return synthesis_failure(str(exc))
        setup = self.setup_for(cand.gains, K)
        return cs.final_report(setup) if refined else cs.evaluate(setup)

    # -- exact evaluation ----------------------------------------------------------------
    def _model_objective(self, setup: ControllerSetup) -> Evaluation:
        """Exact stationary RMS (or its mean/p90 over sampled plants), no simulation."""
        cspec = self.spec.constraints
        if self._robust_spec is None and cspec is not None and cspec.encoder_in_objective:
            value = self._stationary_with_noise(setup)
        elif self._robust_spec is None:  # "stationary": the robust objectives load their spec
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

    def _stationary_with_noise(self, setup: ControllerSetup) -> float:
        """Mean over scenarios of sqrt(stationary RMS^2 + quantisation-noise variance), arcsec."""
        from lct_opt.analysis.stationary import UNSTABLE_COST, stationary_rms

        cs = self.constraints
        lin = cs.linearize(setup)  # type: ignore[union-attr]
        vq = cs.noise_rms(lin) ** 2  # type: ignore[union-attr]
        vals = []
        for sc in self.scenarios:
            r = stationary_rms(setup, self.model, sc)
            if not r.stable or not math.isfinite(vq):
                return float(UNSTABLE_COST)
            vals.append(math.sqrt(r.rms_arcsec**2 + vq))
        return float(np.mean(vals))

    def evaluate_gains(self, gains: GainSet, simulated: bool = False, hinf=None) -> Evaluation:
        """The objective at a gain set (with ``hinf``, or the base H-inf controller);
        ``simulated`` forces the simulated RMS whatever the spec's objective (the reported
        numbers always are). The hard constraints are not checked here (see :meth:`evaluate`)."""
        setup = self.setup_for(gains, hinf)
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
        """The ranking value at ``u``: the objective where every hard constraint holds, else
        :data:`INFEASIBLE_COST` plus the weighted violation (a failed synthesis included)."""
        cand = self.candidate(u)
        try:
            K = self.hinf_for(cand)
        except SynthesisError as exc:
            return self._infeasible(synthesis_failure(str(exc)))
        cs = self.constraints
        if cs is None:
            return self.evaluate_gains(cand.gains, hinf=K)
        lin = cs.linearize(self.setup_for(cand.gains, K))
        report = cs.report(cs.figures(lin))
        if not report.feasible:
            return self._infeasible(report)
        if self.spec.objective == "stationary":
            return self._stationary_evaluation(lin, report)
        return dataclasses.replace(self.evaluate_gains(cand.gains, hinf=K), constraints=report)

    def sampled_wind(self, k: int):
        """The sampled wind of scenario ``k`` (linear torque law), kept for the run."""
        from lct_opt.model.wind.sampled import sampled_wind

        if k not in self._sampled:
            self._sampled[k] = sampled_wind(self.scenarios[k], self.model.wind, "linear")
        return self._sampled[k]

    def _stationary_evaluation(self, lin, report: ConstraintReport) -> Evaluation:
        """The stationary objective from a linearised controller (with the quantisation noise
        when the spec adds it): the numbers of :func:`stationary_objective`, one linearisation
        shared with the constraints."""
        from lct_opt.tuning.stationary_gradient import stationary_value_and_gradient

        plant = self.constraints.plants[0].plant  # type: ignore[union-attr]
        noise = None
        if self.spec.constraints.encoder_in_objective:  # type: ignore[union-attr]
            noise = self.constraints._noise_inputs(lin, plant, False)  # type: ignore[union-attr]
        vals = [
            stationary_value_and_gradient(lin, plant, self.sampled_wind(k), noise)[0]
            for k in range(len(self.scenarios))
        ]
        self.n_evals += 1
        S = len(self.scenarios)
        value = float(np.mean(vals)) if all(math.isfinite(v) for v in vals) else DIVERGED_COST
        diverged = not value < DIVERGED_COST
        return Evaluation(value, np.full(S, value), [np.array([value])] * S, diverged, report)

    # -- smoothed value and gradient -----------------------------------------------------
    def value_and_jacobian(
        self, u: np.ndarray, smooth_eps: float, smooth_rel: float = 0.25, hinf=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-scenario mean RMS (arcsec) with the smoothed switch, and d/du, (S,), (S, d).

        The sigmoid width is eps = min(smooth_eps, smooth_rel * delta_h) deg, so a small
        threshold is not blurred away; where the relative width is active its dependence on
        delta_h is part of the gradient. Returns NaN rows for scenarios whose smoothed run
        diverges. Co-tuned weights have no gradient (their columns are 0): the loop runs with
        ``hinf`` (the base H-inf controller when None).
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
        setup = self.setup_for(gains, hinf)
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
                    if name in WEIGHT_NAMES:
                        continue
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

    def nominal_plant(self):
        """The nominal 7-state plant at the loop step (a DiscretePlant)."""
        from lct_opt.loop.inputs import DiscretePlant
        from lct_opt.loop.structure import PLANT_CY
        from lct_opt.model.plant import build_plant

        dt = self.scenarios[0].dt
        Ad, Bu, Bw = build_plant(self.model.plant).discretize(dt)
        return DiscretePlant(Ad, Bu, Bw, PLANT_CY.copy(), dt)

    def stationary_value_and_jacobian(
        self, u: np.ndarray, hinf=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-scenario exact stationary RMS (arcsec; with the quantisation noise when the spec
        adds it to the objective) and d/du, (S,), (S, d); inf rows when the loop is unstable.

        Exact: CasADi derivatives of the controller matrices, the Riccati by the implicit
        function theorem, and one adjoint Lyapunov equation per scenario. Co-tuned weights and
        delta_h have zero columns (the weights are held; the linear loop has no switch).
        """
        from lct_opt.tuning.sensitivity import SMOOTH_PARAMS, linearize_controller
        from lct_opt.tuning.stationary_gradient import stationary_value_and_gradient

        cand = self.candidate(u)
        K = self.hinf_for(cand) if hinf is None else hinf
        setup = self.setup_for(cand.gains, K)
        names = [n for n in self.spec.names if n in SMOOTH_PARAMS]
        cols = [self.spec.names.index(n) for n in names]
        lin = linearize_controller(setup, self.model, self.scenarios[0].dt, names)
        plant = self.nominal_plant()
        cspec = self.spec.constraints
        noise = None
        if cspec is not None and cspec.encoder_in_objective:
            noise = self.constraints._noise_inputs(lin, plant, True)  # type: ignore[union-attr]
        S = len(self.scenarios)
        F = np.zeros(S)
        Jac = np.zeros((S, len(self.spec.names)))
        for s in range(S):
            F[s], g = stationary_value_and_gradient(lin, plant, self.sampled_wind(s), noise)
            Jac[s, cols] = g
        dv = np.array([p.dvalue_du(float(x)) for p, x in zip(self.spec.params, u, strict=True)])
        self.n_grads += 1
        return F, Jac * dv[None, :]

    def constraint_rows(self, u: np.ndarray, layout, hinf=None) -> tuple[np.ndarray, np.ndarray]:
        """The smooth constraint rows at ``u`` and d/du, (m,), (m, d) (see
        :func:`lct_opt.tuning.smooth.smooth_rows`)."""
        from lct_opt.tuning.sensitivity import SMOOTH_PARAMS
        from lct_opt.tuning.smooth import smooth_rows

        cs = self.constraints
        cand = self.candidate(u)
        K = self.hinf_for(cand) if hinf is None else hinf
        setup = self.setup_for(cand.gains, K)
        names = [n for n in self.spec.names if n in SMOOTH_PARAMS]
        cols = [self.spec.names.index(n) for n in names]
        lin = cs.linearize(setup, names)  # type: ignore[union-attr]
        g, Jn = smooth_rows(cs, lin, layout)  # type: ignore[arg-type]
        J = np.zeros((g.size, len(self.spec.names)))
        J[:, cols] = Jn
        dv = np.array([p.dvalue_du(float(x)) for p, x in zip(self.spec.params, u, strict=True)])
        return g, J * dv[None, :]


def candidate_record(obj: TuningObjective, u: np.ndarray) -> dict[str, Any]:
    """The co-tuned weights of ``u`` and the H-inf gain below 1 rad/s (empty without)."""
    from lct_opt.tuning.hinf_cotune import low_frequency_gain

    cand = obj.candidate(u)
    if not cand.weights or obj.synth is None:
        return {}
    w = obj.synth.weights(cand.weights)
    out: dict[str, Any] = {"weights": cand.weights, "weights_full": w.as_dict()}
    try:
        K = obj.hinf_for(cand)
    except SynthesisError as exc:
        out["synthesis_error"] = str(exc)
        return out
    if K is not None:
        out["hinf_gain_V_per_deg"] = low_frequency_gain(K)
        out["K_p_V_per_deg"] = obj.model.K_p if cand.gains.K_p is None else cand.gains.K_p
    out["synthesis"] = obj.synth.stats()
    return out


def _penalty(pen: Penalties, scores, sc: Scenario) -> float:
    if not pen.any:
        return 0.0
    out = 0.0
    for s in scores:
        out += pen.peak_u * s.peak_u + pen.sat_time * s.sat_fraction
        if pen.settling and s.t_switch is not None:
            out += pen.settling * s.t_switch
    return out / len(scores)
