"""Typed readers of sweep-spec values: number grids, seed lists and files named in the spec.

Owns reading one value of a TOML table (through :class:`lct_opt.io.toml.Fields`) with errors
that name the file, the field and the fix. Must not know which tables a sweep spec has or
build a spec: lct_opt.studies.sweep.spec does that.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lct_opt.io import resources
from lct_opt.io.toml import Fields

__all__ = ["existing_file", "mark_used", "raw_value", "seed_list", "spec_path", "value_list"]


def mark_used(tab: Fields, key: str) -> None:
    """Count ``key`` as read, so ``reject_unknown`` accepts it (Fields has no list accessor)."""
    tab._used.add(key)  # the convention of lct_opt.tuning.spec._seeds


def raw_value(tab: Fields, key: str) -> Any:
    """A raw value (None when absent), its key marked used."""
    mark_used(tab, key)
    return tab.data.get(key)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


MAX_AXIS = 10_000
"""Most values one axis may hold (a spec's cells are bounded in :mod:`.spec` as well)."""


def _linspace(tab: Fields, key: str, unit: str) -> list[float]:
    """``{start, stop, num}``: ``num`` values from start to stop inclusive, rounded to 1e-10."""
    sub = tab.table(key)
    start = sub.number("start", unit=unit)
    stop = sub.number("stop", unit=unit)
    num = sub.integer("num")
    sub.reject_unknown()
    if num < 1:
        raise sub.error("num", f"must be >= 1, got {num}", "give the number of values")
    if num > MAX_AXIS:
        raise sub.error("num", f"{num} values is more than {MAX_AXIS}", "use a coarser axis")
    if stop < start:
        raise sub.error("stop", f"{stop} is below start = {start} (reversed)", "make start <= stop")
    if num > 1 and stop == start:
        raise sub.error("num", f"{num} values between equal ends", "use num = 1")
    return [round(float(v), 10) for v in np.linspace(start, stop, num)]


def _listed(tab: Fields, key: str, raw: list, unit: str, example: str) -> list[float]:
    """A non-empty list of finite plain numbers."""
    if not raw:
        raise tab.error(key, "empty list", f"give at least one value, e.g. {example}")
    if len(raw) > MAX_AXIS:
        raise tab.error(key, f"{len(raw)} values is more than {MAX_AXIS}", "use fewer values")
    for i, v in enumerate(raw):
        if not _is_number(v):
            raise tab.error(
                f"{key}[{i}]", f"expected a number, got {v!r}", f"write plain numbers ({unit})"
            )
        if not math.isfinite(v):
            raise tab.error(f"{key}[{i}]", f"must be finite, got {v}", "write a finite number")
    return [float(v) for v in raw]


def _check_grid(
    tab: Fields, key: str, vals: list[float], unit: str, positive: bool, nonneg: bool
) -> None:
    """Raise on the first value out of range, then on the first one not above its predecessor."""
    for i, v in enumerate(vals):
        if positive and v <= 0:
            raise tab.error(
                f"{key}[{i}]", f"must be > 0, got {v}", f"give positive values ({unit})"
            )
        if nonneg and v < 0:
            raise tab.error(
                f"{key}[{i}]", f"must be >= 0, got {v}", f"give non-negative values ({unit})"
            )
    for i in range(1, len(vals)):
        if vals[i] <= vals[i - 1]:
            raise tab.error(
                f"{key}[{i}]",
                f"values not strictly increasing ({vals[i - 1]} then {vals[i]}): reversed, "
                "unsorted or repeated",
                "list each value once, in increasing order",
            )


def value_list(
    tab: Fields,
    key: str,
    unit: str,
    *,
    positive: bool,
    nonneg: bool = True,
    required: bool = True,
) -> tuple[float, ...]:
    """An increasing list of numbers, or ``{start, stop, num}`` (inclusive linspace).

    Parameters
    ----------
    tab : Fields
        The table holding ``key``.
    key : str
    unit : str
        The values' unit, named in error messages.
    positive, nonneg : bool
        Require every value > 0, or >= 0.
    required : bool
        When False a missing key gives ``()``.

    Returns
    -------
    tuple of float
        Strictly increasing, in ``unit``.
    """
    raw = raw_value(tab, key)
    example = f"{key} = [1.0, 2.0, 4.0] or {key} = {{ start = 1.0, stop = 4.0, num = 4 }}"
    if raw is None:
        if not required:
            return ()
        raise tab.error(key, "missing", f"add '{example}' ({unit})")
    if isinstance(raw, Mapping):
        vals = _linspace(tab, key, unit)
    elif isinstance(raw, list):
        vals = _listed(tab, key, raw, unit, example)
    else:
        raise tab.error(key, f"expected a list or a table, got {raw!r}", f"write {example}")
    _check_grid(tab, key, vals, unit, positive, nonneg)
    return tuple(vals)


MAX_SEEDS = 10_000
"""Most run seeds a list may name (the memory limit may refuse fewer)."""

MAX_SEED = 2**63 - 1
"""Largest run seed."""


def seed_list(tab: Fields, key: str, default: tuple[int, ...] | None) -> tuple[int, ...]:
    """``seeds = K`` (run seeds 0..K-1) or a list of distinct integers >= 0.

    ``default`` is returned when the key is absent; None makes the key required.
    """
    raw = raw_value(tab, key)
    if raw is None:
        if default is None:
            raise tab.error(key, "missing", f"add '{key} = 4' or '{key} = [0, 1, 2, 3]'")
        return default
    if isinstance(raw, int) and not isinstance(raw, bool):
        if raw < 1:
            raise tab.error(key, f"must be >= 1, got {raw}", "give the number of seeds")
        if raw > MAX_SEEDS:
            raise tab.error(key, f"{raw} seeds is more than {MAX_SEEDS}", "use fewer seeds")
        return tuple(range(raw))
    if not isinstance(raw, list) or not raw:
        raise tab.error(
            key, f"expected a count or a list of integers, got {raw!r}", f"write {key} = 4"
        )
    for i, s in enumerate(raw):
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise tab.error(
                f"{key}[{i}]", f"expected an integer >= 0, got {s!r}", "write whole numbers >= 0"
            )
    if len(set(raw)) != len(raw):
        raise tab.error(key, f"repeated seeds in {raw}", "list each seed once")
    if len(raw) > MAX_SEEDS or max(raw) > MAX_SEED:
        raise tab.error(
            key, f"more than {MAX_SEEDS} seeds, or a seed above {MAX_SEED}", "use fewer seeds"
        )
    return tuple(raw)


def spec_path(base_dir: Path, value: str) -> Path:
    """A path as written in the spec: ``~`` expanded, relative ones under ``base_dir``."""
    p = Path(value).expanduser()
    return p if p.is_absolute() else (base_dir / p)


def existing_file(tab: Fields, key: str, base_dir: Path, suffixes: tuple[str, ...]) -> Path | None:
    """An existing file with one of ``suffixes`` (None when the key is absent)."""
    if key not in tab.data:
        mark_used(tab, key)
        return None
    value = tab.string(key)
    p = spec_path(base_dir, value)
    if p.suffix not in suffixes:
        raise tab.error(
            key, f"{value!r} is not a {' or '.join(suffixes)} file", "give the file's path"
        )
    if resources.kind_of(p) != "file":
        raise tab.error(key, f"file not found: {p}", "check the path (relative to the spec file)")
    return p
