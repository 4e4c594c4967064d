"""Wind records (CSV): the file format, reading with checks, writing, and resampling.

Owns the record file format: a time column and a free-stream wind-speed column, a torque
column, or both (what ``lct-opt wind`` writes). How a record becomes the simulator's torque
(a torque column replayed as is, a speed column through the model's admittance) is
:mod:`lct_opt.model.wind.replay`. Must not generate wind or know the plant.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.model.wind.spectrum import _readonly

# ------------------------------------------------------------------- the file format

TIME_COLUMNS = ("t", "time", "t_s", "time_s")
"""Accepted header names of the time column (s), compared case-insensitively."""

SPEED_COLUMNS = ("v", "v_w", "speed", "wind_speed", "v_mps")
"""Accepted header names of a wind-speed column (m/s), compared case-insensitively."""

TORQUE_COLUMNS = ("t_d", "td", "torque", "wind_torque", "torque_nm")
"""Accepted header names of a torque column (N m), compared case-insensitively."""

RECORD_COLUMNS = ("t_s", "v_mps", "torque")
"""The header :func:`write_wind_record` writes (``lct-opt wind``): time (s), free-stream
speed at the dish before the admittance (m/s), and the torque the simulator applies (N m)."""

GAP_FACTOR = 10.0
"""Default gap threshold: a time step above this many median steps is a gap."""

MAX_RECORD_STEP = 1.0
"""Median sample step over the simulated span above which a record is suspect, s (coarser
than a 1 Hz anemometer)."""

MS_SPAN_FACTOR = 50.0
"""A suspect record that also lasts this many times the simulated span or more is refused:
the signature of a time column in milliseconds (a 100 Hz record in ms has 10 "s" steps and
lasts 1000 times the run it was meant for)."""


@dataclass(frozen=True, eq=False)
class WindRecord:
    """A wind-speed record, a torque record, or both.

    Attributes
    ----------
    t : ndarray, (m,)
        Sample times, s, strictly increasing.
    values : ndarray, (m,)
        What drives the simulator: the torque, N m, when the file has a torque column
        (``kind == "torque"``), else the wind speed, m/s (``kind == "speed"``).
    kind : str
        ``"speed"`` or ``"torque"``: the kind of ``values``.
    path : Path or None
        The file it was read from.
    time_column, value_column : str
        Header names as written in the file.
    lines : ndarray of int, (m,)
        File line (1-based) of each sample, for error messages.
    speed : ndarray or None, (m,)
        The speed column of a file that has both (m/s); the free-stream wind the torque came
        from, kept for inspection (the simulator replays the torque).
    speed_column : str or None
        Its header name.
    """

    t: np.ndarray
    values: np.ndarray
    kind: str
    path: Path | None = None
    time_column: str = "t"
    value_column: str = "v"
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    speed: np.ndarray | None = None
    speed_column: str | None = None

    def __post_init__(self) -> None:
        t = _readonly(self.t)
        vals = _readonly(self.values)
        if self.kind not in ("speed", "torque"):
            raise ValueError("kind must be 'speed' or 'torque'")
        if t.ndim != 1 or t.shape != vals.shape or t.size < 2:
            raise ConfigError(
                self.path,
                self.time_column,
                "need at least two samples of time and value of equal length",
                "supply a longer record",
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(vals))):
            raise ConfigError(
                self.path, self.value_column, "non-finite samples", "remove NaN and inf values"
            )
        if np.any(np.diff(t) <= 0):
            raise ConfigError(
                self.path,
                self.time_column,
                "time is not strictly increasing",
                "sort the record by time and remove duplicate samples",
            )
        if self.speed is not None:
            sp = _readonly(self.speed)
            if self.kind != "torque" or sp.shape != t.shape or not np.all(np.isfinite(sp)):
                raise ValueError("speed goes with a torque record, finite, one per sample")
            object.__setattr__(self, "speed", sp)
        lines = np.asarray(self.lines, dtype=int)
        if lines.shape != t.shape:
            lines = np.arange(t.size) + 2  # header on line 1
        lines.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "values", vals)
        object.__setattr__(self, "lines", lines)

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]``, s."""
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class _Columns:
    """Where the time, speed and torque columns sit in a record's header, and their names."""

    i_t: int
    i_v: int
    i_q: int
    names: tuple[str, ...]

    @property
    def width(self) -> int:
        return len(self.names)

    @property
    def kind(self) -> str:
        return "torque" if self.i_q >= 0 else "speed"

    @property
    def value(self) -> int:
        """The column that drives the simulator: the torque when there is one."""
        return self.i_q if self.i_q >= 0 else self.i_v


_ROLES = (("time", TIME_COLUMNS), ("speed", SPEED_COLUMNS), ("torque", TORQUE_COLUMNS))
_ACCEPTED = "; ".join(f"{role}: {', '.join(names)}" for role, names in _ROLES)


def _role(path: Path, name: str, i: int, line: int) -> str:
    """The role of one header name, or a ConfigError naming it and the accepted names."""
    key = name.lower()
    for role, names in _ROLES:
        if key in names:
            return role
    raise ConfigError(
        path,
        name or f"<column {i + 1}>",
        f"unknown column {name!r} in the header (line {line})",
        f"name the columns ({_ACCEPTED}), case-insensitive: a time column and a speed "
        "column, a torque column, or both",
    )


def _classify_header(path: Path, header: list[str], line: int) -> _Columns:
    """The columns of a header row: one time column, and a speed or a torque column or both."""
    names = tuple(h.strip() for h in header)
    found = {"time": -1, "speed": -1, "torque": -1}
    for i, name in enumerate(names):
        role = _role(path, name, i, line)
        if found[role] >= 0:
            raise ConfigError(
                path,
                name,
                f"a second {role} column after {names[found[role]]!r} (line {line})",
                f"keep one {role} column",
            )
        found[role] = i
    if found["time"] < 0:
        raise ConfigError(
            path,
            "t",
            f"no time column in the header (line {line})",
            f"add a time column named one of {', '.join(TIME_COLUMNS)} (s)",
        )
    if found["speed"] < 0 and found["torque"] < 0:
        raise ConfigError(
            path,
            "v",
            f"no wind-speed or torque column (line {line})",
            f"add a column named one of {', '.join(SPEED_COLUMNS)} (m/s) or "
            f"{', '.join(TORQUE_COLUMNS)} (N m)",
        )
    return _Columns(found["time"], found["speed"], found["torque"], names)


def _data_rows(p: Path) -> list[tuple[int, list[str]]]:
    """(1-based line, fields) of every row that is neither blank nor a ``#`` comment."""
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError as exc:
        raise ConfigError(p, "<file>", "file not found", "check the path") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(p, "<file>", "not a UTF-8 text file", "save it as UTF-8 CSV") from exc
    except OSError as exc:
        raise ConfigError(
            p, "<file>", f"cannot be read ({exc.strerror})", "check the path"
        ) from exc
    try:
        rows = [(i + 1, row) for i, row in enumerate(csv.reader(text.splitlines()))]
    except csv.Error as exc:
        raise ConfigError(p, "<file>", f"not a CSV file ({exc})", "save it as plain CSV") from exc
    return [
        (ln, r)
        for ln, r in rows
        if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")
    ]


def _number(p: Path, name: str, cell: str, ln: int) -> float:
    """A finite float from one CSV cell of column ``name`` on line ``ln``."""
    cell = cell.strip()
    try:
        val = float(cell)
    except ValueError:
        raise ConfigError(
            p,
            name,
            f"line {ln}: {cell!r} is not a number",
            "write plain decimal numbers, without units",
        ) from None
    if not math.isfinite(val):
        raise ConfigError(
            p, name, f"line {ln}: {cell!r} is not finite", "remove or replace the sample"
        )
    return val


def _samples(
    p: Path, cols: _Columns, rows: list[tuple[int, list[str]]]
) -> tuple[dict[int, list[float]], list[int]]:
    """(values by column index, file lines) of the data rows, each cell checked."""
    used = [i for i in (cols.i_t, cols.i_v, cols.i_q) if i >= 0]
    vals: dict[int, list[float]] = {i: [] for i in used}
    lines: list[int] = []
    for ln, row in rows:
        if len(row) != cols.width:
            raise ConfigError(
                p,
                cols.names[cols.value],
                f"line {ln} has {len(row)} fields, the header {cols.width}",
                f"write exactly {cols.width} fields per row, as the header names",
            )
        for i in used:
            vals[i].append(_number(p, cols.names[i], row[i], ln))
        lines.append(ln)
    return vals, lines


def _check_increasing(p: Path, t_name: str, t: np.ndarray, lines: list[int]) -> None:
    """Raise at the first time step that is not positive, naming both lines."""
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0])
        raise ConfigError(
            p,
            t_name,
            f"time does not increase at line {lines[k + 1]} "
            f"(t = {t[k + 1]:g} s after t = {t[k]:g} s on line {lines[k]})",
            "sort the record by time and remove duplicate samples",
        )


def _gap_limit(p: Path, steps: np.ndarray, max_gap: float | None) -> tuple[float, str]:
    """The largest accepted time step, s, and where it comes from (for the message)."""
    median = float(np.median(steps))
    if max_gap is None:
        return GAP_FACTOR * median, f"{GAP_FACTOR:g} x the median step {median:g} s"
    if not (math.isfinite(max_gap) and max_gap > 0):
        raise ConfigError(
            p, "max_gap", f"must be > 0 s, got {max_gap!r}", "give a positive max_gap"
        )
    return float(max_gap), "the max_gap option"


def _check_gaps(
    p: Path, t_name: str, t: np.ndarray, lines: list[int], max_gap: float | None
) -> None:
    """Raise at the first time step above the gap limit, naming its times and lines."""
    steps = np.diff(t)
    limit, why = _gap_limit(p, steps, max_gap)
    gaps = np.flatnonzero(steps > limit)
    if gaps.size:
        k = int(gaps[0])
        raise ConfigError(
            p,
            t_name,
            f"gap of {steps[k]:g} s between t = {t[k]:g} s "
            f"(line {lines[k]}) and t = {t[k + 1]:g} s (line {lines[k + 1]}), "
            f"more than {limit:g} s ({why})",
            "fill the gap with measured samples or cut the record before it; "
            "pass a larger max_gap only if linear interpolation across it is "
            "acceptable",
        )


def load_wind_record(path: str | Path, max_gap: float | None = None) -> WindRecord:
    """Read a wind record from a CSV file.

    Format: comma-separated, one header row then one sample per row. Blank lines and lines
    starting with ``#`` are ignored. The header names a time column (s), one of
    :data:`TIME_COLUMNS`, and a wind-speed column (m/s), one of :data:`SPEED_COLUMNS`, or a
    torque column (N m), one of :data:`TORQUE_COLUMNS`, or both, in any order. Names are
    compared case-insensitively after stripping spaces, so ``t,v``, ``time,wind_speed``,
    ``t,T_d``, ``Time, Torque`` and ``t_s,v_mps,torque`` (what ``lct-opt wind`` writes) are all
    accepted; units in the header (``time [s]``) are not. Times are used as written (not
    shifted to start at 0). With a torque column the torque is what the simulator applies; a
    speed-only record goes through the model's admittance (the module docstring).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    max_gap : float, optional
        Largest accepted time step, s. By default ``GAP_FACTOR`` (10) times the median step.

    Returns
    -------
    WindRecord

    Raises
    ------
    ConfigError
        Naming the file and the column for: a missing file, a missing, unknown or duplicate
        column, a row with the wrong number of fields, a non-numeric or non-finite value (with
        its line), time not strictly increasing (with the line), fewer than two samples, or a
        gap larger than ``max_gap`` (with its times and lines).
    """
    p = Path(path)
    rows = _data_rows(p)
    if not rows:
        raise ConfigError(
            p,
            "<header>",
            "the file has no header and no data",
            "write a header such as 't,v' followed by samples",
        )
    head_line, header = rows[0]
    cols = _classify_header(p, header, head_line)
    vals, lines = _samples(p, cols, rows[1:])
    t_name = cols.names[cols.i_t]
    if len(lines) < 2:
        raise ConfigError(
            p,
            t_name,
            f"only {len(lines)} sample(s)",
            "supply a record with at least two samples",
        )
    t = np.asarray(vals[cols.i_t])
    _check_increasing(p, t_name, t, lines)
    _check_gaps(p, t_name, t, lines, max_gap)
    both = cols.i_q >= 0 and cols.i_v >= 0
    return WindRecord(
        t=t,
        values=np.asarray(vals[cols.value]),
        kind=cols.kind,
        path=p,
        time_column=t_name,
        value_column=cols.names[cols.value],
        lines=np.asarray(lines),
        speed=np.asarray(vals[cols.i_v]) if both else None,
        speed_column=cols.names[cols.i_v] if both else None,
    )


def write_wind_record(
    path: str | Path,
    t: np.ndarray,
    v: np.ndarray,
    torque: np.ndarray,
    comments: Sequence[str] = (),
) -> Path:
    """Write a record of :data:`RECORD_COLUMNS` that :func:`load_wind_record` reads back exactly.

    Every number is written as the shortest decimal that reads back to the same float, so a
    replayed torque is the written one to the last bit.

    Parameters
    ----------
    path : str or Path
        The CSV file (written atomically).
    t : ndarray, (m,)
        Time, s.
    v : ndarray, (m,)
        Free-stream wind speed at the dish, m/s.
    torque : ndarray, (m,)
        Torque the simulator applies, N m.
    comments : sequence of str
        Lines written first, each after ``# ``.
    """
    from lct_opt.io.atomic import atomic_write_text

    cols = [np.asarray(a, dtype=float).ravel() for a in (t, v, torque)]
    if not (cols[0].size == cols[1].size == cols[2].size):
        raise ValueError("t, v and torque need one sample each per row")
    head = "".join(f"# {c}\n" for c in comments) + ",".join(RECORD_COLUMNS) + "\n"
    body = "".join(
        f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(*(x.tolist() for x in cols), strict=True)
    )
    return atomic_write_text(path, head + body)


# ----------------------------------------------------------- replay on the simulation grid


def resample_record(record: WindRecord, t_grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of a record onto a simulation grid; never pads.

    A grid time equal to a record time gets that sample exactly (no rounding), so a record
    written on the simulation grid is replayed to the last bit.

    Parameters
    ----------
    record : WindRecord
    t_grid : ndarray, (n,)
        Grid times, s, increasing (e.g. ``t_k = k dt``, k = 0..n_steps-1).

    Returns
    -------
    ndarray, (n,)
        The record's values on the grid, in the record's unit (m/s or N m).

    Raises
    ------
    ConfigError
        If the record does not cover ``[t_grid[0], t_grid[-1]]``; it names the file, the time
        column, the record's span and the span needed.
    """
    return resample_values(record, t_grid, record.values)


def resample_values(record: WindRecord, t_grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    """:func:`resample_record` of another column of the record (``values``, one per sample)."""
    tg = np.asarray(t_grid, dtype=float)
    if tg.ndim != 1 or tg.size == 0 or np.any(np.diff(tg) <= 0):
        raise ValueError("t_grid must be a non-empty, strictly increasing 1-D array (s)")
    r0, r1 = float(record.t[0]), float(record.t[-1])
    g0, g1 = float(tg[0]), float(tg[-1])
    tol = 1e-9 * max(1.0, abs(g0), abs(g1))
    if r0 > g0 + tol or r1 < g1 - tol:
        raise ConfigError(
            record.path,
            record.time_column,
            f"the record spans t = {r0:g}..{r1:g} s ({r1 - r0:g} s long) but the simulation "
            f"grid needs t = {g0:g}..{g1:g} s ({g1 - g0:g} s)",
            f"supply a record covering at least {g0:g}..{g1:g} s (a record is never padded), "
            "or shorten the simulation horizon",
        )
    _check_resolution(record, g0, g1)
    out = np.interp(np.clip(tg, r0, r1), record.t, values)
    k = np.searchsorted(record.t, tg)
    hit = (k < record.t.size) & (record.t[np.minimum(k, record.t.size - 1)] == tg)
    out[hit] = values[k[hit]]  # exact samples, whatever interp's rounding
    return out


def _check_resolution(record: WindRecord, g0: float, g1: float) -> None:
    """Refuse a record whose samples over the grid span [g0, g1] (s) are coarser than
    :data:`MAX_RECORD_STEP` while it lasts :data:`MS_SPAN_FACTOR` times that span or more
    (time in milliseconds), naming the file, the time column and the fix."""
    inside = (record.t >= g0) & (record.t <= g1)
    lo = max(int(np.argmax(inside)) - 1, 0) if inside.any() else 0
    hi = min(int(len(inside) - np.argmax(inside[::-1])), len(inside) - 1) if inside.any() else 1
    span = record.t[lo : hi + 1]
    step = float(np.median(np.diff(span))) if span.size >= 2 else float(record.t[1] - record.t[0])
    if step > MAX_RECORD_STEP and record.duration >= MS_SPAN_FACTOR * (g1 - g0):
        raise ConfigError(
            record.path,
            record.time_column,
            f"the samples are {step:g} s apart over the simulated {g1 - g0:g} s ({span.size} "
            f"sample(s) cover the run) and the record lasts {record.duration:g} s: the time "
            "looks like milliseconds",
            "give the time column in seconds (divide milliseconds by 1000), or supply a "
            "record sampled at 1 Hz or faster",
        )
