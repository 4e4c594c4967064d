"""Tuning jobs end to end: objectives, optimiser, held-out scores and the typed gain set.

Owns the orchestration behind :func:`tune` and ``lct-opt tune``: one typed
:class:`~lct_opt.tuning.gainfile.GainSetFile` per job, written to ``--out`` with a run file
beside it. Optimisation is in :mod:`lct_opt.tuning.optimizers`, the file format in
:mod:`lct_opt.tuning.gainfile`, the summary table in :mod:`lct_opt.report.tuning`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lct_opt.controllers.gains import GainSet
from lct_opt.io.progress import Stages
from lct_opt.io.resources import display_path
from lct_opt.io.runfile import write_run_file
from lct_opt.io.safetext import check_name, confined
from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.tuning.gainfile import GainSetFile, Scores, make_gainset
from lct_opt.tuning.ipopt_callback import ProgressFn
from lct_opt.tuning.objective import TuningObjective
from lct_opt.tuning.optimizers import TuneResult
from lct_opt.tuning.optimizers import tune as optimise
from lct_opt.tuning.spec import TuningSpec, load_tuning_spec


@dataclass(frozen=True)
class TuneJob:
    """One gain set to tune.

    Attributes
    ----------
    name : str
        File stem of the gain set (scenario name, or ``robust``).
    scenarios : list of Scenario
    robust : bool
        Min-max over the scenarios (the spec's objective is overridden to ``worst``).
    """

    name: str
    scenarios: list[Scenario]
    robust: bool = False


@dataclass(frozen=True)
class TuneRow:
    """One line of the tuning summary: a gain set on one of its scenarios.

    Attributes
    ----------
    gain_set, scenario : str
    default_heldout, tuned_heldout : float
        Mean held-out RMS of the starting and the tuned set, arcsec.
    train_objective : float
        The tuned set's training objective, arcsec.
    window : tuple of float
        The scenario's scoring window, s.
    """

    gain_set: str
    scenario: str
    default_heldout: float
    tuned_heldout: float
    train_objective: float
    window: tuple[float, float] = (10.0, 20.0)

    @property
    def change_pct(self) -> float:
        """Change of the held-out RMS against the starting set, % (negative is better)."""
        return 100.0 * (self.tuned_heldout / self.default_heldout - 1.0)

    @property
    def meets(self) -> bool:
        """Whether the tuned set meets the 3 arcsec requirement (seed §1)."""
        return bool(self.tuned_heldout < REQUIREMENT_ARCSEC)


@dataclass(frozen=True)
class TuneSummary:
    """What a batch of tuning jobs produced.

    Attributes
    ----------
    rows : tuple of TuneRow
    gain_sets : tuple of GainSetFile
    files : tuple of Path
        The gain-set files written (and the run file).
    spec : TuningSpec
    robust : bool
    wall_s : float
        Total wall time, s (run-dependent; written to the run file only).
    """

    rows: tuple[TuneRow, ...]
    gain_sets: tuple[GainSetFile, ...]
    files: tuple[Path, ...]
    spec: TuningSpec
    robust: bool
    wall_s: float


def _scores(seeds: Sequence[int], per: dict[str, list[float]]) -> Scores:
    return Scores(tuple(seeds), {k: tuple(v) for k, v in per.items()})


def tuned_gain_set(
    res: TuneResult, obj: TuningObjective, spec: TuningSpec, base: GainSet, model: ModelData
) -> GainSetFile:
    """The typed gain set of one optimiser result, with its scores and provenance."""
    return make_gainset(
        controller=spec.controller,
        gains=res.gains,
        model=model,
        scenarios=res.scenarios,
        dt=obj.scenarios[0].dt,
        feedback=res.hinf if res.hinf is not None else obj.setup.hinf,
        train=_scores(spec.train_seeds, res.train_rms),
        heldout=_scores(spec.heldout_seeds, res.heldout_rms),
        baseline_gains=base,
        baseline_train=_scores(spec.train_seeds, res.baseline_train_rms),
        baseline_heldout=_scores(spec.heldout_seeds, res.baseline_heldout_rms),
        sampling=obj.setup.structure.sampling,
        scenario_hashes={sc.name: sc.hash for sc in obj.scenarios},
        spec_hash=spec.hash,
        spec_file=display_path(spec.path) or "",
        optimizer={
            "method": res.method,
            "objective": spec.objective,
            "tuned": list(spec.names),
            "n_evals": res.n_evals,
            "n_grads": res.n_grads,
            "stages": res.stages,
            "smooth_eps_deg": spec.optimizer.smooth_eps,
            "seed": spec.optimizer.seed,
            **({"cotuned_hinf": res.cotuned} if res.cotuned else {}),
        },
        constraints=_constraint_record(res),
    )


def _constraint_record(res: TuneResult) -> dict:
    """What the gain set's provenance records of the hard constraints (empty without)."""
    if res.constraints is None:
        return {}
    return {**res.constraint_provenance, "report": res.constraints.to_dict()}


def tune(
    scenarios: Scenario | Sequence[Scenario],
    spec: TuningSpec | str | Path | None = None,
    model: ModelData | None = None,
    base: GainSet | None = None,
    hinf=None,
    checkpoint: Path | None = None,
    resume: bool = False,
    progress: ProgressFn | None = None,
) -> tuple[GainSetFile, TuneResult]:
    """Tune a gain set on one scenario (or several, by the spec's objective).

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario
    spec : TuningSpec or path or name, optional
        The shipped ``dob_cpc`` spec when omitted.
    model : ModelData, optional
        The shipped model when omitted.
    base : GainSet, optional
        Starting point and the values of the parameters not tuned (shipped defaults).
    hinf : optional
        H-inf controller for ``hinf`` controllers (the one designed for ``model``'s plant).
    checkpoint : Path, optional
        Resumable optimiser state.
    resume : bool
    progress : callable, optional
        Called with a dict per optimiser update (stage, evaluations, best value).

    Returns
    -------
    (GainSetFile, TuneResult)
        The gain set as it would be written, and the optimiser's record.
    """
    from lct_opt.model.params import load_model

    if progress:
        progress({"stage": "start", "evals": 0, "best": math.nan})  # before any compilation
    scs = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
    sp = spec if isinstance(spec, TuningSpec) else load_tuning_spec(spec)
    m = load_model() if model is None else model
    g = GainSet() if base is None else base
    obj = TuningObjective(sp, scs, m, g, hinf)
    held = TuningObjective(sp, scs, m, g, hinf, seeds=sp.heldout_seeds)
    res = optimise(obj, held, checkpoint, resume, progress)
    return tuned_gain_set(res, obj, sp, g, m), res


STAGE_NAMES = {
    "start": "start point",
    "cma": "CMA-ES",
    "de": "differential evolution",
    "ipopt": "IPOPT polish",
    "score": "scoring (training and held-out seeds)",
}
"""How the tuning stages are named in progress lines."""


class _TuneProgress:
    """The optimiser's reports drawn as one bar per stage, with the best EXACT objective.

    The IPOPT stage's smoothed trial values are never shown as "best": its reports carry the
    best exact value from before the stage, and the stage's own exact value once it ends.
    """

    def __init__(self, name: str, spec: TuningSpec, disable: bool) -> None:
        opt = spec.optimizer
        totals = {
            "start": 1,
            "cma": opt.global_evals,
            "de": opt.global_evals,
            "ipopt": opt.ipopt_evals,
            "score": 4,
        }
        self.stages = Stages(f"tune {name}", totals, "eval", disable, STAGE_NAMES)
        self.best = math.inf
        self.t0 = time.perf_counter()

    def __call__(self, info: dict) -> None:
        best = info.get("best", math.nan)
        if best is not None and math.isfinite(best):
            self.best = min(self.best, float(best))
        shown = f'best {self.best:.4f}" (exact)' if math.isfinite(self.best) else "best -"
        if info["stage"] == "ipopt" and "smoothed" in info:
            shown += f', trial {info["smoothed"]:.4f}" (smoothed)'
        self.stages.report(info["stage"], int(info.get("evals", 0)), shown)


def run_job(
    job: TuneJob,
    spec: TuningSpec,
    model: ModelData,
    base: GainSet,
    out: Path,
    hinf=None,
    resume: bool = False,
    show_progress: bool = True,
) -> tuple[TuneResult, GainSetFile, Path]:
    """Tune one job and write ``out/<name>.json`` (a safe name, confined to ``out``)."""
    name = check_name(job.name, None, "job name")
    target = confined(out, f"{name}.json")
    if job.robust:
        spec = dataclasses.replace(spec, objective="worst")
    report = _TuneProgress(job.name, spec, disable=not show_progress)
    with report.stages:
        gs, res = tune(
            job.scenarios,
            spec,
            model,
            base,
            hinf,
            confined(out, ".checkpoints", f"{name}.ckpt"),
            resume,
            report,
        )
    return res, gs, gs.write(target)


def run_tune_jobs(
    jobs: list[TuneJob],
    spec: TuningSpec,
    model: ModelData,
    base: GainSet,
    out: Path,
    hinf=None,
    resume: bool = False,
    show_progress: bool = True,
) -> TuneSummary:
    """Run jobs in turn; write each gain set and ``run.json`` (the wall times) to ``out``."""
    rows, sets, files, timings = [], [], [], {}
    t0 = time.perf_counter()
    for job in jobs:
        res, gs, path = run_job(job, spec, model, base, out, hinf, resume, show_progress)
        windows = {sc.name: (float(sc.window[0]), float(sc.window[1])) for sc in job.scenarios}
        sets.append(gs)
        files.append(path)
        timings[job.name] = res.wall_s
        for sc in res.scenarios:
            rows.append(
                TuneRow(
                    job.name,
                    sc,
                    float(np.mean(res.baseline_heldout_rms[sc])),
                    float(np.mean(res.heldout_rms[sc])),
                    res.objective,
                    windows.get(sc, (10.0, 20.0)),
                )
            )
    wall = time.perf_counter() - t0
    timings["total"] = wall
    robust = bool(jobs and jobs[0].robust)
    files.append(
        write_run_file(
            out,
            "tune --robust" if robust else "tune",
            timings,
            name="run_robust.json" if robust else "run.json",
        )
    )
    return TuneSummary(tuple(rows), tuple(sets), tuple(files), spec, robust, wall)
