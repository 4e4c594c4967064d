"""Sweep planning: a spec expanded into cells, each with its resolved gain set and cache key.

Owns the cells and gain resolution at each grid point. Must not simulate or write files.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

from lct_opt.controllers.catalog import Controller
from lct_opt.controllers.feedback import StateSpaceController
from lct_opt.controllers.gains import DEFAULT_GAINS_FILE, GainSet
from lct_opt.io.errors import ConfigError
from lct_opt.io.toml import file_sha256
from lct_opt.loop.setup import load_hinf
from lct_opt.loop.structure import Sampling
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.studies.sweep.keys import (
    CACHE_SCHEMA,
    PAPER_POINTS,
    RETUNE_SOURCES,
    SIM_OPTIONS,
    _sha,
    hinf_hash,
    library_versions,
    source_hash,
)
from lct_opt.studies.sweep.spec import ControllerEntry, GainSource, SweepSpec, _display_path
from lct_opt.tuning.gainfile import package_version
from lct_opt.tuning.sources import load_gain_ref

# ------------------------------------------------------------------------------- cells


@dataclass(frozen=True)
class Cell:
    """One point of a sweep: a controller with its gain set at one wind, over its seeds.

    Attributes
    ----------
    kind : str
        ``"grid"`` (wind grid) or ``"param"`` (a parameter-sweep curve).
    label : str
        The controller entry's label.
    controller : str
    mean_speed : float
        Mean wind speed, m/s.
    gust_amplitude : float
        Gust amplitude (seed Eq. 35), m/s.
    seeds : tuple of int
    param : str or None
        The swept gain parameter (``"param"`` cells).
    value : float or None
        Its value, in its unit (:data:`lct_opt.controllers.gains.UNITS`).
    sweep : int or None
        Index of the parameter sweep in the spec.
    """

    kind: str
    label: str
    controller: str
    mean_speed: float
    gust_amplitude: float
    seeds: tuple[int, ...]
    param: str | None = None
    value: float | None = None
    sweep: int | None = None


@dataclass(frozen=True)
class ResolvedGains:
    """The gain set a cell runs with, and where it came from.

    Attributes
    ----------
    gains : GainSet
    hinf : StateSpaceController or None
        The feedback block of ``hinf*`` controllers.
    source : str
        The gain source's description (``"default"``, ``"tuned (results/gains)"``, ...).
    file : str
        The gain-set file, relative to the repository when inside it.
    file_sha256 : str
    scenario : str or None
        The paper scenario whose tuned set was taken (``"tuned"`` sources).
    hinf_source : str or None
    """

    gains: GainSet
    hinf: StateSpaceController | None
    source: str
    file: str
    file_sha256: str
    scenario: str | None = None
    hinf_source: str | None = None

    @property
    def hinf_hash(self) -> str | None:
        return hinf_hash(self.hinf)

    @property
    def content_hash(self) -> str:
        """SHA-256 of the gain values and the H-inf matrices: what the numbers depend on."""
        return _sha({"gains": self.gains.as_dict(), "hinf": self.hinf_hash})


def nearest_paper_scenario(mean_speed: float, gust_amplitude: float) -> str:
    """Name of the paper case nearest (Euclidean, m/s) to a wind; ties go to the stronger."""
    v, a = min(
        PAPER_POINTS,
        key=lambda p: (math.hypot(p[0] - mean_speed, p[1] - gust_amplitude), -p[0], -p[1]),
    )
    return f"v{v:g}-a{a:g}"


class _GainResolver:
    """Resolves (entry, wind) to gains, loading each file once."""

    def __init__(self, spec: SweepSpec, model: ModelData) -> None:
        self.spec = spec
        self.model = model
        self._files: dict[tuple[str, bool], tuple[GainSet, StateSpaceController | None, str]] = {}
        """(file, force) -> (gains, the file's H-inf block or None, the file's sha256)."""
        self._hinf: dict[str, StateSpaceController] = {}

    def _hinf_for(self, entry: ControllerEntry) -> StateSpaceController:
        key = str(entry.hinf)
        if key not in self._hinf:
            self._hinf[key] = load_hinf(entry.hinf, self.model)
        return self._hinf[key]

    def _load(self, entry: ControllerEntry, path: Path, field_: str) -> tuple:
        ck = (str(path), entry.gains.force)
        if ck not in self._files:
            sha = file_sha256(path)
            try:
                lg = load_gain_ref(path, self.model, force=entry.gains.force)
            except ConfigError as exc:
                raise ConfigError(
                    self.spec.path,
                    field_,
                    f"{exc.path}, field '{exc.field}': {exc.problem}",
                    f"{exc.fix} (in a sweep spec, force = true in the entry)",
                ) from exc
            if lg.controller is not None and lg.controller != entry.controller:
                raise ConfigError(
                    self.spec.path,
                    field_,
                    f"{_display_path(path)} was tuned for {lg.controller!r}, the entry runs "
                    f"{entry.controller!r}",
                    f"set controller = {lg.controller!r} or use a gain set tuned for "
                    f"{entry.controller!r}",
                )
            self._files[ck] = (lg.gains, lg.hinf, sha)
        return self._files[ck]

    def resolve(self, entry: ControllerEntry, mean_speed: float, gust: float) -> ResolvedGains:
        src: GainSource = entry.gains
        field_ = f"{entry.field}.gains" if entry.field else "gains"
        scenario = None
        if src.kind == "default":
            path = DEFAULT_GAINS_FILE
        elif src.kind == "file" and src.path is not None:
            path = src.path
        else:
            folder = src.path
            if folder is None:
                raise ConfigError(self.spec.path, field_, "no gains_dir", "add gains_dir")
            if src.kind == "robust":
                path = folder / "robust.json"
            else:
                scenario = nearest_paper_scenario(mean_speed, gust)
                path = folder / f"{scenario}.json"
            if not path.is_file():
                what = (
                    "the robust gain set"
                    if src.kind == "robust"
                    else f"the tuned gain set of {scenario} (the paper case nearest "
                    f"{mean_speed:g} m/s, {gust:g} m/s)"
                )
                cmd = "lct-opt tune --robust" if src.kind == "robust" else "lct-opt tune --all"
                raise ConfigError(
                    self.spec.path,
                    field_,
                    f"{what} is missing: no file {path}",
                    f'run `{cmd}` first, set gains_dir to where they are, or use gains = "default"',
                )
        gains, file_hinf, sha = self._load(entry, path, field_)
        hinf = None
        hinf_src = None
        if Controller(entry.controller).uses_hinf:
            if file_hinf is not None and entry.hinf is None:
                hinf, hinf_src = file_hinf, f"{_display_path(path)} (feedback block)"
            else:
                hinf = self._hinf_for(entry)
                src_path = Path(hinf.source) if entry.hinf is None else entry.hinf
                hinf_src = _display_path(src_path) if src_path.exists() else hinf.source
        return ResolvedGains(
            gains,
            hinf,
            src.describe(),
            _display_path(path),
            sha,
            scenario,
            hinf_src,
        )


def expand_cells(spec: SweepSpec) -> list[Cell]:
    """All cells of a spec, in a fixed order: grid (controller, gust, speed), then curves."""
    cells = [
        Cell("grid", e.label, e.controller, v, a, spec.seeds)
        for e in spec.controllers
        for a in spec.gust_amplitudes
        for v in spec.mean_speeds
    ]
    for i, ps in enumerate(spec.param_sweeps):
        e = ps.entry
        for axis in ps.axes:
            for val in axis.values:
                cells.append(
                    Cell(
                        "param",
                        e.label,
                        e.controller,
                        ps.mean_speed,
                        ps.gust_amplitude,
                        ps.seeds,
                        axis.name,
                        val,
                        i,
                    )
                )
    return cells


@dataclass(frozen=True)
class _Planned:
    """A cell with its gains, its scenario and its cache key (driver side)."""

    cell: Cell
    entry: ControllerEntry
    resolved: ResolvedGains
    gains: GainSet
    scenario: Scenario
    definition: dict
    key: str
    sampling: Sampling | None = None


def _grid_entry(spec: SweepSpec, cell: Cell) -> ControllerEntry:
    if cell.kind == "param" and cell.sweep is not None:
        return spec.param_sweeps[cell.sweep].entry
    return next(e for e in spec.controllers if e.label == cell.label)


def plan_cells(spec: SweepSpec, model: ModelData) -> list[_Planned]:
    """Resolve every cell's gain set and compute its cache key."""
    resolver = _GainResolver(spec, model)
    common = {
        "cache_schema": CACHE_SCHEMA,
        "model_hash": model.hash,
        "package_version": package_version(),
        "numerics_hash": source_hash(),
        "libraries": library_versions(),
        "sim_options": asdict(SIM_OPTIONS),
    }
    retune_hash = source_hash(RETUNE_SOURCES)
    smp = spec.sampling.sampling(spec.base.dt)
    if not smp.ideal:
        common["sampling"] = asdict(smp)  # ideal sampling keeps the earlier cache keys
    out = []
    for cell in expand_cells(spec):
        entry = _grid_entry(spec, cell)
        res = resolver.resolve(entry, cell.mean_speed, cell.gust_amplitude)
        gains = res.gains
        if cell.param is not None and cell.value is not None:
            gains = gains.replace(**{cell.param: cell.value})
        sc = spec.base.with_wind(cell.mean_speed, cell.gust_amplitude)
        scen = asdict(sc)
        scen["window"] = list(sc.window)
        definition = {
            **common,
            "controller": cell.controller,
            "scenario": scen,
            "seeds": list(cell.seeds),
            "gains": gains.as_dict(),
            "hinf": res.hinf_hash,
            "retune": None
            if not entry.retune or entry.tuning_spec is None
            else {"spec_hash": entry.tuning_spec.hash, "sources": retune_hash},
        }
        out.append(_Planned(cell, entry, res, gains, sc, definition, _sha(definition), smp))
    return out
