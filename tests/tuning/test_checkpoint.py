"""Checkpoints are JSON data, checked before use and written atomically; nothing in one runs.

A planted pickle whose unpickling would create a marker file stands for the attack of a
checkpoint that runs a shell command.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import pickle
from pathlib import Path

import pytest

from lct_opt.io.errors import ConfigError
from lct_opt.tuning.checkpoint import SCHEMA, Checkpoint, CheckpointState, Generation


class _Planted:
    """Unpickling this calls ``open(marker, "w")``: the stand-in for ``os.system``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def _state() -> CheckpointState:
    gens = (
        Generation(((0.1, 0.2), (0.3, 0.4)), (1.5, 1e4)),
        Generation(((0.5, 0.6), (0.7, 1 / 3)), (0.1 + 0.2, 2.0 / 3.0)),
    )
    return CheckpointState("global", f0=2.25, generations=gens)


def test_round_trip_is_exact_and_strict_json(tmp_path):
    ck = Checkpoint(tmp_path / "a.ckpt", "k1")
    ck.save(_state())
    text = (tmp_path / "a.ckpt").read_text()
    json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} token"))
    assert ck.load() == _state()  # every float to the last bit
    assert (os.stat(tmp_path / "a.ckpt").st_mode & 0o777) == 0o600


def test_non_finite_stage_records_are_stored_as_null(tmp_path):
    ck = Checkpoint(tmp_path / "p.ckpt", "k1")
    stages = ({"stage": "ipopt", "smoothed_objective": math.nan, "status": "nothing"},)
    ck.save(CheckpointState("polish", best_x=(0.5, 0.25), best_f=2.0, stages=stages))
    back = ck.load()
    assert back is not None and back.stages[0]["smoothed_objective"] is None


def test_planted_pickle_is_refused_and_not_executed(tmp_path):
    marker = tmp_path / "ran.txt"
    path = tmp_path / "v15-a6.ckpt"
    path.write_bytes(pickle.dumps({"key": "k", "es": _Planted(marker)}))
    with pytest.raises(ConfigError) as err:
        Checkpoint(path, "k").load()
    msg = str(err.value)
    assert str(path) in msg and "not a JSON checkpoint" in msg and "--resume" in msg
    assert not marker.exists()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('{"schema": "lct-opt/checkpoint", "schema_version": 2, "key": "k", "st', "<syntax>"),
        ("[1, 2]", "<root>"),
        ('{"schema": "lct-opt/checkpoint", "schema_version": 1, "key": "k"}', "schema"),
        (
            '{"schema": "lct-opt/checkpoint", "schema_version": 2, "key": "k", "stage": "x"}',
            "stage",
        ),
        (
            '{"schema": "lct-opt/checkpoint", "schema_version": 2, "key": "k", '
            '"stage": "global", "f0": 1.0, "generations": [{"X": [[0.1, "a"]], "f": [1.0]}]}',
            "generations[0].X",
        ),
        (
            '{"schema": "lct-opt/checkpoint", "schema_version": 2, "key": "k", '
            '"stage": "polish", "best_x": [NaN], "best_f": 1.0, "stages": []}',
            "best_x",
        ),
    ],
)
def test_malformed_or_truncated_checkpoint_is_refused(tmp_path, text, field):
    path = tmp_path / "c.ckpt"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        Checkpoint(path, "k").load()
    assert err.value.field == field and str(path) in str(err.value)


def test_checkpoint_of_another_run_is_ignored(tmp_path):
    Checkpoint(tmp_path / "c.ckpt", "run-a").save(_state())
    assert Checkpoint(tmp_path / "c.ckpt", "run-b").load() is None
    doc = json.loads((tmp_path / "c.ckpt").read_text())
    assert doc["schema"] == SCHEMA


def _hammer(path: str, n: int) -> None:
    ck = Checkpoint(Path(path), "k")
    for i in range(n):
        ck.save(CheckpointState("polish", best_x=(0.5, float(i)), best_f=1.0, stages=()))
        ck.load()


def test_concurrent_writers_never_crash(tmp_path):
    """Two processes saving and loading one checkpoint path 300 times each: unique temporary
    names and one rename per write, so no writer or reader ever sees a missing or half file."""
    path = tmp_path / "shared.ckpt"
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_hammer, args=(str(path), 300)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    assert Checkpoint(path, "k").load() is not None
    assert not [f for f in tmp_path.iterdir() if f.name != "shared.ckpt"]  # no temporaries left
