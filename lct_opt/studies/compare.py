"""The paper's experiment (§4): four controllers x nine wind cases x seeds, and the claims.

Owns running the grid and judging the paper's qualitative claims against it. Tables and
figures are made from its saved output by lct_opt.report.compare.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.controllers.gains import GainSet
from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import ControllerSetup, setup_controller
from lct_opt.loop.simulator import SimOptions
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario, list_scenarios, load_scenario

"""Pointing requirement, arcsec RMS (seed §1)."""


@dataclass(frozen=True)
class CellResult:
    """RMS of one controller on one scenario over the seeds.

    Attributes
    ----------
    scenario, controller : str
    rms_arcsec : list of float
        Per seed, arcsec (NaN where diverged).
    diverged : list of bool
    fine_fraction : float
        Mean over the seeds of the share of the scoring window spent in fine tracking, 1
        (1 for P, which has no switch; below 1 where |e| reaches delta_h and the switch falls
        back to P).
    """

    scenario: str
    controller: str
    rms_arcsec: list[float]
    diverged: list[bool]
    fine_fraction: float = 1.0

    @property
    def mean(self) -> float:
        return float(np.mean(self.rms_arcsec)) if not any(self.diverged) else float("nan")

    @property
    def spread(self) -> float:
        """Sample standard deviation over seeds, arcsec (0 for one seed)."""
        if any(self.diverged) or len(self.rms_arcsec) < 2:
            return 0.0 if not any(self.diverged) else float("nan")
        return float(np.std(self.rms_arcsec, ddof=1))


@dataclass(frozen=True)
class ComparisonResult:
    """The whole grid.

    Attributes
    ----------
    cells : dict
        (scenario, controller) to CellResult.
    scenarios : list of str
    controllers : list of str
    seeds : list of int
    wall_s : float
        Time for the grid, s (run-dependent: written to the run file, not the grid file).
    provenance : dict
    """

    cells: dict[tuple[str, str], CellResult]
    scenarios: list[str]
    controllers: list[str]
    seeds: list[int]
    wall_s: float
    provenance: dict = field(default_factory=dict)

    def mean(self, scenario: str, controller: str) -> float:
        return self.cells[(scenario, controller)].mean

    def reduction_vs_p(self, scenario: str, controller: str) -> float:
        """Percentage reduction of mean RMS relative to P."""
        p = self.mean(scenario, "p")
        return 100.0 * (1.0 - self.mean(scenario, controller) / p)

    def to_dict(self) -> dict:
        return {
            "scenarios": self.scenarios,
            "controllers": self.controllers,
            "seeds": self.seeds,
            "provenance": self.provenance,
            "cells": [
                {
                    "scenario": c.scenario,
                    "controller": c.controller,
                    "rms_arcsec": c.rms_arcsec,
                    "diverged": c.diverged,
                    "mean": c.mean,
                    "spread": c.spread,
                    "fine_fraction": c.fine_fraction,
                }
                for c in self.cells.values()
            ],
        }

    @classmethod
    def from_dict(cls, d: dict) -> ComparisonResult:
        cells = {
            (c["scenario"], c["controller"]): CellResult(
                c["scenario"],
                c["controller"],
                [float(x) for x in c["rms_arcsec"]],
                list(c["diverged"]),
                float(c.get("fine_fraction", 1.0)),
            )
            for c in d["cells"]
        }
        return cls(
            cells,
            d["scenarios"],
            d["controllers"],
            d["seeds"],
            float(d.get("wall_s", 0.0)),
            d.get("provenance", {}),
        )


def run_comparison(
    model: ModelData,
    gains: GainSet | Mapping[Any, GainSet] | None = None,
    seeds: list[int] | None = None,
    scenarios: list[Scenario] | None = None,
    controllers: tuple[str, ...] = CONTROLLER_NAMES,
    hinf=None,
    progress=None,
    sampling=None,
) -> ComparisonResult:
    """Run every controller on every scenario for every seed.

    Parameters
    ----------
    model : ModelData
    gains : GainSet or dict, optional
        One gain set for all, or a dict keyed by (scenario, controller) or scenario name.
    seeds : list of int
        Run seeds (default [0]).
    scenarios : list of Scenario, optional
        Default: the nine shipped cases.
    controllers : tuple of str
    hinf : optional
        H-inf controller (see :func:`lct_opt.loop.setup.load_hinf`).
    progress : callable, optional
        Called with (done, total) after each cell.
    sampling : Sampling, optional
        Controller rate and sensors (ideal by default).
    """
    seeds = [0] if seeds is None else list(seeds)
    scs = scenarios or [load_scenario(n) for n in list_scenarios()]
    t0 = time.perf_counter()
    cells: dict[tuple[str, str], CellResult] = {}
    total = len(scs) * len(controllers)
    done = 0
    setups: dict[tuple[str, str], ControllerSetup] = {}
    for sc in scs:
        for ctrl in controllers:
            g = gains_for(gains, sc.name, ctrl)
            key = (sc.name, ctrl)
            setups[key] = setup_controller(ctrl, g, hinf, sampling, model=model)
            switches = ctrl != "p"
            opts = SimOptions(keep_traces=switches)
            res = simulate(setups[key], sc, model, seeds, options=opts)
            fine = 1.0
            if switches and res.fine.size:
                w = (res.t >= sc.window[0]) & (res.t < sc.window[1])
                fine = float(np.mean(res.fine[:, w]))
            cells[key] = CellResult(
                sc.name,
                ctrl,
                [s.rms_arcsec for s in res.scores],
                [s.diverged for s in res.scores],
                fine,
            )
            done += 1
            if progress is not None:
                progress(done, total)
    wall = time.perf_counter() - t0
    prov = {
        "model_hash": model.hash,
        "seeds": seeds,
        "scenario_hashes": {sc.name: sc.hash for sc in scs},
    }
    return ComparisonResult(cells, [s.name for s in scs], list(controllers), seeds, wall, prov)


def gains_for(gains, scenario: str, controller: str) -> GainSet:
    """The gain set for one cell: ``gains`` is one GainSet, or a dict keyed by
    (scenario, controller) or by scenario, falling back to the default gain set."""
    if isinstance(gains, dict):
        if (scenario, controller) in gains:
            return gains[(scenario, controller)]
        return gains.get(scenario, GainSet())
    return gains or GainSet()


def tuned_gains(dirs: list, model: ModelData, base: GainSet) -> tuple[dict, list[str]]:
    """Index the single-scenario tuned sets in ``dirs`` by (scenario, controller).

    Cells without a tuned set keep ``base``. Returns the dict and the files used (as outputs
    name them).
    """
    from lct_opt.io.resources import display_path
    from lct_opt.tuning.sources import tuned_sets

    found = tuned_sets(dirs, model)
    out = {k: lg.gains for k, lg in found.items()}
    return out, [display_path(lg.path) or "" for lg in found.values()]


@dataclass(frozen=True)
class ErrorTraces:
    """One traced run of each controller on each of the nine cases (Figs. 12-14).

    Attributes
    ----------
    runs : dict
        (scenario, controller) to a one-run SimResult with traces.
    seed : int
        The run seed (a held-out seed).
    window : tuple of float
        Scoring window, s.
    """

    runs: dict[tuple[str, str], Any]
    seed: int
    window: tuple[float, float]


def error_traces(model: ModelData, gains, seed: int, hinf=None) -> ErrorTraces:
    """Traced runs of the four controllers on the nine cases with their gains."""
    runs = {}
    window = (10.0, 20.0)
    for name in list_scenarios():
        sc = load_scenario(name)
        window = sc.window
        for ctrl in CONTROLLER_NAMES:
            setup = setup_controller(ctrl, gains_for(gains, name, ctrl), hinf, model=model)
            runs[(name, ctrl)] = simulate(setup, sc, model, [seed])
    return ErrorTraces(runs, seed, window)


@dataclass(frozen=True)
class StepTraces:
    """Step responses without and with wind, with and without the switching policy (Fig. 5).

    Attributes
    ----------
    runs : dict
        (case, controller, with_csp) to a one-run SimResult; P has only ``with_csp=True``.
    cases : tuple of str
        ``"no wind"`` and the windy scenario's name.
    seed : int
    """

    runs: dict[tuple[str, str, bool], Any]
    cases: tuple[str, str]
    seed: int


def step_traces(
    model: ModelData, gains: GainSet, seed: int, hinf=None, windy: Scenario | None = None
) -> StepTraces:
    """The runs of Fig. 5: the switch disabled (delta_h = 360 deg, the largest plausible
    threshold, which no pointing error reaches) against the gains' own."""
    windy = windy or load_scenario("v20-a10")
    calm = windy.with_wind(0.0, 0.0, name="no wind")
    no_csp = gains.replace(delta_h=360.0)
    runs = {}
    for sc in (calm, windy):
        for ctrl in CONTROLLER_NAMES:
            variants = [(gains, True)] if ctrl == "p" else [(no_csp, False), (gains, True)]
            for g, with_csp in variants:
                setup = setup_controller(ctrl, g, hinf, model=model)
                runs[(sc.name, ctrl, with_csp)] = simulate(setup, sc, model, [seed])
    return StepTraces(runs, (calm.name, windy.name), seed)
