"""Tuning jobs end to end: objectives, progress bar, gain-set files and the summary table.

Owns the orchestration behind ``lct-opt tune``; optimisation is in lct_opt.tuning.optimizers
and the file format in lct_opt.tuning.gainfile.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lct_opt.controllers.gains import GainSet
from lct_opt.io.atomic import atomic_write_text
from lct_opt.io.progress import progress_bar
from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.tuning.gainfile import gainset_document, write_gainset
from lct_opt.tuning.objective import TuningObjective
from lct_opt.tuning.optimizers import TuneResult, tune
from lct_opt.tuning.spec import TuningSpec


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


def _scores(seeds, per: dict[str, list[float]]) -> dict:
    return {
        "seeds": list(seeds),
        "per_scenario": per,
        "mean": float(np.mean([np.mean(v) for v in per.values()])),
    }


def run_job(
    job: TuneJob,
    spec: TuningSpec,
    model: ModelData,
    base: GainSet,
    out: Path,
    hinf=None,
    resume: bool = False,
    show_progress: bool = True,
) -> tuple[TuneResult, Path]:
    """Tune one job and write ``out/<name>.json``."""
    if job.robust:
        spec = dataclasses.replace(spec, objective="worst")
    obj = TuningObjective(spec, job.scenarios, model, base, hinf)
    held = TuningObjective(spec, job.scenarios, model, base, hinf, seeds=spec.heldout_seeds)
    total = spec.optimizer.global_evals + spec.optimizer.ipopt_iter
    t0 = time.perf_counter()
    with progress_bar(total, f"tune {job.name}", "eval", disable=not show_progress) as bar:

        def progress(info: dict) -> None:
            done = info.get("evals", spec.optimizer.global_evals) + (
                info.get("grads", 0) if info["stage"] == "ipopt" else 0
            )
            bar.n = min(done, total)
            best = info.get("best", info.get("smoothed"))
            bar.set_postfix_str(f'{info["stage"]} best {best:.4f}" {time.perf_counter() - t0:.0f}s')
            bar.refresh()

        res = tune(obj, held, out / ".checkpoints" / f"{job.name}.ckpt", resume, progress)
    doc = gainset_document(
        controller=spec.controller,
        gains=res.gains,
        model=model,
        scenarios=res.scenarios,
        scenario_hashes={sc.name: sc.hash for sc in job.scenarios},
        dt=job.scenarios[0].dt,
        hinf=obj.setup.hinf,
        train=_scores(spec.train_seeds, res.train_rms),
        heldout=_scores(spec.heldout_seeds, res.heldout_rms),
        baseline={
            "gains": base.as_dict(),
            "train": _scores(spec.train_seeds, res.baseline_train_rms),
            "heldout": _scores(spec.heldout_seeds, res.baseline_heldout_rms),
        },
        spec_hash=spec.hash,
        spec_file=str(spec.path),
        optimizer={
            "method": res.method,
            "objective": spec.objective,
            "tuned": list(spec.names),
            "n_evals": res.n_evals,
            "n_grads": res.n_grads,
            "stages": res.stages,
            "smooth_eps_deg": spec.optimizer.smooth_eps,
            "seed": spec.optimizer.seed,
        },
        wall_s=res.wall_s,
        sampling=obj.setup.structure.sampling,
    )
    return res, write_gainset(out / f"{job.name}.json", doc)


def run_tune_jobs(
    jobs: list[TuneJob],
    spec: TuningSpec,
    model: ModelData,
    base: GainSet,
    out: Path,
    hinf=None,
    resume: bool = False,
    show_progress: bool = True,
) -> dict:
    """Run jobs in turn; write each gain set and ``summary.md``/``summary.csv`` (for >1)."""
    rows, files = [], []
    t0 = time.perf_counter()
    for job in jobs:
        res, path = run_job(job, spec, model, base, out, hinf, resume, show_progress)
        files.append(path)
        for sc in res.scenarios:
            b, t = float(np.mean(res.baseline_heldout_rms[sc])), float(np.mean(res.heldout_rms[sc]))
            rows.append(
                {
                    "gain_set": job.name,
                    "scenario": sc,
                    "default_heldout": b,
                    "tuned_heldout": t,
                    "improvement_pct": 100 * (1 - t / b),
                    "meets_3": bool(t < REQUIREMENT_ARCSEC),
                    "wall_s": res.wall_s,
                    "train_objective": res.objective,
                }
            )
    wall = time.perf_counter() - t0
    head = (
        "| gain set | scenario | default (held-out) | tuned (held-out) | change | "
        '3" |\n|---|---|---|---|---|---|'
    )
    md = [
        f"Held-out RMS over 10-20 s, arcsec, mean over seeds {list(spec.heldout_seeds)} "
        f"(training seeds {list(spec.train_seeds)}); controller {spec.controller}; "
        f"spec {spec.path.name if spec.path else ''}",
        "",
        head,
    ]
    for r in rows:
        md.append(
            f"| {r['gain_set']} | {r['scenario']} | {r['default_heldout']:.3f} | "
            f"{r['tuned_heldout']:.3f} | {-r['improvement_pct']:+.1f} % | "
            f"{'meets' if r['meets_3'] else 'misses'} |"
        )
    md.append("")
    md.append(f"Total tuning time {wall:.1f} s.")
    text = "\n".join(md)
    if len(rows) > 1:
        stem = "summary" if not jobs[0].robust else "summary_robust"
        files.append(atomic_write_text(out / f"{stem}.md", text + "\n"))
        keys = list(rows[0])
        csv = [",".join(keys)] + [
            ",".join(f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k]) for k in keys)
            for r in rows
        ]
        files.append(atomic_write_text(out / f"{stem}.csv", "\n".join(csv) + "\n"))
    text += "\nwrote:\n" + "\n".join(f"  {f}" for f in files)
    return {"json": {"rows": rows, "files": [str(f) for f in files], "wall_s": wall}, "text": text}
