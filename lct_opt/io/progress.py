"""Progress on stderr, the only place the toolbox draws it: bars, stage lines and notes.

Owns how progress looks. A :class:`Stage` is one phase of work: on a terminal it is a tqdm
bar; on any other stream (a log file, a CI job, a pipe) it is one line when it starts, one
per 10 % done and one when it ends, never one per update. :func:`note` writes one line
(between the bars on a terminal). :class:`Stages` turns a callback's ``(stage, done)`` reports
into one :class:`Stage` per named stage. Everything is off inside :func:`quiet` (the
command line's ``--quiet``), in this process and in the worker processes it starts, which
inherit the environment. Must not compute anything; library code reports through these
helpers or a callback and never prints.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from types import TracebackType
from typing import IO, Any

QUIET_ENV = "LCT_OPT_QUIET"
"""Environment variable that silences every progress line and bar when set to 1."""

PREFIX = "lct-opt: "
"""Start of every progress line on a non-terminal stream."""

LINE_PERCENT = 10
"""On a non-terminal stream, a stage writes a line each time it passes a multiple of this, %."""

LINE_EVERY = 10
"""On a non-terminal stream, a stage of unknown length writes a line every this many updates."""

REFRESH_S = 0.2
"""Shortest interval between two redraws of a terminal bar, s."""


def enabled() -> bool:
    """Whether progress is drawn (not inside :func:`quiet`, ``$LCT_OPT_QUIET`` not 1)."""
    return os.environ.get(QUIET_ENV, "0").strip() in ("", "0")


@contextmanager
def quiet(on: bool = True) -> Iterator[None]:
    """Silence all progress while the block runs (a no-op when ``on`` is false).

    Sets ``$LCT_OPT_QUIET`` so that worker processes started inside the block are quiet too,
    and restores it afterwards.
    """
    if not on:
        yield
        return
    old = os.environ.get(QUIET_ENV)
    os.environ[QUIET_ENV] = "1"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(QUIET_ENV, None)
        else:
            os.environ[QUIET_ENV] = old


def _is_terminal(stream: IO[str]) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _write_line(stream: IO[str], text: str) -> None:
    """One line on ``stream``; through tqdm on a terminal, so that a live bar is redrawn."""
    if _is_terminal(stream):
        from tqdm import tqdm

        tqdm.write(PREFIX + text, file=stream)
    else:
        stream.write(PREFIX + text + "\n")
        stream.flush()


def note(text: str) -> None:
    """Write one progress line to stderr (nothing when quiet).

    Parameters
    ----------
    text : str
        The line, without the ``lct-opt:`` prefix.
    """
    if enabled():
        _write_line(sys.stderr, text)


def _count(n: int, unit: str) -> str:
    """``n`` units, the unit in the plural when n is not 1 (``1 eval``, ``12 evals``,
    ``2 batches``)."""
    if n == 1 or unit.endswith("s"):
        return f"{n} {unit}"
    return f"{n} {unit}es" if unit.endswith(("ch", "sh", "x")) else f"{n} {unit}s"


def _seconds(s: float) -> str:
    return f"{s:.1f} s" if s < 60 else f"{s / 60:.1f} min"


class Stage:
    """One phase of work: a bar on a terminal, a few lines elsewhere.

    A stage reports ``n`` of ``total`` units done and a short postfix (for instance the best
    objective so far). Used as a context manager it closes itself; an exception closes it
    with "stopped". The count never exceeds ``total``; a stage that ends early is closed
    where it stands, so no bar sits at 100 % while work goes on.

    Parameters
    ----------
    desc : str
        What the stage does (``tune v15-a6: CMA-ES``).
    total : int or None
        Units of work, or None when unknown.
    unit : str
        Name of a unit (``eval``, ``cell``).
    disable : bool
        Draw nothing (also when :func:`enabled` is false).
    stream : file, optional
        Where to draw; stderr when omitted.
    """

    def __init__(
        self,
        desc: str,
        total: int | None = None,
        unit: str = "it",
        disable: bool = False,
        stream: IO[str] | None = None,
    ) -> None:
        self.desc, self.unit = desc, unit
        self.total = None if total is None else max(int(total), 0)
        self._n = 0
        self._postfix = ""
        self._t0 = time.perf_counter()
        self._drawn = 0.0
        self._next_pct = LINE_PERCENT
        self._closed = False
        self._stream: IO[str] = stream if stream is not None else sys.stderr
        self._on = enabled() and not disable
        self._bar: Any = None
        if not self._on:
            return
        if _is_terminal(self._stream) and self.total is not None:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total,
                desc=desc,
                unit=unit,
                file=self._stream,
                leave=True,
                dynamic_ncols=True,
                mininterval=REFRESH_S,
            )
        else:
            size = "" if self.total is None else f" ({_count(self.total, unit)})"
            _write_line(self._stream, f"{desc}: started{size}")

    # ------------------------------------------------------------------ reporting

    @property
    def n(self) -> int:
        """Units done so far."""
        return self._n

    @n.setter
    def n(self, value: int) -> None:
        self._set(int(value))

    def update(self, k: int = 1) -> None:
        """``k`` more units done."""
        self._set(self._n + int(k))

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        """Show ``text`` after the count (the bar redraws at most every :data:`REFRESH_S`)."""
        self._postfix = text
        if refresh:
            self.refresh()

    def refresh(self) -> None:
        """Redraw the bar now (a terminal only; lines are written as thresholds pass)."""
        if self._bar is not None and not self._closed:
            self._bar.n = self._n
            self._bar.set_postfix_str(self._postfix, refresh=False)
            self._bar.refresh()
            self._drawn = time.perf_counter()

    def _set(self, n: int) -> None:
        if self._closed:
            return
        n = max(n, 0)
        if self.total is not None:
            n = min(n, self.total)
        self._n = n
        if not self._on:
            return
        if self._bar is not None:
            if time.perf_counter() - self._drawn >= REFRESH_S:
                self.refresh()
            return
        self._lines()

    def _lines(self) -> None:
        """The percentage (or every-N) lines of a non-terminal stream."""
        if self.total is None:
            if self._n and self._n % LINE_EVERY == 0:
                self._say(_count(self._n, self.unit))
            return
        if self.total == 0:
            return
        pct = math.floor(100.0 * self._n / self.total)
        if pct >= self._next_pct and pct < 100:
            self._say(f"{pct} % ({self._n}/{_count(self.total, self.unit)})")
            self._next_pct = (pct // LINE_PERCENT + 1) * LINE_PERCENT

    def _say(self, what: str) -> None:
        tail = f", {self._postfix}" if self._postfix else ""
        elapsed = _seconds(time.perf_counter() - self._t0)
        _write_line(self._stream, f"{self.desc}: {what}{tail}, {elapsed}")

    # ------------------------------------------------------------------- closing

    def close(self, status: str = "done") -> None:
        """End the stage (idempotent); ``status`` is the word its last line starts with."""
        if self._closed:
            return
        if self._on and self._bar is not None:
            self.refresh()
            self._bar.close()
        elif self._on:
            size = (
                _count(self._n, self.unit)
                if self.total is None
                else f"{self._n}/{_count(self.total, self.unit)}"
            )
            self._say(f"{status}, {size}")
        self._closed = True

    def __enter__(self) -> Stage:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close("done" if exc_type is None else "stopped")


def progress_bar(total: int | None, desc: str, unit: str = "it", disable: bool = False) -> Stage:
    """A :class:`Stage` (the name the command modules have used for it)."""
    return Stage(desc, total, unit, disable=disable)


class Stages:
    """One :class:`Stage` per named stage, fed by reports from a progress callback.

    Each report names its stage; a report for a new name closes the current stage and opens
    the next, so every stage has a bar of its own.

    Parameters
    ----------
    prefix : str
        Put before every stage's name (``tune v15-a6``).
    totals : mapping
        Stage name to its number of units (a name not listed has an unknown total).
    unit : str
    disable : bool
    names : mapping, optional
        Stage name to the words shown for it (``{"cma": "CMA-ES"}``).
    """

    def __init__(
        self,
        prefix: str,
        totals: Mapping[str, int | None],
        unit: str = "eval",
        disable: bool = False,
        names: Mapping[str, str] | None = None,
    ) -> None:
        self.prefix, self.totals, self.unit = prefix, dict(totals), unit
        self.names = dict(names or {})
        self.disable = disable
        self.current: str | None = None
        self._stage: Stage | None = None

    def report(
        self, stage: str, done: int | None = None, postfix: str = "", total: int | None = None
    ) -> None:
        """Stage ``stage`` has ``done`` units done (None: one more) and shows ``postfix``.

        ``total`` sizes a stage that ``totals`` does not list, when the stage opens.
        """
        if stage != self.current or self._stage is None:
            self.close()
            self.current = stage
            name = self.names.get(stage, stage)
            desc = f"{self.prefix}: {name}" if self.prefix else name
            size = self.totals.get(stage, total)
            self._stage = Stage(desc, size, self.unit, disable=self.disable)
        st = self._stage
        st.set_postfix_str(postfix, refresh=False)
        if done is None:
            st.update(1)
        else:
            st.n = done

    def close(self, status: str = "done") -> None:
        """Close the current stage, if any."""
        if self._stage is not None:
            self._stage.close(status)
        self._stage = None
        self.current = None

    def __enter__(self) -> Stages:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close("done" if exc_type is None else "stopped")
