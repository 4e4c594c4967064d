"""Sweep results: per-cell scores, statistics, and the schema-versioned results document.

Owns the results.json format. Must not simulate or plot.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from lct_opt.controllers.parameters import UNITS
from lct_opt.io.errors import ConfigError
from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.model.params import ModelData
from lct_opt.studies.sweep.keys import (
    CACHE_SCHEMA,
    NUMERICS_SOURCES,
    SIM_OPTIONS,
    _finite,
    library_versions,
    source_hash,
)
from lct_opt.studies.sweep.plan import Cell, _Planned
from lct_opt.studies.sweep.spec import SweepSpec, _display_path
from lct_opt.tuning.gainfile import package_version

SCHEMA = "lct-opt/sweep"
SCHEMA_VERSION = 1
"""Version 1 of ``results.json``: schema, schema_version, name, spec {file, hash, text}, axes
{mean_speed, gust_amplitude, seeds}, controllers [...], param_sweeps [...], gain_sets {hash:
{...}}, provenance {...}, cells [...]. It holds no wall times, so the same spec gives the same
file byte for byte; timings go to ``run.json``."""


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class CellResult:
    """Scores of one cell over its seeds.

    Attributes
    ----------
    cell : Cell
    key : str
        Cache key (SHA-256 of the cell definition).
    rms_arcsec : tuple of float
        RMS pointing error over the scoring window per seed, arcsec (NaN where diverged).
    max_abs_arcsec : tuple of float
        Max |e| over the window per seed, arcsec (NaN where diverged).
    diverged : tuple of bool
    reason : str
        Why the first diverged seed diverged ("" when none did).
    sat_fraction : tuple of float
        Fraction of the window with the command saturated, per seed.
    spectral_radius : float
        Of the linearised fine-tracking loop (>= 1: unstable).
    gain_set : str
        Content hash of the entry's gain set (a key of :attr:`SweepResult.gain_sets`);
        ``param`` cells change ``cell.param`` to ``cell.value`` from it.
    retuned : dict or None
        The retuned gain set (``retune`` entries).
    """

    cell: Cell
    key: str
    rms_arcsec: tuple[float, ...]
    max_abs_arcsec: tuple[float, ...]
    diverged: tuple[bool, ...]
    reason: str
    sat_fraction: tuple[float, ...]
    spectral_radius: float
    gain_set: str
    retuned: dict | None = None

    @property
    def n_diverged(self) -> int:
        return int(sum(self.diverged))

    @property
    def mean(self) -> float:
        """Mean RMS over seeds, arcsec; NaN when any seed diverged."""
        return float("nan") if any(self.diverged) else float(np.mean(self.rms_arcsec))

    @property
    def std(self) -> float:
        """Sample standard deviation of the RMS over seeds, arcsec (0 for one seed)."""
        if any(self.diverged):
            return float("nan")
        return float(np.std(self.rms_arcsec, ddof=1)) if len(self.rms_arcsec) > 1 else 0.0

    def to_dict(self) -> dict:
        c = self.cell
        return {
            "key": self.key,
            "kind": c.kind,
            "label": c.label,
            "controller": c.controller,
            "mean_speed": c.mean_speed,
            "gust_amplitude": c.gust_amplitude,
            "param": c.param,
            "value": c.value,
            "sweep": c.sweep,
            "seeds": list(c.seeds),
            "rms_arcsec": [_finite(x) for x in self.rms_arcsec],
            "max_abs_arcsec": [_finite(x) for x in self.max_abs_arcsec],
            "diverged": list(self.diverged),
            "n_diverged": self.n_diverged,
            "reason": self.reason,
            "mean_rms_arcsec": _finite(self.mean),
            "std_rms_arcsec": _finite(self.std),
            "sat_fraction": list(self.sat_fraction),
            "spectral_radius": self.spectral_radius,
            "gain_set": self.gain_set,
            "retuned": None if self.retuned is None else self.retuned["params"],
        }


def _cell_result(p: _Planned, r: dict) -> CellResult:
    nan = float("nan")
    return CellResult(
        p.cell,
        p.key,
        tuple(nan if x is None else float(x) for x in r["rms_arcsec"]),
        tuple(nan if x is None else float(x) for x in r["max_abs_arcsec"]),
        tuple(bool(x) for x in r["diverged"]),
        str(r["reason"]),
        tuple(float(x) for x in r["sat_fraction"]),
        float(r["spectral_radius"]),
        p.resolved.content_hash,
        r.get("retuned"),
    )


@dataclass(frozen=True)
class SweepStats:
    """How a sweep ran (not part of its results).

    Attributes
    ----------
    cells_total : int
    cells_cached : int
        Read from the cache.
    cells_computed : int
        Simulated in this call.
    runs_computed : int
        Closed-loop runs simulated in this call.
    batches : int
        Tasks sent to the executor.
    batch_runs : int
        Target runs per task used.
    executor : str
    workers : int
    wall_s : float
        Wall time of the call, s.
    compute_s : float
        Sum over tasks of the wall time spent in the workers, s.
    cpu_s : float
        Sum over tasks of the workers' CPU time, s.
    """

    cells_total: int
    cells_cached: int
    cells_computed: int
    runs_computed: int
    batches: int
    batch_runs: int
    executor: str
    workers: int
    wall_s: float
    compute_s: float
    cpu_s: float = 0.0


@dataclass(frozen=True)
class SweepProgress:
    """Progress report passed to the callback after the cache scan and after each task.

    Attributes
    ----------
    cells_done, cells_total : int
        Cells finished (cached or computed) and in all.
    cells_cached, cells_computed : int
    batches_done, batches_total : int
    elapsed_s : float
        Since the computation started, s.
    eta_s : float or None
        Estimated time to finish, s (None until a task has returned).
    """

    cells_done: int
    cells_total: int
    cells_cached: int
    cells_computed: int
    batches_done: int
    batches_total: int
    elapsed_s: float
    eta_s: float | None

    @property
    def cells_remaining(self) -> int:
        return self.cells_total - self.cells_done


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep.

    Attributes
    ----------
    spec : SweepSpec
    cells : tuple of CellResult
        In :func:`expand_cells` order.
    gain_sets : dict
        Content hash to the gain set's description (parameters, file, hashes).
    provenance : dict
    stats : SweepStats
    out : Path
        The output folder (``results.json``, ``run.json``, ``cache/``).
    """

    spec: SweepSpec
    cells: tuple[CellResult, ...]
    gain_sets: dict[str, dict]
    provenance: dict
    stats: SweepStats
    out: Path
    document: dict = field(repr=False, default_factory=dict)

    def grid(self, label: str) -> np.ndarray:
        """Mean RMS per grid point, (n_gust, n_speed) arcsec; NaN where diverged."""
        spec = self.spec
        out = np.full((len(spec.gust_amplitudes), len(spec.mean_speeds)), np.nan)
        iv = {v: j for j, v in enumerate(spec.mean_speeds)}
        ia = {a: i for i, a in enumerate(spec.gust_amplitudes)}
        for c in self.cells:
            if c.cell.kind == "grid" and c.cell.label == label:
                out[ia[c.cell.gust_amplitude], iv[c.cell.mean_speed]] = c.mean
        return out

    @property
    def results_file(self) -> Path:
        return self.out / "results.json"


def _gain_set_doc(p: _Planned, model: ModelData) -> dict:
    r = p.resolved
    g = r.gains.as_dict()
    return {
        "source": r.source,
        "file": r.file,
        "file_sha256": r.file_sha256,
        "scenario": r.scenario,
        "params": {k: {"value": v, "unit": UNITS.get(k, "")} for k, v in g.items()},
        "K_p_model": model.K_p,
        "hinf": None
        if r.hinf is None
        else {"sha256": r.hinf_hash, "order": int(r.hinf.A.shape[0]), "source": r.hinf_source},
        "used_by": [],
    }


def _document(
    spec: SweepSpec, model: ModelData, planned: list[_Planned], cells: list[CellResult]
) -> tuple[dict, dict[str, dict], dict]:
    gain_sets: dict[str, dict] = {}
    for p, c in zip(planned, cells, strict=True):
        if c.gain_set not in gain_sets:
            gain_sets[c.gain_set] = _gain_set_doc(p, model)
        used = gain_sets[c.gain_set]["used_by"]
        tag = f"{c.cell.label} ({c.cell.kind})"
        if tag not in used:
            used.append(tag)
    base = spec.base
    prov = {
        "model_hash": model.hash,
        "model_file": _display_path(model.path),
        "calibration_file": _display_path(model.calibration_path),
        "spec_hash": spec.hash,
        "spec_file": _display_path(spec.path),
        "package_version": package_version(),
        "numerics_hash": source_hash(),
        "numerics_files": [_display_path(q) for q in NUMERICS_SOURCES],
        "libraries": library_versions(),
        "cache_schema": CACHE_SCHEMA,
        "base_scenario": {
            "name": base.name,
            "hash": base.hash,
            "dt_s": base.dt,
            "horizon_s": base.horizon,
            "window_s": list(base.window),
            "step_deg": base.step_deg,
            "gust_seed": base.seed,
            "gust_scaling": base.gust_scaling,
        },
        "seeds": list(spec.seeds),
        "seeding": "run seed s of every cell uses SeedSequence([gust_seed, s])",
        "sim_options": asdict(SIM_OPTIONS),
        "requirement_arcsec": REQUIREMENT_ARCSEC,
    }
    param_sweeps = []
    for i, ps in enumerate(spec.param_sweeps):
        base_cell = next(p for p in planned if p.cell.kind == "param" and p.cell.sweep == i)
        base_gains = base_cell.resolved.gains
        axes = []
        for a in ps.axes:
            bv = getattr(base_gains, a.name)
            if bv is None:  # K_p from the model file
                bv = model.K_p
            axes.append({"name": a.name, "unit": a.unit, "values": list(a.values), "base": bv})
        param_sweeps.append(
            {
                "label": ps.entry.label,
                "controller": ps.entry.controller,
                "gains": ps.entry.gains.describe(),
                "mean_speed": ps.mean_speed,
                "gust_amplitude": ps.gust_amplitude,
                "seeds": list(ps.seeds),
                "axes": axes,
                "base_gain_set": base_cell.resolved.content_hash,
            }
        )
    doc = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "name": spec.name,
        "spec": {"file": _display_path(spec.path), "hash": spec.hash, "text": spec.text},
        "axes": {
            "mean_speed": list(spec.mean_speeds),
            "gust_amplitude": list(spec.gust_amplitudes),
            "seeds": list(spec.seeds),
            "units": {"mean_speed": "m/s", "gust_amplitude": "m/s", "rms": "arcsec"},
        },
        "controllers": [
            {
                "label": e.label,
                "controller": e.controller,
                "gains": e.gains.describe(),
                "retune": e.retune,
            }
            for e in spec.controllers
        ],
        "param_sweeps": param_sweeps,
        "gain_sets": gain_sets,
        "provenance": prov,
        "cells": [c.to_dict() for c in cells],
    }
    return doc, gain_sets, prov


def load_results(path: str | Path) -> dict:
    """Read a sweep's ``results.json`` (a folder or the file), checking its schema.

    Raises
    ------
    ConfigError
        Missing file, invalid JSON or another schema.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "results.json"
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ConfigError(
            p, "<file>", "no sweep results here", "run `lct-opt sweep SPEC --out DIR` first"
        ) from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(p, "<syntax>", f"not valid JSON ({exc})", "re-run the sweep") from exc
    if doc.get("schema") != SCHEMA:
        raise ConfigError(
            p, "schema", f"expected {SCHEMA!r}, got {doc.get('schema')!r}", "pass a sweep folder"
        )
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise ConfigError(
            p,
            "schema_version",
            f"unsupported {doc.get('schema_version')!r}",
            f"re-run the sweep with this version (schema {SCHEMA_VERSION})",
        )
    return doc
