"""Optimiser checkpoints for resuming a tuning run: plain JSON, replayed, never unpickled.

Owns the checkpoint file: its schema, its validation and its atomic write. A checkpoint holds
data only (the points the optimiser evaluated and their objective values, or the best point
after the global stage); a resumed run re-creates the optimiser from the spec's seed and
replays the stored values into it (see :func:`lct_opt.tuning.optimizers.tune`), so nothing in
the file is ever executed. Must not optimise.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lct_opt.io.atomic import atomic_write_text, nonfinite_path, strict
from lct_opt.io.errors import ConfigError

SCHEMA = "lct-opt/checkpoint"
"""The ``schema`` field of every checkpoint file."""

SCHEMA_VERSION = 2
"""Version 1 was a pickle (refused); version 2 is this JSON document."""

STAGES = ("global", "polish")
"""``global``: inside the CMA-ES stage (its generations so far); ``polish``: the global stage
is done (its best point and the record of the stages)."""

_FIX = "delete the checkpoint file, or run the same command without --resume"


@dataclass(frozen=True)
class Generation:
    """One CMA-ES generation as it was evaluated.

    Attributes
    ----------
    X : tuple of tuple of float
        The points asked for, in the unit box, (popsize, d).
    f : tuple of float
        Their objective values, arcsec (finite: a diverged candidate costs
        :data:`lct_opt.tuning.objective.DIVERGED_COST`).
    """

    X: tuple[tuple[float, ...], ...]
    f: tuple[float, ...]


@dataclass(frozen=True)
class CheckpointState:
    """What a checkpoint holds.

    Attributes
    ----------
    stage : str
        One of :data:`STAGES`.
    f0 : float or None
        Objective at the start point, arcsec (``global``).
    generations : tuple of Generation
        The CMA-ES generations so far (``global``).
    best_x : tuple of float or None
        Best unit-box point after the global stage (``polish``).
    best_f : float or None
        Its objective, arcsec (``polish``).
    stages : tuple of dict
        What the finished stages did (``polish``).
    """

    stage: str
    f0: float | None = None
    generations: tuple[Generation, ...] = ()
    best_x: tuple[float, ...] | None = None
    best_f: float | None = None
    stages: tuple[dict[str, Any], ...] = ()


def _is_real(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _vector(v: Any, path: Path, field: str, finite: bool) -> tuple[float, ...]:
    ok = isinstance(v, list) and v and all(_is_real(x) for x in v)
    if not ok or (finite and not all(math.isfinite(x) for x in v)):
        raise ConfigError(path, field, "expected a non-empty list of finite numbers", _FIX)
    return tuple(float(x) for x in v)


def _real(v: Any, path: Path, field: str) -> float:
    if not _is_real(v) or not math.isfinite(v):
        raise ConfigError(path, field, f"expected a finite number, got {v!r}", _FIX)
    return float(v)


def _generations(v: Any, path: Path) -> tuple[Generation, ...]:
    if not isinstance(v, list):
        raise ConfigError(path, "generations", "expected a list", _FIX)
    out = []
    for i, g in enumerate(v):
        where = f"generations[{i}]"
        if not isinstance(g, dict) or set(g) != {"X", "f"} or not isinstance(g["X"], list):
            raise ConfigError(path, where, "expected an object with X and f", _FIX)
        X = tuple(_vector(x, path, f"{where}.X", finite=True) for x in g["X"])
        f = _vector(g["f"], path, f"{where}.f", finite=True)
        if len(X) != len(f) or len({len(x) for x in X}) != 1:
            raise ConfigError(path, where, "X and f do not match in size", _FIX)
        out.append(Generation(X, f))
    return tuple(out)


def _state(doc: dict[str, Any], path: Path) -> CheckpointState:
    """The typed state of a decoded document whose header was checked."""
    stage = doc.get("stage")
    if stage == "global":
        if set(doc) - {"schema", "schema_version", "key", "stage", "f0", "generations"}:
            raise ConfigError(path, "<root>", "unknown fields for a global-stage checkpoint", _FIX)
        return CheckpointState(
            "global", _real(doc.get("f0"), path, "f0"), _generations(doc.get("generations"), path)
        )
    if stage == "polish":
        if set(doc) - {"schema", "schema_version", "key", "stage", "best_x", "best_f", "stages"}:
            raise ConfigError(path, "<root>", "unknown fields for a polish-stage checkpoint", _FIX)
        stages = doc.get("stages")
        if not isinstance(stages, list) or not all(isinstance(s, dict) for s in stages):
            raise ConfigError(path, "stages", "expected a list of objects", _FIX)
        if nonfinite_path(stages) is not None:
            raise ConfigError(path, f"stages{nonfinite_path(stages)}", "non-finite number", _FIX)
        return CheckpointState(
            "polish",
            best_x=_vector(doc.get("best_x"), path, "best_x", finite=True),
            best_f=_real(doc.get("best_f"), path, "best_f"),
            stages=tuple(stages),
        )
    raise ConfigError(path, "stage", f"unknown stage {stage!r}", _FIX)


class Checkpoint:
    """Resumable optimiser state in one JSON file, written atomically after every generation.

    The file is keyed by the hash of everything that defines the run (spec, model, scenarios,
    base gains): a checkpoint of another run is ignored, and a malformed one is refused with
    a :class:`~lct_opt.io.errors.ConfigError` before anything in it is used.

    Parameters
    ----------
    path : Path or None
        The file (None: no checkpointing).
    key : str
        The run's identity (:func:`lct_opt.tuning.optimizers.run_key`).
    """

    def __init__(self, path: Path | None, key: str) -> None:
        self.path = path
        self.key = key

    def load(self) -> CheckpointState | None:
        """The stored state of this run, or None (no file, or a checkpoint of another run).

        Raises
        ------
        ConfigError
            For a file that is not a checkpoint of this schema (a pickle, a truncated or
            edited file), naming the field and the fix.
        """
        if self.path is None or not self.path.exists():
            return None
        p = self.path
        try:
            doc = json.loads(p.read_bytes().decode("utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(p, "<syntax>", f"not a JSON checkpoint ({exc})", _FIX) from exc
        if not isinstance(doc, dict):
            raise ConfigError(p, "<root>", f"expected an object, got {type(doc).__name__}", _FIX)
        if doc.get("schema") != SCHEMA or doc.get("schema_version") != SCHEMA_VERSION:
            raise ConfigError(
                p,
                "schema",
                f"expected {SCHEMA!r} version {SCHEMA_VERSION}, got "
                f"{doc.get('schema')!r} version {doc.get('schema_version')!r}",
                _FIX,
            )
        if doc.get("key") != self.key:
            return None
        return _state(doc, p)

    def save(self, state: CheckpointState) -> None:
        """Write ``state`` atomically (unique temporary file, fsync, one rename)."""
        if self.path is None:
            return
        doc: dict[str, Any] = {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "key": self.key,
            "stage": state.stage,
        }
        if state.stage == "global":
            doc["f0"] = state.f0
            doc["generations"] = [{"X": g.X, "f": g.f} for g in state.generations]
        else:
            doc.update(best_x=state.best_x, best_f=state.best_f, stages=state.stages)
        text = json.dumps(strict(doc), allow_nan=False, separators=(",", ":"))
        atomic_write_text(self.path, text + "\n", mode=0o600)

    def clear(self) -> None:
        if self.path is not None:
            self.path.unlink(missing_ok=True)
