"""The typed ``results.json`` of a sweep: :class:`SweepDocument`, its records, their codec.

Owns the results.json format (every record, written and read back byte for byte). Must not
simulate, plot or format, and must not know the in-memory results of a run
(:mod:`lct_opt.studies.sweep.results`).
"""

from __future__ import annotations

import json
import types
import typing
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

from lct_opt.io.atomic import atomic_write_text
from lct_opt.io.errors import ConfigError
from lct_opt.loop.simulator import SimOptions

SCHEMA = "lct-opt/sweep"
SCHEMA_VERSION = 1
"""Version 1 of ``results.json``: schema, schema_version, name, spec {file, hash, text}, axes
{mean_speed, gust_amplitude, seeds, units}, controllers [...], param_sweeps [...], gain_sets
{hash: {...}}, provenance {...}, cells [...] (the fields of :class:`SweepDocument`). It holds
no wall times, so the same spec gives the same file byte for byte; timings go to
``run.json``."""

_RERUN = "re-run the sweep with this version of lct-opt (`lct-opt sweep SPEC --out DIR`)"


# ------------------------------------------------------------------- the results file


class _Record:
    """A frozen dataclass whose fields are, in name and meaning, the keys of one JSON object."""

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (lists for tuples, nested records as objects)."""
        return _plain_record(self)

    @classmethod
    def from_dict(cls, obj: Any, where: str = "", path: str | Path | None = None) -> Any:
        """Check and convert a parsed JSON object; ``where`` and ``path`` name it in errors.

        Raises
        ------
        ConfigError
            A field missing, unknown or of the wrong type (names the file and the field).
        """
        return _read(cls, obj, where, path)


def _plain_record(x: Any) -> dict[str, Any]:
    return {f.name: _plain(getattr(x, f.name)) for f in fields(x)}


def _plain(x: Any) -> Any:
    if isinstance(x, _Record):
        return x.to_dict()
    if is_dataclass(x) and not isinstance(x, type):
        return _plain_record(x)
    if isinstance(x, tuple | list):
        return [_plain(v) for v in x]
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    return x


def _at(where: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{where}[{key}]"
    return f"{where}.{key}" if where else key


def _bad(path: str | Path | None, where: str, expected: str, got: Any) -> ConfigError:
    return ConfigError(path, where or "<top>", f"expected {expected}, got {got!r}", _RERUN)


_SCALARS: dict[Any, tuple[str, tuple[type, ...]]] = {
    float: ("a number", (int, float)),
    int: ("an integer", (int,)),
    bool: ("true or false", (bool,)),
    str: ("a string", (str,)),
}


def _read(tp: Any, value: Any, where: str, path: str | Path | None) -> Any:
    """``value`` (parsed JSON) as type ``tp``; numbers keep their JSON type, so bytes survive."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if isinstance(tp, type) and is_dataclass(tp):
        return _read_record(tp, value, where, path)
    if origin in (types.UnionType, typing.Union):
        return _read_union(typing.get_args(tp), value, where, path)
    if origin is tuple:
        return _read_tuple(typing.get_args(tp), value, where, path)
    if origin is dict:
        if not isinstance(value, dict):
            raise _bad(path, where, "an object", value)
        vt = typing.get_args(tp)[1]
        return {k: _read(vt, v, _at(where, k), path) for k, v in value.items()}
    what, ok = _SCALARS[tp]
    if not isinstance(value, ok) or (tp is not bool and isinstance(value, bool)):
        raise _bad(path, where, what, value)
    return value


def _read_union(args: tuple, value: Any, where: str, path: str | Path | None) -> Any:
    if value is None and type(None) in args:
        return None
    options = [a for a in args if a is not type(None)]
    for a in options[:-1]:
        try:
            return _read(a, value, where, path)
        except ConfigError:
            continue
    return _read(options[-1], value, where, path)


def _read_tuple(args: tuple, value: Any, where: str, path: str | Path | None) -> tuple:
    if not isinstance(value, list):
        raise _bad(path, where, "a list", value)
    if args[-1] is Ellipsis:
        args = (args[0],) * len(value)
    elif len(args) != len(value):
        raise _bad(path, where, f"a list of {len(args)}", value)
    return tuple(
        _read(t, v, _at(where, i), path) for i, (t, v) in enumerate(zip(args, value, strict=True))
    )


def _read_record(tp: type, value: Any, where: str, path: str | Path | None) -> Any:
    if not isinstance(value, dict):
        raise _bad(path, where, "an object", value)
    hints = typing.get_type_hints(tp)
    names = [f.name for f in fields(tp)]
    unknown = sorted(set(value) - set(names))
    if unknown:
        raise ConfigError(path, _at(where, unknown[0]), "unknown field", _RERUN)
    missing = [n for n in names if n not in value]
    if missing:
        raise ConfigError(path, _at(where, missing[0]), "missing", _RERUN)
    return tp(**{n: _read(hints[n], value[n], _at(where, n), path) for n in names})


@dataclass(frozen=True)
class SpecRecord(_Record):
    """The sweep spec: ``file`` (as outputs name it), its SHA-256 ``hash`` and its ``text``."""

    file: str
    hash: str
    text: str


@dataclass(frozen=True)
class GridAxes(_Record):
    """The wind grid.

    Attributes
    ----------
    mean_speed, gust_amplitude : tuple of float
        Increasing grid values, m/s.
    seeds : tuple of int
        Run seeds of every grid cell.
    units : dict
        Units of the axes and of the RMS (``"m/s"``, ``"arcsec"``).
    """

    mean_speed: tuple[float, ...]
    gust_amplitude: tuple[float, ...]
    seeds: tuple[int, ...]
    units: dict[str, str]


@dataclass(frozen=True)
class ControllerRecord(_Record):
    """One controller entry: ``label``, ``controller`` name, ``gains`` source, ``retune``."""

    label: str
    controller: str
    gains: str
    retune: bool


@dataclass(frozen=True)
class ParamAxisRecord(_Record):
    """One swept gain parameter: ``name``, ``unit``, its ``values`` and the gain set's ``base``
    value (all in ``unit``)."""

    name: str
    unit: str
    values: tuple[float, ...]
    base: float | None


@dataclass(frozen=True)
class ParamSweepRecord(_Record):
    """One parameter sweep: an entry at one wind (``mean_speed``, ``gust_amplitude``, m/s)
    over ``seeds``, one parameter of ``axes`` varied at a time from the gain set whose content
    hash is ``base_gain_set`` (a key of ``gain_sets``)."""

    label: str
    controller: str
    gains: str
    mean_speed: float
    gust_amplitude: float
    seeds: tuple[int, ...]
    axes: tuple[ParamAxisRecord, ...]
    base_gain_set: str


@dataclass(frozen=True)
class GainParam(_Record):
    """One gain-set parameter: its ``value`` (number, flag, text or None) and ``unit``."""

    value: float | bool | str | None
    unit: str


@dataclass(frozen=True)
class HinfRecord(_Record):
    """An H-inf feedback block: matrices' ``sha256``, state ``order`` and ``source``."""

    sha256: str
    order: int
    source: str


@dataclass(frozen=True)
class GainSetRecord(_Record):
    """A gain set used by the sweep.

    Attributes
    ----------
    source, file, file_sha256 : str
        The gain source's description, its file and the file's SHA-256.
    scenario : str or None
        The paper case whose tuned set this is (``tuned`` sources).
    params : dict of GainParam
    K_p_model : float
        The model file's K_p (used where ``params["K_p"]`` is None), V/deg.
    hinf : HinfRecord or None
    used_by : tuple of str
        ``"<label> (<kind>)"`` of the entries that use it.
    """

    source: str
    file: str
    file_sha256: str
    scenario: str | None
    params: dict[str, GainParam]
    K_p_model: float
    hinf: HinfRecord | None
    used_by: tuple[str, ...]


@dataclass(frozen=True)
class BaseScenarioRecord(_Record):
    """The base scenario every cell starts from.

    Attributes
    ----------
    name, hash : str
    dt_s, horizon_s : float
        Time step and horizon, s.
    window_s : tuple of float
        Scoring window [t0, t1], s.
    step_deg : float
        Commanded step, deg.
    gust_seed : int
    gust_scaling : str
    """

    name: str
    hash: str
    dt_s: float
    horizon_s: float
    window_s: tuple[float, float]
    step_deg: float
    gust_seed: int
    gust_scaling: str


@dataclass(frozen=True)
class Provenance(_Record):
    """Where the numbers came from.

    The model file and hash (``calibration_file`` is "" without a calibration overlay), the
    spec, the package version, ``numerics_hash`` (SHA-256 over ``numerics_files``, the sources
    that define a run's numbers), the numerical ``libraries``, the ``cache_schema``, the base
    scenario, the grid ``seeds`` and how run seeds derive from them (``seeding``), the
    simulator options of every run (:data:`lct_opt.studies.sweep.keys.SIM_OPTIONS`) and the
    pointing requirement, arcsec RMS.
    """

    model_hash: str
    model_file: str
    calibration_file: str
    spec_hash: str
    spec_file: str
    package_version: str
    numerics_hash: str
    numerics_files: tuple[str, ...]
    libraries: dict[str, str]
    cache_schema: int
    base_scenario: BaseScenarioRecord
    seeds: tuple[int, ...]
    seeding: str
    sim_options: SimOptions
    requirement_arcsec: float


@dataclass(frozen=True)
class CellRecord(_Record):
    """One cell as stored: its definition (:class:`Cell`) and scores over its seeds.

    Scores are arcsec; None where a seed diverged (per seed) or any seed did (mean, std).
    ``sat_fraction`` is the fraction of the window with the command saturated; ``retuned``
    the retuned parameters (``retune`` entries) or None.
    """

    key: str
    kind: str
    label: str
    controller: str
    mean_speed: float
    gust_amplitude: float
    param: str | None
    value: float | None
    sweep: int | None
    seeds: tuple[int, ...]
    rms_arcsec: tuple[float | None, ...]
    max_abs_arcsec: tuple[float | None, ...]
    diverged: tuple[bool, ...]
    n_diverged: int
    reason: str
    mean_rms_arcsec: float | None
    std_rms_arcsec: float | None
    sat_fraction: tuple[float, ...]
    spectral_radius: float
    gain_set: str
    retuned: dict[str, Any] | None


@dataclass(frozen=True)
class SweepDocument(_Record):
    """The content of a sweep's ``results.json`` (:data:`SCHEMA`, :data:`SCHEMA_VERSION`).

    Attributes
    ----------
    name : str
    spec : SpecRecord
    axes : GridAxes
    controllers : tuple of ControllerRecord
    param_sweeps : tuple of ParamSweepRecord
    gain_sets : dict of GainSetRecord
        By content hash.
    provenance : Provenance
    cells : tuple of CellRecord
        In :func:`lct_opt.studies.sweep.plan.expand_cells` order.
    """

    name: str
    spec: SpecRecord
    axes: GridAxes
    controllers: tuple[ControllerRecord, ...]
    param_sweeps: tuple[ParamSweepRecord, ...]
    gain_sets: dict[str, GainSetRecord]
    provenance: Provenance
    cells: tuple[CellRecord, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, **super().to_dict()}

    @classmethod
    def from_dict(cls, obj: Any, where: str = "", path: str | Path | None = None) -> SweepDocument:
        """Check the schema and version, then every field.

        Raises
        ------
        ConfigError
            Another schema or version, or a field missing, unknown or of the wrong type.
        """
        if not isinstance(obj, dict):
            raise _bad(path, where, "a JSON object", type(obj).__name__)
        for key, want, fix in (
            ("schema", SCHEMA, "pass the results.json of a sweep (or its folder)"),
            ("schema_version", SCHEMA_VERSION, _RERUN),
        ):
            if obj.get(key) != want:
                raise ConfigError(path, key, f"expected {want!r}, got {obj.get(key)!r}", fix)
        rest = {k: v for k, v in obj.items() if k not in ("schema", "schema_version")}
        return _read(cls, rest, where, path)

    def to_json(self) -> str:
        """The file's text: sorted keys, two-space indent, a trailing newline."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str, path: str | Path | None = None) -> SweepDocument:
        """Parse and check the text of a ``results.json`` (``path`` names it in errors)."""
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(path, "<syntax>", f"not valid JSON ({exc})", _RERUN) from exc
        return cls.from_dict(obj, path=path)

    def write(self, path: str | Path) -> Path:
        """Write :meth:`to_json` to ``path`` atomically."""
        return atomic_write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> SweepDocument:
        """Read a sweep's ``results.json`` (the file, or the folder holding it).

        Raises
        ------
        ConfigError
            No file, invalid JSON, another schema or version, or a malformed field.
        """
        p = Path(path)
        if p.is_dir():
            p = p / "results.json"
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError as exc:
            raise ConfigError(
                p, "<file>", "no sweep results here", "run `lct-opt sweep SPEC --out DIR` first"
            ) from exc
        return cls.from_json(text, p)
