"""Atomic file writes and strict JSON: a temp file in the target folder, then one rename.

Owns how every output file reaches the disk, so a reader sees the old file or the new one,
never half of one, and every JSON document is strict (no NaN or Infinity tokens). Must not
know what the files mean.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any


def atomic_write_text(path: str | Path, text: str, mode: int = 0o644) -> Path:
    """Write ``text`` to ``path`` so readers see the old file or the new one, never half.

    The temporary file has a unique name in the target folder (two writers never share
    one), is flushed and fsynced, given ``mode`` and renamed over ``path``.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=p.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)  # mkstemp makes 0600; results are meant to be read by others
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return p


def finite_or_none(x: float | None) -> float | None:
    """``x`` as a float, or None (JSON null) when it is missing, NaN or infinite."""
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def strict(obj: Any) -> Any:
    """A copy of a JSON-able structure with every non-finite float replaced by None."""
    if isinstance(obj, float):
        return finite_or_none(obj)
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict(v) for v in obj]
    return obj


def nonfinite_path(obj: Any, where: str = "") -> str | None:
    """The dotted path of the first NaN or infinite number inside a parsed document (dicts,
    lists, numbers), or None when every number is finite. Loaders use it to refuse free-form
    tables (provenance, metadata) that smuggle a non-finite value in."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (where or "<root>")
    if isinstance(obj, dict):
        for k, v in obj.items():
            hit = nonfinite_path(v, f"{where}.{k}" if where else str(k))
            if hit is not None:
                return hit
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            hit = nonfinite_path(v, f"{where}[{i}]")
            if hit is not None:
                return hit
    return None


def dumps(obj: Any, indent: int | None = 2) -> str:
    """Strict JSON text: sorted keys, NumPy scalars and arrays as numbers and lists, and
    non-finite floats as null (the owner of a document says why in a field of its own)."""
    return json.dumps(strict(_plain(obj)), indent=indent, sort_keys=True, allow_nan=False)


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Strict JSON (:func:`dumps`) with a trailing newline, written atomically."""
    return atomic_write_text(path, dumps(obj) + "\n")


def _plain(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_plain(v) for v in o]
    if isinstance(o, bool | int | float | str) or o is None:
        return o
    return _plain(_default(o))


def _default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
