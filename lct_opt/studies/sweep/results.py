"""Sweep results in memory: per-cell scores, statistics, progress and the finished sweep.

Owns :class:`CellResult`, :class:`SweepStats`, :class:`SweepProgress` and
:class:`SweepResult`. Must not simulate, plot or format. The ``results.json`` format lives in
:mod:`lct_opt.studies.sweep.document`; its records are re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lct_opt.studies.sweep.document import (
    SCHEMA,
    SCHEMA_VERSION,
    BaseScenarioRecord,
    CellRecord,
    ControllerRecord,
    GainParam,
    GainSetRecord,
    GridAxes,
    HinfRecord,
    ParamAxisRecord,
    ParamSweepRecord,
    Provenance,
    SpecRecord,
    SweepDocument,
)
from lct_opt.studies.sweep.keys import _finite
from lct_opt.studies.sweep.plan import Cell, _Planned
from lct_opt.studies.sweep.spec import SweepSpec

__all__ = [
    "BaseScenarioRecord",
    "CellRecord",
    "CellResult",
    "ControllerRecord",
    "GainParam",
    "GainSetRecord",
    "GridAxes",
    "HinfRecord",
    "ParamAxisRecord",
    "ParamSweepRecord",
    "Provenance",
    "SCHEMA",
    "SCHEMA_VERSION",
    "SpecRecord",
    "SweepDocument",
    "SweepProgress",
    "SweepResult",
    "SweepStats",
]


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

    def record(self) -> CellRecord:
        """The cell as ``results.json`` stores it (NaN scores become None)."""
        c = self.cell
        return CellRecord(
            key=self.key,
            kind=c.kind,
            label=c.label,
            controller=c.controller,
            mean_speed=c.mean_speed,
            gust_amplitude=c.gust_amplitude,
            param=c.param,
            value=c.value,
            sweep=c.sweep,
            seeds=tuple(c.seeds),
            rms_arcsec=tuple(_finite(x) for x in self.rms_arcsec),
            max_abs_arcsec=tuple(_finite(x) for x in self.max_abs_arcsec),
            diverged=tuple(self.diverged),
            n_diverged=self.n_diverged,
            reason=self.reason,
            mean_rms_arcsec=_finite(self.mean),
            std_rms_arcsec=_finite(self.std),
            sat_fraction=tuple(self.sat_fraction),
            spectral_radius=self.spectral_radius,
            gain_set=self.gain_set,
            retuned=None if self.retuned is None else self.retuned["params"],
        )

    def to_dict(self) -> dict:
        """The JSON object of :meth:`record`."""
        return self.record().to_dict()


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
    document : SweepDocument
        What ``results.json`` holds.
    stats : SweepStats
    out : Path
        The output folder (``results.json``, ``run.json``, ``cache/``).
    """

    spec: SweepSpec
    cells: tuple[CellResult, ...]
    document: SweepDocument = field(repr=False)
    stats: SweepStats
    out: Path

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
    def gain_sets(self) -> dict[str, GainSetRecord]:
        """Content hash to the gain set's record (parameters, file, hashes)."""
        return self.document.gain_sets

    @property
    def provenance(self) -> Provenance:
        return self.document.provenance

    @property
    def results_file(self) -> Path:
        return self.out / "results.json"
