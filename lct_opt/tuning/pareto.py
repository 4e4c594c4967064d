"""Pareto fronts of a constrained tuning: RMS (mean over winds) against the modulus margin and
against the encoder resolution.

Owns tracing the fronts (one constrained tuning of one gain set for all winds per point), the
typed front and its files (``pareto.json``, ``pareto_modulus.csv``, ``pareto_bits.csv``). Must
not plot: the figure and the sweep report's section are lct_opt.report.sweep.pareto.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lct_opt.io.atomic import atomic_write_json, atomic_write_text, finite_or_none
from lct_opt.io.errors import ConfigError
from lct_opt.io.resources import display_path
from lct_opt.tuning.constraint_report import InfeasibleError
from lct_opt.tuning.constraint_spec import (
    DEFAULT_MODULUS_MARGIN,
    ConstraintBound,
    ConstraintsSpec,
    ParetoSpec,
)
from lct_opt.tuning.spec import TuningSpec

PARETO_SCHEMA = "lct-opt/pareto"
PARETO_FILE = "pareto.json"
AXES = ("modulus_margin", "encoder_bits")
"""The two fronts: the modulus-margin bound (1) and the antenna encoder bits per revolution."""


@dataclass(frozen=True)
class ParetoPoint:
    """One tuning of a front.

    Attributes
    ----------
    axis : str
        One of :data:`AXES`.
    value : float
        The modulus-margin bound (1) or the encoder bits.
    feasible : bool
        The tuning found a point satisfying every constraint.
    objective : float
        Its objective, mean over winds, arcsec: the stationary RMS, with the quantisation noise
        on the bits front (NaN when infeasible).
    heldout : float
        Simulated held-out RMS, mean over winds, arcsec.
    modulus_margin : float
        Nominal modulus margin of the set (refined), 1.
    noise_rms : float
        Quantisation-noise RMS at the point's bits, arcsec (NaN on the margin front).
    gain_set : str
        The gain-set file, relative to the front's folder ("" when infeasible).
    message : str
        Why no feasible point was found ("" otherwise).
    """

    axis: str
    value: float
    feasible: bool
    objective: float
    heldout: float
    modulus_margin: float
    noise_rms: float
    gain_set: str = ""
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            k: finite_or_none(v) if isinstance(v, float) else v
            for k, v in dataclasses.asdict(self).items()
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ParetoPoint:
        nan = math.nan
        num = {
            k: nan if d.get(k) is None else float(d[k])
            for k in ("value", "objective", "heldout", "modulus_margin", "noise_rms")
        }
        return cls(
            d["axis"],
            feasible=bool(d["feasible"]),
            gain_set=str(d.get("gain_set", "")),
            message=str(d.get("message", "")),
            **num,
        )


@dataclass(frozen=True)
class ParetoFront:
    """Both fronts of one spec over the nine winds.

    Attributes
    ----------
    spec_file, spec_hash : str
    controller : str
    scenarios : tuple of str
    points : tuple of ParetoPoint
    """

    spec_file: str
    spec_hash: str
    controller: str
    scenarios: tuple[str, ...]
    points: tuple[ParetoPoint, ...]

    def axis(self, name: str) -> list[ParetoPoint]:
        return [p for p in self.points if p.axis == name]

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": PARETO_SCHEMA,
            "schema_version": 1,
            "spec_file": self.spec_file,
            "spec_hash": self.spec_hash,
            "controller": self.controller,
            "scenarios": list(self.scenarios),
            "points": [p.to_dict() for p in self.points],
        }

    def write(self, out: str | Path) -> list[Path]:
        """``pareto.json`` and one CSV per front in ``out``."""
        out = Path(out)
        files = [atomic_write_json(out / PARETO_FILE, self.to_dict())]
        for axis, name in (
            ("modulus_margin", "pareto_modulus.csv"),
            ("encoder_bits", "pareto_bits.csv"),
        ):
            pts = self.axis(axis)
            if not pts:
                continue
            cols = (
                "value",
                "feasible",
                "objective",
                "heldout",
                "modulus_margin",
                "noise_rms",
                "gain_set",
            )
            lines = [",".join([axis if c == "value" else c for c in cols])]
            for p in pts:
                d = p.to_dict()
                lines.append(
                    ",".join(
                        ""
                        if d[c] is None
                        else (f"{d[c]:.6g}" if isinstance(d[c], float) else str(d[c]))
                        for c in cols
                    )
                )
            files.append(atomic_write_text(out / name, "\n".join(lines) + "\n"))
        return files


def load_front(path: str | Path) -> ParetoFront:
    """Read ``pareto.json`` (a file, or the folder holding it)."""
    p = Path(path)
    if p.is_dir():
        p = p / PARETO_FILE
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(
            p,
            "<file>",
            f"cannot read a Pareto front ({exc})",
            "run `lct-opt tune --pareto --out DIR`",
        ) from exc
    if not isinstance(d, dict) or d.get("schema") != PARETO_SCHEMA:
        raise ConfigError(
            p,
            "schema",
            f"expected {PARETO_SCHEMA!r}",
            "pass the pareto.json of `lct-opt tune --pareto`",
        )
    return ParetoFront(
        d["spec_file"],
        d["spec_hash"],
        d["controller"],
        tuple(d["scenarios"]),
        tuple(ParetoPoint.from_dict(x) for x in d["points"]),
    )


# ------------------------------------------------------------------------ tracing


def _base_constraints(spec: TuningSpec) -> ConstraintsSpec:
    if spec.constraints is not None:
        return spec.constraints
    m = DEFAULT_MODULUS_MARGIN
    return ConstraintsSpec(
        bounds=(ConstraintBound("modulus_margin", m, m), ConstraintBound("stability", 0.0, 0.0))
    )


def point_specs(spec: TuningSpec) -> list[tuple[str, float, TuningSpec]]:
    """(axis, value, spec) of every point: the margin bound set on the nominal plant and (in
    the same ratio as the spec's) on the ensemble; the bits with the noise in the objective."""
    ps = spec.pareto or ParetoSpec()
    opt = (
        spec.optimizer
        if not ps.global_evals
        else dataclasses.replace(spec.optimizer, global_evals=ps.global_evals)
    )
    base = _base_constraints(spec)
    mod = base.bound("modulus_margin")
    ratio = (
        1.0
        if mod is None or mod.ensemble is None or not mod.nominal
        else mod.ensemble / mod.nominal
    )
    ens_on = mod is None or mod.ensemble is not None
    out = []
    for m in ps.modulus_margins:
        c = base.with_bound("modulus_margin", m, m * ratio if ens_on else None)
        out.append(
            ("modulus_margin", float(m), dataclasses.replace(spec, constraints=c, optimizer=opt))
        )
    if spec.objective == "stationary":
        for b in ps.encoder_bits:
            c = dataclasses.replace(
                base.without("encoder"), encoder_bits=int(b), encoder_in_objective=True
            )
            out.append(
                ("encoder_bits", float(b), dataclasses.replace(spec, constraints=c, optimizer=opt))
            )
    return out


def trace_pareto(
    spec: TuningSpec,
    model,
    base,
    out: str | Path,
    hinf=None,
    show_progress: bool = True,
    on_point: Callable[[ParetoPoint], None] | None = None,
) -> ParetoFront:
    """Tune one set for all nine winds at every point of the spec's ``[pareto]`` table.

    Each point's gain set goes to ``out/pareto/<axis>_<value>.json``; the front itself to
    ``out/pareto.json`` and the CSV files. The bits front needs the stationary objective (the
    noise joins it exactly); with another objective only the margin front is traced.

    Parameters
    ----------
    spec : TuningSpec
    model : ModelData
    base : GainSet
    out : path
    hinf : optional
        The base H-inf controller.
    show_progress : bool
    on_point : callable, optional
        Called with each point as it is done.
    """
    from lct_opt.model.scenario import list_scenarios, load_scenario
    from lct_opt.tuning.run import TuneJob, run_job

    out = Path(out)
    scenarios = [load_scenario(n) for n in list_scenarios()]
    points = []
    for axis, value, sp in point_specs(spec):
        name = f"{axis}_{value:g}"
        job = TuneJob(name, scenarios)
        try:
            res, gs, path = run_job(
                job, sp, model, base, out / "pareto", hinf, False, show_progress
            )
        except InfeasibleError as exc:
            pt = ParetoPoint(
                axis, value, False, math.nan, math.nan, math.nan, math.nan, "", str(exc)
            )
        else:
            pt = _point(axis, value, res, path.relative_to(out).as_posix())
        points.append(pt)
        if on_point is not None:
            on_point(pt)
    front = ParetoFront(
        display_path(spec.path) or "",
        spec.hash,
        spec.controller,
        tuple(s.name for s in scenarios),
        tuple(points),
    )
    front.write(out)
    return front


def _point(axis: str, value: float, res, rel: str) -> ParetoPoint:
    rep = res.constraints
    mm = rep.plants[0].modulus_margin if rep is not None and rep.plants else math.nan
    noise = (
        rep.plants[0].encoder
        if (rep is not None and rep.plants and axis == "encoder_bits")
        else math.nan
    )
    return ParetoPoint(
        axis,
        value,
        True,
        float(res.search_objective),
        float(res.heldout),
        float(mm),
        float(noise),
        rel,
    )


def feasible_points(points: Sequence[ParetoPoint]) -> list[ParetoPoint]:
    return [p for p in points if p.feasible]
