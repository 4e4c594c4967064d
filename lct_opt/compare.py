"""The paper's experiment (§4): four controllers x nine wind cases x seeds, and the claims.

Owns running the grid and judging the paper's qualitative claims against it. Tables and
figures are made from its saved output by lct_opt.compare_report.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from lct_opt.closed_loop import CONTROLLER_NAMES
from lct_opt.experiment import ControllerSetup, setup_controller, simulate
from lct_opt.gains import GainSet
from lct_opt.params import ModelData
from lct_opt.scenario import Scenario, list_scenarios, load_scenario
from lct_opt.simulate import SimOptions

REQUIREMENT = 3.0
"""Pointing requirement, arcsec RMS (seed §1)."""

PAPER_FAILS = ("v15-a10", "v20-a6", "v20-a10")
"""Cases where the paper's H-inf+LQR-DOB exceeds 3 arcsec (seed §4.2)."""


@dataclass(frozen=True)
class CellResult:
    """RMS of one controller on one scenario over the seeds.

    Attributes
    ----------
    scenario, controller : str
    rms_arcsec : list of float
        Per seed, arcsec (NaN where diverged).
    diverged : list of bool
    """

    scenario: str
    controller: str
    rms_arcsec: list[float]
    diverged: list[bool]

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
        Time for the grid, s.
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
            "wall_s": self.wall_s,
            "provenance": self.provenance,
            "cells": [
                {
                    "scenario": c.scenario,
                    "controller": c.controller,
                    "rms_arcsec": c.rms_arcsec,
                    "diverged": c.diverged,
                    "mean": c.mean,
                    "spread": c.spread,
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
            )
            for c in d["cells"]
        }
        return cls(
            cells,
            d["scenarios"],
            d["controllers"],
            d["seeds"],
            d["wall_s"],
            d.get("provenance", {}),
        )


def run_comparison(
    model: ModelData,
    gains: GainSet | dict[str, GainSet] | None = None,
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
        H-inf controller (see :func:`lct_opt.experiment.load_hinf`).
    progress : callable, optional
        Called with (done, total) after each cell.
    sampling : Sampling, optional
        Controller rate and sensors (ideal by default).
    """
    seeds = [0] if seeds is None else list(seeds)
    scs = scenarios or [load_scenario(n) for n in list_scenarios()]
    opts = SimOptions(keep_traces=False)
    t0 = time.perf_counter()
    cells: dict[tuple[str, str], CellResult] = {}
    total = len(scs) * len(controllers)
    done = 0
    setups: dict[tuple[str, str], ControllerSetup] = {}
    for sc in scs:
        for ctrl in controllers:
            g = gains_for(gains, sc.name, ctrl)
            key = (sc.name, ctrl)
            setups[key] = setup_controller(ctrl, g, hinf, sampling)
            res = simulate(setups[key], sc, model, seeds, options=opts)
            cells[key] = CellResult(
                sc.name, ctrl, [s.rms_arcsec for s in res.scores], [s.diverged for s in res.scores]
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
    """Index the JSON gain sets in ``dirs`` by (scenario, controller).

    Cells without a tuned set keep ``base``. Returns the dict and the files used.
    """
    from pathlib import Path

    from lct_opt.gainset import load_gainset

    out: dict = {}
    used = []
    for d in dirs:
        for f in sorted(Path(d).glob("*.json")):
            gs = load_gainset(f, model)
            if len(gs.doc["scenarios"]) != 1:
                continue  # robust sets span all winds
            out[(gs.doc["scenarios"][0], gs.controller)] = gs.gains
            used.append(str(f))
    return out, used


@dataclass(frozen=True)
class ClaimVerdict:
    """One of the paper's qualitative claims, judged on our model.

    Attributes
    ----------
    claim : str
        The claim, with its place in the paper.
    holds : bool
    evidence : str
        The numbers behind the verdict.
    why : str
        Where it does not hold: what the numbers say about why.
    """

    claim: str
    holds: bool
    evidence: str
    why: str = ""


def hinf_context(model: ModelData, hinf=None) -> str:
    """Why the paper's H-inf loop is weaker than P here: its gains beside K_p."""
    import numpy as np

    from lct_opt.experiment import load_hinf

    K = load_hinf(hinf)

    def gain(w: float) -> float:
        n = K.A.shape[0]
        return float(abs((K.C @ np.linalg.solve(1j * w * np.eye(n) - K.A, K.B) + K.D)[0, 0]))

    return (
        f"with the paper's weights the H-inf gain is {gain(0.1):.1f} V/deg at 0.1 rad/s and "
        f"{gain(1.0):.1f} V/deg at 1 rad/s, below the existing K_p = {model.K_p:g} V/deg, "
        "so it rejects the slow wind less than P does (its near-integrator at -1e-3 rad/s "
        "acts only over hundreds of seconds)"
    )


def judge_claims(cmp: ComparisonResult, hinf_context: str = "") -> list[ClaimVerdict]:
    """Verdicts, with numbers, on the claims listed in the model spec (seed §4.2).

    ``hinf_context`` (see :func:`hinf_context`) is added where an H-inf claim fails.
    """
    S = cmp.scenarios
    m = cmp.mean
    out: list[ClaimVerdict] = []

    def fmt(pairs: list[tuple[str, float]], unit: str = '"') -> str:
        return ", ".join(f"{s} {v:.3g}{unit}" for s, v in pairs)

    def has(*ctrls: str) -> bool:
        return all(c in cmp.controllers for c in ctrls)

    if has("p"):
        vals = [(s, m(s, "p")) for s in S]
        bad = [(s, v) for s, v in vals if not v > REQUIREMENT]
        out.append(
            ClaimVerdict(
                "P exceeds 3 arcsec RMS in all nine cases (seed §4.2, Table 4)",
                not bad,
                f"P RMS: {fmt(vals)}",
                ""
                if not bad
                else f'P already meets 3" at {fmt(bad)}: the mean-wind bias '
                "K_p-limited offset and the gusts are smaller on this model than the paper's",
            )
        )
    if has("p", "hinf+lqrdob"):
        red = [(s, cmp.reduction_vs_p(s, "hinf+lqrdob")) for s in S]
        bad = [(s, r) for s, r in red if not r > 90.0]
        out.append(
            ClaimVerdict(
                "H-inf+LQR-DOB cuts RMS by over 90 % relative to P in all cases (seed §4.2)",
                not bad,
                f"reduction: {fmt(red, ' %')}",
                "" if not bad else f"below 90 % at {fmt(bad, ' %')}",
            )
        )
        if "v10-a2" in S:
            r = cmp.reduction_vs_p("v10-a2", "hinf+lqrdob")
            out.append(
                ClaimVerdict(
                    "At 10 m/s mean, 2 m/s gust the reduction exceeds 92 % (seed §4.2)",
                    r > 92.0,
                    f"reduction at v10-a2: {r:.2f} %",
                    "" if r > 92.0 else "the reduction at the mildest wind is smaller",
                )
            )
    if has("hinf+lqrdob"):
        vals = [(s, m(s, "hinf+lqrdob")) for s in S]
        expect = {s: s not in PAPER_FAILS for s in S}
        wrong = [(s, v) for s, v in vals if (v < REQUIREMENT) != expect[s]]
        out.append(
            ClaimVerdict(
                "H-inf+LQR-DOB meets 3 arcsec except at (15, 10), (20, 6) and (20, 10) (seed §4.2)",
                not wrong,
                f"H-inf+LQR-DOB RMS: {fmt(vals)}",
                ""
                if not wrong
                else "pass/fail differs from the paper at "
                + fmt(wrong)
                + " (the paper's pattern follows from its wind-to-torque factor; "
                "see `lct-opt calibrate`)",
            )
        )
    pairs = [
        ("p+lqrdob", "hinf", "P+LQR-DOB beats H-inf alone (seed §4.2)"),
        ("hinf", "p", "H-inf beats P (seed §4.2)"),
        ("hinf+lqrdob", "p+lqrdob", "H-inf+LQR-DOB beats P+LQR-DOB (seed §4.2)"),
    ]
    for better, worse, text in pairs:
        if not has(better, worse):
            continue
        diff = [(s, m(s, better) - m(s, worse)) for s in S]
        bad = [(s, d) for s, d in diff if not d < 0]
        why = "" if not bad else f"{better} is not better at " + ", ".join(s for s, _ in bad)
        if bad and "hinf" in better and hinf_context:
            why += "; " + hinf_context
        out.append(
            ClaimVerdict(
                text,
                not bad,
                "RMS difference (" + better + " minus " + worse + "): " + fmt(diff),
                why,
            )
        )
    if has("hinf+lqrdob"):
        grid = _grid(cmp, "hinf+lqrdob")
        if grid is not None:
            mono_v = bool(np.all(np.diff(grid, axis=0) > 0))
            mono_a = bool(np.all(np.diff(grid, axis=1) > 0))
            out.append(
                ClaimVerdict(
                    "Error grows with mean speed and with gust amplitude (seed §4.2)",
                    mono_v and mono_a,
                    "H-inf+LQR-DOB grid (rows 10/15/20 m/s, cols 2/6/10 m/s):\n"
                    + "\n".join("  " + " ".join(f"{x:8.3f}" for x in row) for row in grid),
                    ""
                    if mono_v and mono_a
                    else ("not monotone in mean speed; " if not mono_v else "")
                    + ("not monotone in gust amplitude" if not mono_a else ""),
                )
            )
    return out


def _grid(cmp: ComparisonResult, ctrl: str) -> np.ndarray | None:
    speeds, amps = (10, 15, 20), (2, 6, 10)
    names = [[f"v{v}-a{a}" for a in amps] for v in speeds]
    if not all(n in cmp.scenarios for row in names for n in row):
        return None
    return np.array([[cmp.mean(n, ctrl) for n in row] for row in names])
