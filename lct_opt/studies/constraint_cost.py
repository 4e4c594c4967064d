"""What the hard constraints cost and buy, per wind scenario: constrained against unconstrained
gain sets, on the nominal plant and over the robustness Monte Carlo.

Owns the study behind ``lct-opt constraint-cost``: for every scenario with a set in both
folders, the held-out simulated RMS and the exact stationary RMS of each set, the nominal
modulus margin, the co-tuned weights with the H-inf gain below 1 rad/s against K_p, and the
Monte Carlo of the robustness spec (plants never used in tuning: the study refuses a set whose
ensemble seed is the Monte Carlo's) scored on the set's own wind. Must not tune or render:
lct_opt.report.constraint_cost writes the table.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.model.paper import REQUIREMENT_ARCSEC

DEFAULT_SEEDS = tuple(range(100, 108))
"""Held-out wind seeds both sets are simulated on (those of the shipped tuning specs)."""


@dataclass(frozen=True)
class SetFigures:
    """One gain set on its scenario.

    Attributes
    ----------
    file : str
        The gain-set file as outputs name it.
    heldout_rms : float
        Simulated RMS over 10-20 s, mean over the study's seeds, arcsec (inf: a run diverged).
    stationary_rms : float
        Exact stationary RMS (linear loop), arcsec.
    modulus_margin : float
        Nominal, as ``lct-opt analyze freq`` reports it, 1.
    stable_fraction : float
        Monte Carlo plants whose linear loop (with the unmodelled mode) is stable, 1.
    pass_rate : float
        Monte Carlo plants meeting 3 arcsec (simulated RMS when the spec simulates, else the
        stationary one), 1.
    pass_rate_stationary : float
        The same on the stationary RMS, 1.
    median_rms : float
        Median over the Monte Carlo plants, arcsec (the pass-rate metric).
    cotuned : dict
        Co-tuned weights and the H-inf gain below 1 rad/s (empty without co-tuning).
    active : tuple of str
        The constraints its tuning reported active (empty for an unconstrained set).
    ensemble_seed : int or None
        Seed of the plant ensemble it was tuned on (None: none).
    """

    file: str
    heldout_rms: float
    stationary_rms: float
    modulus_margin: float
    stable_fraction: float
    pass_rate: float
    pass_rate_stationary: float
    median_rms: float
    cotuned: dict[str, Any] = field(default_factory=dict)
    active: tuple[str, ...] = ()
    ensemble_seed: int | None = None


@dataclass(frozen=True)
class CostRow:
    """One scenario: the constrained set against the unconstrained one.

    Attributes
    ----------
    scenario : str
    constrained, unconstrained : SetFigures
    """

    scenario: str
    constrained: SetFigures
    unconstrained: SetFigures

    @property
    def cost_pct(self) -> float:
        """Held-out RMS of the constrained set over the unconstrained one, % (positive: the
        constraints cost RMS)."""
        a, b = self.constrained.heldout_rms, self.unconstrained.heldout_rms
        return (
            100.0 * (a / b - 1.0) if b > 0 and math.isfinite(a) and math.isfinite(b) else math.nan
        )

    @property
    def stationary_cost_pct(self) -> float:
        a, b = self.constrained.stationary_rms, self.unconstrained.stationary_rms
        return (
            100.0 * (a / b - 1.0) if b > 0 and math.isfinite(a) and math.isfinite(b) else math.nan
        )


@dataclass(frozen=True)
class ConstraintCostStudy:
    """The study over every scenario.

    Attributes
    ----------
    rows : tuple of CostRow
    robust_spec : str
        Name of the Monte Carlo's spec.
    robust_seed : int
        Its plant seed (never an ensemble seed of a constrained set).
    samples : int
        Plants in the Monte Carlo.
    metric : str
        ``"simulated"`` or ``"stationary"``: what the pass rate counts.
    seeds : tuple of int
        Held-out wind seeds of the nominal RMS.
    K_p : float
        The model's P gain, V/deg (beside the H-inf gains below 1 rad/s).
    requirement_arcsec : float
    """

    rows: tuple[CostRow, ...]
    robust_spec: str
    robust_seed: int
    samples: int
    metric: str
    seeds: tuple[int, ...]
    K_p: float
    requirement_arcsec: float = REQUIREMENT_ARCSEC


def _pairs(constrained: Path, unconstrained: Path) -> list[tuple[str, Path, Path]]:
    """Scenario names with a set in both folders (``<scenario>.json``), in scenario order."""
    from lct_opt.model.scenario import list_scenarios

    names = [n for n in list_scenarios() if (constrained / f"{n}.json").is_file()]
    pairs = [(n, constrained / f"{n}.json", unconstrained / f"{n}.json") for n in names]
    missing = [n for n, _, u in pairs if not u.is_file()]
    if not pairs or missing:
        raise ConfigError(
            unconstrained if missing else constrained,
            "<folder>",
            f"no pair of gain sets for {missing or 'any scenario'}",
            "give folders written by `lct-opt tune --all` (one <scenario>.json each)",
        )
    return pairs


def _set_figures(path: Path, model, spec, scenario, seeds, executor, n_samples) -> SetFigures:
    from lct_opt.analysis.frequency import analyze_controller
    from lct_opt.analysis.robust import run_robust
    from lct_opt.analysis.stationary import stationary_rms
    from lct_opt.io.resources import display_path
    from lct_opt.loop.runs import simulate
    from lct_opt.loop.simulator import SimOptions
    from lct_opt.tuning.sources import load_gain_ref

    src = load_gain_ref(path, model)
    setup = src.setup(model=model)
    cons = dict(src.file.provenance.constraints) if src.file is not None else {}
    seed = cons.get("ensemble", {}).get("seed") if cons else None
    if seed is not None and int(seed) == spec.seed:
        raise ConfigError(
            path,
            "provenance.constraints.ensemble.seed",
            f"the set was tuned on plants of seed {seed}, the Monte Carlo's own",
            "re-tune it with another [constraints] seed, or judge it with another robustness spec",
        )
    runs = simulate(setup, scenario, model, list(seeds), options=SimOptions(keep_traces=False))
    rms = [math.inf if s.diverged else s.rms_arcsec for s in runs.scores]
    mc = run_robust(
        setup, model, spec, n_samples=n_samples, executor=executor, scenarios=[scenario]
    )
    metric = "simulated" if mc.simulated else "stationary"
    stats = mc.stats(metric)
    opt = dict(src.file.provenance.optimizer) if src.file is not None else {}
    rep = cons.get("report", {}) if cons else {}
    return SetFigures(
        file=display_path(path) or str(path),
        heldout_rms=float(np.mean(rms)),
        stationary_rms=float(stationary_rms(setup, model, scenario).rms_arcsec),
        modulus_margin=float(analyze_controller(setup, model, scenario.dt).margins.modulus_margin),
        stable_fraction=float(mc.linear_stable_fraction),
        pass_rate=float(stats.pass_rate),
        pass_rate_stationary=float(mc.stats("stationary").pass_rate),
        median_rms=float(stats.median),
        cotuned=dict(opt.get("cotuned_hinf", {})),
        active=tuple(rep.get("active", ())),
        ensemble_seed=None if seed is None else int(seed),
    )


def run_constraint_cost(
    constrained: str | Path,
    unconstrained: str | Path,
    model,
    robust_spec: str | Path | None = None,
    n_samples: int | None = None,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    executor=None,
    progress: Callable[[str], None] | None = None,
) -> ConstraintCostStudy:
    """Score every pair of sets (see the module docstring).

    Parameters
    ----------
    constrained, unconstrained : path
        Folders of ``lct-opt tune --all`` (``<scenario>.json`` each).
    model : ModelData
    robust_spec : path or name, optional
        The Monte Carlo's spec (the shipped ``robust`` by default: 200 plants).
    n_samples : int, optional
        Overrides its plant count.
    seeds : sequence of int
        Held-out wind seeds of the nominal RMS.
    executor : ExecutorOptions, optional
        Where the Monte Carlo batches run.
    progress : callable, optional
        Called with each scenario name as it starts.
    """
    from lct_opt.analysis.robust_spec import load_robust_spec
    from lct_opt.model.scenario import load_scenario

    spec = load_robust_spec(robust_spec)
    rows = []
    for name, c, u in _pairs(Path(constrained), Path(unconstrained)):
        if progress is not None:
            progress(name)
        sc = load_scenario(name)
        args = (model, spec, sc, tuple(seeds), executor, n_samples)
        rows.append(CostRow(name, _set_figures(c, *args), _set_figures(u, *args)))
    metric = "simulated" if spec.simulate else "stationary"
    return ConstraintCostStudy(
        tuple(rows),
        spec.name,
        spec.seed,
        int(n_samples or spec.samples),
        metric,
        tuple(seeds),
        float(model.K_p),
    )
