"""Sweep specs (TOML): the wind grid, seeds, controllers with their gain sources, gain axes.

Owns the typed spec and its validating loader, one reader per table; the value readers
(number grids, seeds, files) live in :mod:`lct_opt.studies.sweep.fields`. Must not simulate,
read the contents of gain-set files (:mod:`lct_opt.studies.sweep` resolves the sources at each
grid point) or write anything.

A spec reads::

    [sweep]
    name = "default"            # optional; the file stem by default
    base_scenario = "v15-a6"    # dt, horizon, window, step and gust base seed come from here
    seeds = 4                   # run seeds 0..3, or a list such as [0, 1, 2, 3]
    # model = "model.toml"      # optional; the shipped model by default
    # hinf = "hinf.json"        # optional saved H-inf controller for the hinf* entries

    [grid]
    mean_speed = { start = 5.0, stop = 25.0, num = 21 }    # m/s, or a list
    gust_amplitude = [1.0, 2.0, 4.0, 6.0]                  # m/s, or a table as above

    [[controllers]]
    controller = "hinf+lqrdob"
    gains = "tuned"             # "default", "tuned", "robust" or a .toml/.json file

    [[param_sweeps]]
    controller = "hinf+lqrdob"
    mean_speed = 15.0           # m/s; the base scenario's by default
    gust_amplitude = 6.0        # m/s
    [param_sweeps.axes]
    delta_h = [0.02, 0.05, 0.1, 0.2]   # deg; each axis swept alone around the gain set

Relative paths are relative to the folder of the spec file.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.controllers.gains import GainSet
from lct_opt.controllers.parameters import NUMERIC, UNITS
from lct_opt.io import resources
from lct_opt.io.errors import ConfigError
from lct_opt.io.safetext import check_name
from lct_opt.io.toml import Fields, file_sha256, load_toml
from lct_opt.model.scenario import Scenario, load_scenario
from lct_opt.studies.sweep.fields import (
    existing_file,
    mark_used,
    raw_value,
    seed_list,
    spec_path,
    value_list,
)
from lct_opt.tuning.spec import SamplingSpec, TuningSpec, load_tuning_spec, read_sampling

DEFAULT_BASE_SCENARIO = "v15-a6"
"""Scenario whose simulation settings (dt, horizon, window, step, gust seed) a sweep uses."""

GAIN_SOURCES = ("default", "tuned", "robust")
"""Named gain sources; any other value of ``gains`` is a file path (.toml or .json)."""

PARAM_AXES = NUMERIC
"""Gain-set parameters a parameter sweep may vary (the numeric fields of GainSet)."""

MAX_CELLS = 200_000
"""Refuse specs with more cells than this (a typo such as num = 10000 in both axes)."""
LABEL_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9 ._+(),-]{0,63}")
"""A controller entry's label: it is shown in the report's tables and figures, so it is one
line of plain characters with no markup."""


@dataclass(frozen=True)
class GainSource:
    """Where the gains of one controller entry come from.

    Attributes
    ----------
    kind : str
        ``"default"`` (``tuning/default_gains.toml``), ``"tuned"`` (``<dir>/<scenario>.json``
        for the paper scenario nearest each grid point), ``"robust"`` (``<dir>/robust.json``)
        or ``"file"`` (a .toml gain set or a .json tuned gain set).
    path : Path or None
        The file for ``"file"``; the folder for ``"tuned"`` and ``"robust"``
        (``gains_dir`` of the entry); None for ``"default"``.
    force : bool
        Accept a JSON gain set tuned on another model.
    """

    kind: str
    path: Path | None = None
    force: bool = False

    def __post_init__(self) -> None:
        if self.kind not in (*GAIN_SOURCES, "file"):
            raise ValueError(f"gain source kind must be one of {GAIN_SOURCES} or 'file'")
        if self.kind == "file" and self.path is None:
            raise ValueError("a 'file' gain source needs a path")

    def describe(self) -> str:
        """Short text for tables, e.g. ``"tuned (results/gains)"``."""
        if self.kind == "default":
            return "default"
        return f"{self.kind} ({_display_path(self.path)})"


@dataclass(frozen=True)
class ControllerEntry:
    """One controller of a sweep, with its gain source.

    Attributes
    ----------
    label : str
        Unique name in tables and figures (the controller name unless given).
    controller : str
        One of ``p``, ``hinf``, ``p+lqrdob``, ``hinf+lqrdob``.
    gains : GainSource
    hinf : Path or None
        Saved H-inf controller (JSON) for ``hinf*`` controllers; None: the gain set's own
        feedback block, else ``results/hinf_riccati.json``, else a fresh synthesis.
    retune : bool
        Retune the gains at every grid point (lct_opt.tuning.run.run_job) before scoring; slow.
    tuning_spec : TuningSpec or None
        The tuning problem used when ``retune`` (its controller is replaced by this one's).
    field : str
        Dotted name of the entry in the spec file, for error messages.
    """

    label: str
    controller: str
    gains: GainSource
    hinf: Path | None = None
    retune: bool = False
    tuning_spec: TuningSpec | None = None
    field: str = ""

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLER_NAMES:
            raise ValueError(f"controller must be one of {CONTROLLER_NAMES}")
        if self.retune and self.tuning_spec is None:
            raise ValueError("retune needs a tuning spec")


@dataclass(frozen=True)
class ParamAxis:
    """One gain parameter swept alone, all others held at the entry's gain set.

    Attributes
    ----------
    name : str
        A :data:`PARAM_AXES` name.
    values : tuple of float
        Values, in the parameter's unit (:data:`lct_opt.controllers.parameters.UNITS`), increasing.
    """

    name: str
    values: tuple[float, ...]

    @property
    def unit(self) -> str:
        return UNITS.get(self.name, "")


@dataclass(frozen=True)
class ParamSweep:
    """Parameter-sweep curves of one controller at one fixed wind.

    Attributes
    ----------
    entry : ControllerEntry
        The controller and the gain set around which each axis is swept.
    mean_speed : float
        Mean wind speed, m/s.
    gust_amplitude : float
        Gust amplitude (seed Eq. 35), m/s.
    seeds : tuple of int
        Run seeds of every point of the curves.
    axes : tuple of ParamAxis
    """

    entry: ControllerEntry
    mean_speed: float
    gust_amplitude: float
    seeds: tuple[int, ...]
    axes: tuple[ParamAxis, ...]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec.

    Attributes
    ----------
    name : str
    base : Scenario
        Source of dt (s), horizon (s), scoring window (s), step (deg), the gust base seed
        and the gust scaling; its wind is replaced at each grid point.
    mean_speeds : tuple of float
        Grid of mean wind speeds, m/s, increasing (empty when there is no [grid]).
    gust_amplitudes : tuple of float
        Grid of gust amplitudes, m/s, increasing.
    seeds : tuple of int
        Run seeds of every grid point.
    controllers : tuple of ControllerEntry
        Controllers on the grid.
    param_sweeps : tuple of ParamSweep
    model_file : Path or None
        Model data file; None: the shipped model (with its calibration overlay).
    sampling : SamplingSpec
        Controller rate and sensors for every cell (``[sampling]``; ideal by default).
    path : Path or None
        The spec file.
    hash : str
        SHA-256 of the spec file's bytes ("" for an in-memory spec).
    text : str
        The spec file's text, kept for provenance.
    """

    name: str
    base: Scenario
    mean_speeds: tuple[float, ...]
    gust_amplitudes: tuple[float, ...]
    seeds: tuple[int, ...]
    controllers: tuple[ControllerEntry, ...]
    param_sweeps: tuple[ParamSweep, ...] = ()
    model_file: Path | None = None
    sampling: SamplingSpec = SamplingSpec()
    path: Path | None = None
    hash: str = ""
    text: str = ""

    @property
    def n_grid_cells(self) -> int:
        return len(self.mean_speeds) * len(self.gust_amplitudes) * len(self.controllers)

    @property
    def n_param_cells(self) -> int:
        return sum(len(a.values) for ps in self.param_sweeps for a in ps.axes)

    @property
    def n_runs(self) -> int:
        """Closed-loop runs of the whole sweep (cells times their seeds)."""
        grid = self.n_grid_cells * len(self.seeds)
        return grid + sum(
            len(ps.seeds) * len(a.values) for ps in self.param_sweeps for a in ps.axes
        )


# ----------------------------------------------------------------------------- loader


def _display_path(p: Path | None) -> str:
    """A path as outputs name it (never absolute; see :func:`lct_opt.io.resources.display_path`)."""
    return resources.display_path(p) or ""


def _named_source(tab: Fields, base_dir: Path, gains: str, force: bool) -> GainSource:
    """A named gain source; ``tuned`` and ``robust`` read the folder ``gains_dir``."""
    folder = None
    if "gains_dir" in tab.data:
        if gains == "default":
            raise tab.error("gains_dir", 'only used with gains = "tuned" or "robust"', "remove it")
        folder = spec_path(base_dir, tab.string("gains_dir"))
        if not folder.is_dir():
            raise tab.error("gains_dir", f"no folder {folder}", "check the path")
    else:
        mark_used(tab, "gains_dir")
    if gains != "default" and folder is None:
        raise tab.error(
            "gains_dir",
            f'missing: gains = "{gains}" reads the gain sets of a folder',
            "add gains_dir = the folder `lct-opt tune --all --out DIR` wrote (relative to "
            "the spec)",
        )
    return GainSource(gains, folder, force)


def _file_source(tab: Fields, base_dir: Path, gains: str, force: bool) -> GainSource:
    """A gain-set file (.toml or .json), relative to the spec."""
    if "gains_dir" in tab.data:
        raise tab.error("gains_dir", 'only used with gains = "tuned" or "robust"', "remove it")
    p = spec_path(base_dir, gains)
    if p.suffix not in (".toml", ".json"):
        raise tab.error(
            "gains",
            f"{gains!r} is neither a gain source ({', '.join(GAIN_SOURCES)}) nor a .toml "
            "or .json file",
            "use one of the names or give a gain-set file",
        )
    if not p.is_file():
        raise tab.error("gains", f"file not found: {p}", "check the path (relative to the spec)")
    return GainSource("file", p, force)


def _entry(tab: Fields, base_dir: Path, hinf_default: Path | None) -> ControllerEntry:
    """One controller entry (in [[controllers]] or [[param_sweeps]])."""
    name = tab.string("controller", choices=CONTROLLER_NAMES)
    label = tab.string("label", default="")
    if label and not LABEL_RE.fullmatch(label):
        raise tab.error(
            "label",
            f"{label!r} is not a plain label",
            "use 1 to 64 letters, digits, spaces and . _ + - ( ) , on one line",
        )
    gains = tab.string("gains", default="default")
    force = tab.boolean("force", False)
    read_source = _named_source if gains in GAIN_SOURCES else _file_source
    source = read_source(tab, base_dir, gains, force)
    hinf = existing_file(tab, "hinf", base_dir, (".json",)) or hinf_default
    retune = tab.boolean("retune", False)
    tspec = None
    spec_file = existing_file(tab, "tuning_spec", base_dir, (".toml",))
    if retune:
        tspec = load_tuning_spec(spec_file)
    elif spec_file is not None:
        raise tab.error("tuning_spec", "only used with retune = true", "remove it or add retune")
    tab.reject_unknown()
    return ControllerEntry(label or name, name, source, hinf, retune, tspec, field=tab.prefix)


def _entries(root: Fields, base_dir: Path, hinf_default: Path | None) -> list[ControllerEntry]:
    raw = raw_value(root, "controllers")
    if raw is None:
        return []
    if not isinstance(raw, list) or not raw:
        raise root.error(
            "controllers",
            f"expected a list of names or [[controllers]] tables, got {raw!r}",
            'write controllers = ["p", "hinf+lqrdob"] or [[controllers]] tables',
        )
    out = []
    for i, item in enumerate(raw):
        where = f"controllers[{i}]"
        if isinstance(item, str):
            if item not in CONTROLLER_NAMES:
                raise ConfigError(
                    root.path,
                    where,
                    f"unknown controller {item!r}",
                    f"use one of {', '.join(CONTROLLER_NAMES)}",
                )
            out.append(
                ControllerEntry(item, item, GainSource("default"), hinf_default, field=where)
            )
        elif isinstance(item, Mapping):
            out.append(_entry(Fields(item, root.path, where), base_dir, hinf_default))
        else:
            raise ConfigError(
                root.path,
                where,
                f"expected a name or a table, got {item!r}",
                'write "p" or a [[controllers]] table',
            )
    _unique_labels(root.path, out, "controllers")
    return out


def _unique_labels(path: Path | None, entries: list[ControllerEntry], where: str) -> None:
    seen: dict[str, int] = {}
    for i, e in enumerate(entries):
        if e.label in seen:
            raise ConfigError(
                path,
                f"{where}[{i}].label",
                f"label {e.label!r} already used by {where}[{seen[e.label]}]",
                'give each entry a distinct label = "..."',
            )
        seen[e.label] = i


def _param_sweep(
    tab: Fields, base_dir: Path, base: Scenario, seeds: tuple[int, ...], hinf: Path | None
) -> ParamSweep:
    axes_tab = tab.table("axes")
    vbar = tab.number("mean_speed", base.mean_speed, positive=True, unit="m/s")
    amp = tab.number("gust_amplitude", base.gust_amplitude, nonneg=True, unit="m/s")
    ps_seeds = seed_list(tab, "seeds", seeds)
    entry = _entry_without(tab, ("axes", "mean_speed", "gust_amplitude", "seeds"), base_dir, hinf)
    axes = []
    for name in axes_tab.data:
        if name not in PARAM_AXES:
            raise axes_tab.error(
                name, "unknown gain parameter", f"use one of {', '.join(PARAM_AXES)}"
            )
        unit = UNITS.get(name, "")
        vals = value_list(axes_tab, name, unit, positive=False, nonneg=False)
        for i, v in enumerate(vals):
            try:
                GainSet().replace(**{name: v})
            except ValueError as exc:
                raise axes_tab.error(f"{name}[{i}]", str(exc), "give a valid value") from exc
        axes.append(ParamAxis(name, vals))
    axes_tab.reject_unknown()
    if not axes:
        raise axes_tab.error("<table>", "no axes", "add e.g. delta_h = [0.05, 0.1, 0.2] (deg)")
    return ParamSweep(entry, vbar, amp, ps_seeds, tuple(axes))


def _entry_without(
    tab: Fields, handled: tuple[str, ...], base_dir: Path, hinf: Path | None
) -> ControllerEntry:
    """Parse the controller fields of a [[param_sweeps]] table (the others already read)."""
    rest = {k: v for k, v in tab.data.items() if k not in handled}
    sub = Fields(rest, tab.path, tab.prefix)
    entry = _entry(sub, base_dir, hinf)
    for k in rest:
        mark_used(tab, k)
    return entry


@dataclass(frozen=True)
class _Head:
    """The ``[sweep]`` table (see :class:`SweepSpec`)."""

    name: str
    base: Scenario
    seeds: tuple[int, ...]
    model_file: Path | None
    hinf: Path | None


def _base_scenario(head: Fields, base_dir: Path) -> Scenario:
    """``base_scenario``: a shipped name or a scenario file relative to the spec."""
    base_ref = head.string("base_scenario", default=DEFAULT_BASE_SCENARIO)
    base_path = spec_path(base_dir, base_ref) if Path(base_ref).suffix else None
    try:
        return load_scenario(base_path if base_path is not None else base_ref)
    except ConfigError as exc:
        if exc.path is not None and exc.path.exists():
            raise  # the scenario file itself is malformed: its own error names it
        raise head.error("base_scenario", exc.problem, exc.fix) from exc


def _read_head(root: Fields, p: Path) -> _Head:
    """``[sweep]``: name, base scenario, seeds and the optional model and H-inf files."""
    head = root.table("sweep")
    name = check_name(head.string("name", default=p.stem), p, "sweep.name")
    base = _base_scenario(head, p.parent)
    seeds = seed_list(head, "seeds", None)
    model_file = existing_file(head, "model", p.parent, (".toml",))
    hinf = existing_file(head, "hinf", p.parent, (".json",))
    head.string("description", default="")
    head.reject_unknown()
    return _Head(name, base, seeds, model_file, hinf)


def _read_grid(root: Fields) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``[grid]``: mean speeds and gust amplitudes, m/s (both empty without the table)."""
    grid_present = "grid" in root.data
    grid = root.table("grid", required=False)
    vbars = value_list(grid, "mean_speed", "m/s", positive=True, required=grid_present)
    amps = value_list(grid, "gust_amplitude", "m/s", positive=False, required=grid_present)
    grid.reject_unknown()
    return vbars, amps


def _read_grid_controllers(
    root: Fields, base_dir: Path, hinf: Path | None
) -> list[ControllerEntry]:
    """The grid's controllers; a [grid] needs controllers and controllers need a [grid]."""
    grid_present = "grid" in root.data
    entries = _entries(root, base_dir, hinf)
    if grid_present and not entries:
        raise root.error(
            "controllers", "missing", 'add controllers = ["p", "hinf+lqrdob"] for the [grid]'
        )
    if entries and not grid_present:
        raise root.error("grid", "missing table", "add a [grid] with mean_speed and gust_amplitude")
    return entries


def _read_param_sweeps(root: Fields, p: Path, head: _Head) -> list[ParamSweep]:
    """Every ``[[param_sweeps]]`` table, labels unique."""
    sweeps_raw = raw_value(root, "param_sweeps")
    if sweeps_raw is None:
        return []
    if not isinstance(sweeps_raw, list) or not all(isinstance(s, Mapping) for s in sweeps_raw):
        raise root.error(
            "param_sweeps",
            f"expected [[param_sweeps]] tables, got {sweeps_raw!r}",
            "write one [[param_sweeps]] table per controller and wind",
        )
    sweeps = [
        _param_sweep(
            Fields(raw, p, f"param_sweeps[{i}]"), p.parent, head.base, head.seeds, head.hinf
        )
        for i, raw in enumerate(sweeps_raw)
    ]
    _unique_labels(p, [s.entry for s in sweeps], "param_sweeps")
    return sweeps


def load_sweep_spec(ref: str | Path) -> SweepSpec:
    """Load and validate a sweep spec.

    Parameters
    ----------
    ref : str or Path
        A TOML file, or the name of a shipped spec (``"envelope"``).

    Returns
    -------
    SweepSpec

    Raises
    ------
    ConfigError
        Naming the file, the field and the fix, for any malformed or unknown entry.
    """
    p = resources.resolve(ref, "sweep", "sweep spec")
    p = p.resolve() if p.exists() else p
    root = Fields(load_toml(p), p)
    head = _read_head(root, p)
    vbars, amps = _read_grid(root)
    entries = _read_grid_controllers(root, p.parent, head.hinf)
    sweeps = _read_param_sweeps(root, p, head)
    sampling = read_sampling(root, head.base.dt)
    root.reject_unknown()
    if not entries and not sweeps:
        raise root.error(
            "<file>", "nothing to sweep", "add a [grid] with controllers, or [[param_sweeps]]"
        )
    spec = SweepSpec(
        name=head.name,
        base=head.base,
        mean_speeds=vbars,
        gust_amplitudes=amps,
        seeds=head.seeds,
        controllers=tuple(entries),
        param_sweeps=tuple(sweeps),
        model_file=head.model_file,
        sampling=sampling,
        path=p,
        hash=file_sha256(p),
        text=p.read_text(encoding="utf-8"),
    )
    n = spec.n_grid_cells + spec.n_param_cells
    if n > MAX_CELLS:
        raise root.error(
            "grid", f"{n} cells is more than {MAX_CELLS}", "coarsen the grid or split the sweep"
        )
    return spec
