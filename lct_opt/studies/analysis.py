"""The analysis results set: exact against simulated RMS, margins, error bands and robustness.

Owns which analyses make up ``lct-opt analyze report`` and runs them into one typed
:class:`AnalysisSet`. Must not render: :mod:`lct_opt.report.analysis` writes the set.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.parallel.executors import ExecutorOptions
from lct_opt.tuning.sources import GainSource, load_gain_sources

if TYPE_CHECKING:
    from lct_opt.analysis.bands import ErrorBands
    from lct_opt.analysis.frequency import FrequencyAnalysis
    from lct_opt.analysis.robust_result import RobustResult
    from lct_opt.analysis.validation import ComparisonCell
    from lct_opt.model.params import ModelData

VALIDATION_SEEDS = tuple(range(100, 164))
"""Wind seeds of the exact-against-simulated comparison (64 held-out seeds)."""

BAND_SCENARIO = "v15-a6"
"""Scenario of the band decomposition (the paper's first Table 5 case)."""


@dataclass(frozen=True)
class AnalysisSet:
    """The analyses of ``lct-opt analyze report``.

    Attributes
    ----------
    cells : sequence of ComparisonCell
        (a) exact stationary RMS against the simulator, the four default controllers on the
        nine scenarios.
    seeds : tuple of int
        The wind seeds of (a).
    frequency : sequence of FrequencyAnalysis
        (b) S, T, T_d -> e, margins and DOB bandwidth of the default controllers.
    robust : sequence of RobustResult
        (c) the plant Monte Carlo of the defaults and of each given gain set.
    bands : sequence of ErrorBands
        (d) the error variance by frequency band at :data:`BAND_SCENARIO`, without and with
        the admittance (:func:`lct_opt.studies.bands.band_sources` picks the rows).
    dt : float
        Loop step of (d), s.
    """

    cells: Sequence[ComparisonCell]
    seeds: tuple[int, ...]
    frequency: Sequence[FrequencyAnalysis]
    robust: Sequence[RobustResult]
    bands: Sequence[ErrorBands] = ()
    dt: float = 1e-3


def run_analysis_set(
    model: ModelData,
    *,
    seeds: Sequence[int] = VALIDATION_SEEDS,
    gains: Sequence[str | Path] = (),
    spec: str | Path | None = None,
    n_samples: int | None = None,
    executor: ExecutorOptions | None = None,
    hinf: str | Path | None = None,
    force: bool = False,
    progress: Callable[[str, int, int], None] | None = None,
) -> AnalysisSet:
    """Run the analyses of ``lct-opt analyze report``.

    Parameters
    ----------
    model : lct_opt.model.params.ModelData
    seeds : sequence of int
        Wind seeds per cell of (a).
    gains : sequence of path
        Gain sets compared against the defaults in (c) and (d) (TOML or JSON).
    spec : path, optional
        Robustness spec; the shipped ``robust`` by default.
    n_samples : int, optional
        Overrides the spec's plant count.
    executor : ExecutorOptions, optional
        Serial by default.
    hinf : path, optional
        H-inf controller for TOML gain sets.
    force : bool
        Accept JSON gain sets tuned on another model.
    progress : callable, optional
        ``progress(stage, done, total)`` as each part advances: ``exact against simulated``
        (one unit per scenario), ``margins`` (one per controller), then ``robust <label>``
        (one per batch of plants, and the nominal plant) for each gain set.
    """
    from lct_opt.analysis.robust import run_robust
    from lct_opt.analysis.robust_spec import load_robust_spec
    from lct_opt.analysis.validation import compare_grid
    from lct_opt.model.scenario import list_scenarios, load_scenario
    from lct_opt.studies.bands import band_study

    def report(stage: str) -> Callable[[int, int], None] | None:
        if progress is None:
            return None
        return lambda done, total: progress(stage, done, total)

    opts = executor or ExecutorOptions(kind="serial")
    defaults = load_gain_sources(model, None, None, hinf)
    cells = compare_grid(
        [s.setup for s in defaults],
        model,
        [load_scenario(n) for n in list_scenarios()],
        list(seeds),
        labels=[s.setup.name for s in defaults],
        executor=opts,
        progress=report("exact against simulated"),
    )
    frequency = _margins(model, defaults, report("margins"))
    rspec = load_robust_spec(spec)
    sources = _robust_sources(model, defaults, rspec.controllers, gains, hinf, force)
    robust = [
        run_robust(
            s.setup,
            model,
            rspec,
            label=s.label,
            n_samples=n_samples,
            executor=opts,
            progress=report(f"robust {s.label}"),
        )
        for s in sources
    ]
    scenario = load_scenario(BAND_SCENARIO)
    bands = band_study(model, scenario, gains, hinf, force)
    return AnalysisSet(cells, tuple(seeds), frequency, robust, bands, scenario.dt)


def _margins(
    model: ModelData, defaults: Sequence[GainSource], tick: Callable[[int, int], None] | None
) -> list[FrequencyAnalysis]:
    """Frequency analyses of the default controllers, ``tick(done, total)`` as they go."""
    from lct_opt.analysis.frequency import analyze_controller

    out = []
    for k, s in enumerate(defaults):
        if tick is not None:
            tick(k, len(defaults))
        out.append(analyze_controller(s.setup, model, label=s.setup.name))
    if tick is not None:
        tick(len(defaults), len(defaults))
    return out


def _robust_sources(
    model: ModelData,
    defaults: Sequence[GainSource],
    controllers: Sequence[str],
    gains: Sequence[str | Path],
    hinf: Any,
    force: bool,
) -> list[GainSource]:
    """The defaults the robust spec names, then every controller of each given gain set."""
    sources = (
        list(defaults)
        if tuple(controllers) == tuple(CONTROLLER_NAMES)
        else [s for s in defaults if s.setup.name in controllers]
    )
    for g in gains:
        ctrls = None if str(g).endswith(".json") else controllers
        sources += load_gain_sources(model, g, ctrls, hinf, force)
    return sources
