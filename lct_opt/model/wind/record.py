"""Measured wind or torque records (CSV): loading with checks, resampling, torque.

Owns the record file format. Must not generate wind or know the plant.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.model.wind.spectrum import _readonly
from lct_opt.model.wind.torque import wind_torque

# ------------------------------------------------------------------- measured records

TIME_COLUMNS = ("t", "time", "t_s", "time_s")
"""Accepted header names of the time column (s), compared case-insensitively."""

SPEED_COLUMNS = ("v", "v_w", "speed", "wind_speed")
"""Accepted header names of a wind-speed column (m/s), compared case-insensitively."""

TORQUE_COLUMNS = ("t_d", "td", "torque", "wind_torque")
"""Accepted header names of a torque column (N m), compared case-insensitively."""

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
    """A measured wind-speed or torque record.

    Attributes
    ----------
    t : ndarray, (m,)
        Sample times, s, strictly increasing.
    values : ndarray, (m,)
        Wind speed, m/s (``kind == "speed"``), or torque, N m (``kind == "torque"``).
    kind : str
        ``"speed"`` or ``"torque"``.
    path : Path or None
        The file it was read from.
    time_column, value_column : str
        Header names as written in the file.
    lines : ndarray of int, (m,)
        File line (1-based) of each sample, for error messages.
    """

    t: np.ndarray
    values: np.ndarray
    kind: str
    path: Path | None = None
    time_column: str = "t"
    value_column: str = "v"
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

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


def _classify_header(path: Path, header: list[str], line: int) -> tuple[int, int, str]:
    """(time column index, value column index, kind) from a header row."""
    names = [h.strip() for h in header]
    accepted = (
        f"time: {', '.join(TIME_COLUMNS)}; speed: {', '.join(SPEED_COLUMNS)}; "
        f"torque: {', '.join(TORQUE_COLUMNS)}"
    )
    i_t = i_v = -1
    kind = ""
    for i, name in enumerate(names):
        key = name.lower()
        if key in TIME_COLUMNS:
            role = "time"
        elif key in SPEED_COLUMNS:
            role = "speed"
        elif key in TORQUE_COLUMNS:
            role = "torque"
        else:
            raise ConfigError(
                path,
                name or f"<column {i + 1}>",
                f"unknown column {name!r} in the header (line {line})",
                f"use exactly two columns, named ({accepted}), case-insensitive",
            )
        if role == "time":
            if i_t >= 0:
                raise ConfigError(
                    path, name, f"a second time column (line {line})", "keep one time column"
                )
            i_t = i
        else:
            if i_v >= 0:
                raise ConfigError(
                    path,
                    name,
                    f"a second value column after {names[i_v]!r} (line {line})",
                    "keep one column: either wind speed or torque",
                )
            i_v, kind = i, role
    if i_t < 0:
        raise ConfigError(
            path,
            "t",
            f"no time column in the header (line {line})",
            f"add a time column named one of {', '.join(TIME_COLUMNS)} (s)",
        )
    if i_v < 0:
        raise ConfigError(
            path,
            "v",
            f"no wind-speed or torque column (line {line})",
            f"add a column named one of {', '.join(SPEED_COLUMNS)} (m/s) or "
            f"{', '.join(TORQUE_COLUMNS)} (N m)",
        )
    return i_t, i_v, kind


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


@dataclass(frozen=True)
class _Columns:
    """Where the time and value columns sit in a record's header, and their names."""

    i_t: int
    i_v: int
    kind: str
    t_name: str
    v_name: str
    width: int


def _columns(p: Path, head_line: int, header: list[str]) -> _Columns:
    i_t, i_v, kind = _classify_header(p, header, head_line)
    names = [h.strip() for h in header]
    return _Columns(i_t, i_v, kind, names[i_t], names[i_v], len(header))


def _samples(
    p: Path, cols: _Columns, rows: list[tuple[int, list[str]]]
) -> tuple[list[float], list[float], list[int]]:
    """(times s, values, file lines) of the data rows, each cell checked."""
    t_vals: list[float] = []
    v_vals: list[float] = []
    lines: list[int] = []
    for ln, row in rows:
        if len(row) != cols.width:
            raise ConfigError(
                p,
                cols.v_name,
                f"line {ln} has {len(row)} fields, the header {cols.width}",
                "write exactly one time and one value per row",
            )
        t_vals.append(_number(p, cols.t_name, row[cols.i_t], ln))
        v_vals.append(_number(p, cols.v_name, row[cols.i_v], ln))
        lines.append(ln)
    return t_vals, v_vals, lines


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
    """Read a measured wind record from a CSV file.

    Format: comma-separated, one header row then one sample per row. Blank lines and lines
    starting with ``#`` are ignored. The header has exactly two columns, in either order:
    a time column (s), named one of :data:`TIME_COLUMNS`, and either a wind-speed column (m/s),
    named one of :data:`SPEED_COLUMNS`, or a torque column (N m), named one of
    :data:`TORQUE_COLUMNS`. Names are compared case-insensitively after stripping spaces, so
    ``t,v``, ``time,wind_speed``, ``t,T_d`` and ``Time, Torque`` are all accepted; units in the
    header (``time [s]``) are not. Times are used as written (not shifted to start at 0).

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
    cols = _columns(p, head_line, header)
    t_vals, v_vals, lines = _samples(p, cols, rows[1:])
    if len(t_vals) < 2:
        raise ConfigError(
            p,
            cols.t_name,
            f"only {len(t_vals)} sample(s)",
            "supply a record with at least two samples",
        )
    t = np.asarray(t_vals)
    _check_increasing(p, cols.t_name, t, lines)
    _check_gaps(p, cols.t_name, t, lines, max_gap)
    return WindRecord(
        t=t,
        values=np.asarray(v_vals),
        kind=cols.kind,
        path=p,
        time_column=cols.t_name,
        value_column=cols.v_name,
        lines=np.asarray(lines),
    )


def resample_record(record: WindRecord, t_grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of a record onto a simulation grid; never pads.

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
    return np.interp(np.clip(tg, r0, r1), record.t, record.values)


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


def record_torque(record: WindRecord, t_grid: np.ndarray, k_T: float) -> np.ndarray:
    """Torque on the grid from a record: a speed record is interpolated, then converted.

    Parameters
    ----------
    record : WindRecord
    t_grid : ndarray, (n,)
        Grid times, s.
    k_T : float
        Conversion factor, N m s^2/m^2 (unused for a torque record).

    Returns
    -------
    ndarray, (n,)
        T_d, N m (``k_T v |v|`` for a speed record).
    """
    vals = resample_record(record, t_grid)
    return wind_torque(vals, k_T) if record.kind == "speed" else vals
