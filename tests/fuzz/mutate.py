"""Hypothesis strategies that break valid files as a careless or hostile user would.

A structured mutation edits the parsed document (a key removed, a value's type swapped, a
non-finite or huge number, an unknown key) and writes it back as TOML or JSON; a byte
mutation truncates the text or overwrites part of it with binary noise. The invariants the
fuzz tests check are in :func:`nonfinite_paths` and in the tests themselves.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter, defaultdict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

COUNTS: dict[str, Counter] = defaultdict(Counter)
"""Loader name to its tally: cases, accepted, refused, tracebacks, non-finite acceptances
(the fuzz tests fill it; ``conftest.py`` prints it)."""

HOSTILE_NUMBERS = (
    math.nan,
    math.inf,
    -math.inf,
    1e300,
    -1e300,
    1e-300,
    0.0,
    -1.0,
    0,
    -1,
    2**70,
    -(2**63),
    1.5,
)
"""Numbers a hostile file would try: non-finite, huge, tiny, zero, negative, too big for an
int64, and a non-integer."""

HOSTILE_STRINGS = ("", "../../evil", "a\nb", "yes", "nan", "1e3", "\x00", "é" * 300, "*/")

_text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=20)
_scalar = st.one_of(
    st.sampled_from(HOSTILE_NUMBERS),
    st.sampled_from(HOSTILE_STRINGS),
    st.booleans(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    _text,
)
_value = st.one_of(
    _scalar,
    st.lists(_scalar, max_size=4),
    st.dictionaries(_text, _scalar, max_size=3),
    st.lists(st.lists(st.sampled_from(HOSTILE_NUMBERS), max_size=3), max_size=3),
)


def paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (keys and list indices) to a value inside ``doc``, the root excluded."""
    out: list[tuple] = []
    items: Any = (
        doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    )
    for k, v in items:
        out.append((*prefix, k))
        out.extend(paths(v, (*prefix, k)))
    return out


def _parent(doc: Any, path: tuple) -> Any:
    for k in path[:-1]:
        doc = doc[k]
    return doc


def _swap_type(v: Any) -> Any:
    """The same content as another type: a number as a string, a string as a list, ..."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return str(v)
    if isinstance(v, str):
        return [v]
    if isinstance(v, list):
        return {"0": v[0]} if v else {}
    if isinstance(v, dict):
        return list(v.values())
    return 0


@st.composite
def mutated_document(draw: st.DrawFn, doc: Any) -> tuple[Any, list[str]]:
    """``doc`` with one to three edits; returns the new document and what was done."""
    new = json.loads(json.dumps(doc))  # a deep copy of plain data
    done = []
    for _ in range(draw(st.integers(1, 3))):
        ps = paths(new)
        op = draw(st.sampled_from(("remove", "swap", "number", "replace", "add")))
        if not ps or op == "add":
            target = new if not ps else draw(st.sampled_from([new, *_containers(new)]))
            if isinstance(target, dict):
                target[draw(st.sampled_from(("extra", "comment", "__class__")))] = draw(_value)
            elif isinstance(target, list):
                target.append(draw(_value))
            done.append("add")
            continue
        path = draw(st.sampled_from(ps))
        parent = _parent(new, path)
        key = path[-1]
        if op == "remove":
            del parent[key]
        elif op == "swap":
            parent[key] = _swap_type(parent[key])
        elif op == "number":
            parent[key] = draw(st.sampled_from(HOSTILE_NUMBERS))
        else:
            parent[key] = draw(_value)
        done.append(f"{op} {'.'.join(map(str, path))}")
    return new, done


def _containers(doc: Any) -> list[Any]:
    out = []
    for p in paths(doc):
        v = _parent(doc, p)[p[-1]]
        if isinstance(v, dict | list):
            out.append(v)
    return out


@st.composite
def mutated_bytes(draw: st.DrawFn, text: str) -> bytes:
    """``text`` truncated, overwritten with binary noise, or with noise inserted."""
    data = text.encode("utf-8")
    op = draw(st.sampled_from(("truncate", "overwrite", "insert", "noise")))
    at = draw(st.integers(0, max(len(data) - 1, 0)))
    noise = draw(st.binary(min_size=1, max_size=64))
    if op == "truncate":
        return data[:at]
    if op == "overwrite":
        return data[:at] + noise + data[at + len(noise) :]
    if op == "insert":
        return data[:at] + noise + data[at:]
    return noise


# ------------------------------------------------------------------------------ writers


def _toml_key(k: Any) -> str:
    return json.dumps(str(k), ensure_ascii=False)


def toml_value(v: Any) -> str:
    """``v`` as a TOML value (tables inline); TOML's own nan and inf for non-finite floats."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        inner = ", ".join(
            f"{_toml_key(k)} = {toml_value(x)}" for k, x in v.items() if x is not None
        )
        return "{" + inner + "}"
    return json.dumps(str(v))


def to_toml(doc: dict[str, Any]) -> str:
    """A TOML document with every top-level key as ``key = value`` (tables inline)."""
    return "".join(f"{_toml_key(k)} = {toml_value(v)}\n" for k, v in doc.items() if v is not None)


def to_json(doc: Any) -> str:
    """JSON as a hostile writer makes it: NaN and Infinity tokens allowed."""
    return json.dumps(doc, allow_nan=True)


# --------------------------------------------------------------------------- invariants


def nonfinite_paths(obj: Any, where: str = "", seen: set[int] | None = None) -> list[str]:
    """Where ``obj`` (a loader's result) holds a NaN or an infinite number."""
    seen = set() if seen is None else seen
    if isinstance(obj, bool | int | str | bytes | Path) or obj is None:
        return []
    if isinstance(obj, float | np.floating):
        return [] if math.isfinite(obj) else [where or "<value>"]
    if id(obj) in seen:
        return []
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc" and not np.all(np.isfinite(obj)):
            return [where]
        return []
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = []
        for f in dataclasses.fields(obj):
            out += nonfinite_paths(getattr(obj, f.name), f"{where}.{f.name}", seen)
        return out
    if isinstance(obj, Mapping):
        out = []
        for k, v in obj.items():
            out += nonfinite_paths(v, f"{where}.{k}", seen)
        return out
    if isinstance(obj, list | tuple):
        out = []
        for i, v in enumerate(obj):
            out += nonfinite_paths(v, f"{where}[{i}]", seen)
        return out
    return []
