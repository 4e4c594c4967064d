"""Property-based fuzzing of every loader and of the command line's argument layer.

For each file kind a valid file is broken by structured edits (keys removed, types swapped,
non-finite or huge values, unknown keys) and by byte edits (truncation, binary noise). The
properties: the loader either returns or raises a typed :class:`LctOptError` whose message
names the field and the fix (never another exception, which would reach the user as a
traceback), and what it returns holds no NaN or infinite number.

Counts per loader are printed at the end of the run (see ``conftest.py``); ``LCT_OPT_FUZZ=deep``
runs many more cases.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
import tomllib
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import valid_files
from hypothesis import given
from hypothesis import strategies as st
from mutate import COUNTS, mutated_bytes, mutated_document, nonfinite_paths, to_json, to_toml

from lct_opt.analysis.robust_spec import load_robust_spec
from lct_opt.cli import main as cli_main
from lct_opt.cli.common import executor_options, sampling_from
from lct_opt.controllers.feedback import load_controller
from lct_opt.controllers.gains import load_gains
from lct_opt.io.errors import ConfigError, LctOptError
from lct_opt.io.resources import data_file
from lct_opt.model.calibration import CalibrationFile
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario
from lct_opt.model.wind.record import load_wind_record, resample_record
from lct_opt.studies.sweep.spec import load_sweep_spec
from lct_opt.tuning.checkpoint import Checkpoint, CheckpointState, Generation
from lct_opt.tuning.gainfile import load_gainset
from lct_opt.tuning.spec import load_tuning_spec

_DIR = Path(tempfile.mkdtemp(prefix="lct-fuzz-"))


@cache
def _model():
    return load_model()


def _grid() -> np.ndarray:
    return np.arange(20000) * 1e-3


def _checkpoint_text() -> str:
    p = _DIR / "valid.ckpt"
    gens = (Generation(((0.25, 0.5), (0.75, 0.125)), (3.5, 2.75)),)
    Checkpoint(p, "fuzz-key").save(CheckpointState("global", f0=4.0, generations=gens))
    return p.read_text()


TOML_LOADERS: dict[str, tuple[Callable[[], str], Callable[[Path], Any]]] = {
    "scenario": (lambda: valid_files.shipped_text("scenario", "v15-a6"), load_scenario),
    "tuning spec": (lambda: valid_files.shipped_text("tuning", "dob_cpc"), load_tuning_spec),
    "sweep spec": (lambda: valid_files.shipped_text("sweep", "envelope"), load_sweep_spec),
    "robust spec": (lambda: valid_files.shipped_text("tuning", "robust"), load_robust_spec),
    "model": (
        lambda: valid_files.shipped_text("model", "lct_azimuth"),
        lambda p: load_model(p, calibration=False),
    ),
    "calibration": (
        lambda: valid_files.shipped_text("model", "calibration"),
        CalibrationFile.load,
    ),
    "gain set TOML": (lambda: valid_files.shipped_text("tuning", "default_gains"), load_gains),
}

JSON_LOADERS: dict[str, tuple[Callable[[], str], Callable[[Path], Any]]] = {
    "gain set JSON": (valid_files.gainset_text, lambda p: load_gainset(p, _model())),
    "controller JSON": (
        lambda: data_file("controller", "hinf_riccati").read_text(),
        load_controller,
    ),
    "checkpoint": (_checkpoint_text, lambda p: Checkpoint(p, "fuzz-key").load()),
}


def _wind(p: Path) -> np.ndarray:
    return resample_record(load_wind_record(p), _grid())


def _sentinels(result: Any) -> set[str]:
    """Non-finite values a loader puts there by design, not read from the file: the NaN
    bounds of a relative robustness range (documented in ``ParamRange``)."""
    ranges = getattr(result, "ranges", ())
    return {
        f".ranges[{i}].{b}"
        for i, r in enumerate(ranges)
        if getattr(r, "kind", None) == "relative"
        for b in ("low", "high")
    }


def check(name: str, load: Callable[[Path], Any], path: Path) -> None:
    """The fuzz property for one case, tallied under ``name``."""
    c = COUNTS[name]
    c["cases"] += 1
    try:
        result = load(path)
    except LctOptError as exc:
        c["refused"] += 1
        msg = str(exc)
        assert msg.strip(), "an empty error message"
        if isinstance(exc, ConfigError):
            assert exc.field and "Fix:" in msg, msg
        return
    except BaseException:
        c["traceback"] += 1
        raise
    c["accepted"] += 1
    bad = [b for b in nonfinite_paths(result) if b not in _sentinels(result)]
    if bad:
        c["nonfinite"] += 1
        raise AssertionError(f"{name}: accepted non-finite values at {bad[:5]}")


def _file(name: str, suffix: str, data: bytes) -> Path:
    p = _DIR / f"{name.replace(' ', '_')}{suffix}"
    p.write_bytes(data)
    return p


def test_every_valid_file_loads():
    """The starting points are valid, so every refusal below comes from a mutation."""
    for name, (text, load) in {**TOML_LOADERS, **JSON_LOADERS}.items():
        suffix = ".toml" if name in TOML_LOADERS else ".json"
        result = load(_file(name, suffix, text().encode()))
        assert not set(nonfinite_paths(result)) - _sentinels(result), name
    assert _wind(_file("wind", ".csv", valid_files.wind_csv().encode())).shape == (20000,)


@pytest.mark.parametrize("name", sorted(TOML_LOADERS))
@given(data=st.data())
def test_toml_loader_survives_structured_mutations(name, data):
    text, load = TOML_LOADERS[name]
    doc, _ = data.draw(mutated_document(tomllib.loads(text())))
    check(name, load, _file(name, ".toml", to_toml(doc).encode("utf-8")))


@pytest.mark.parametrize("name", sorted(TOML_LOADERS))
@given(data=st.data())
def test_toml_loader_survives_byte_mutations(name, data):
    text, load = TOML_LOADERS[name]
    check(name, load, _file(name, ".toml", data.draw(mutated_bytes(text()))))


@pytest.mark.parametrize("name", sorted(JSON_LOADERS))
@given(data=st.data())
def test_json_loader_survives_structured_mutations(name, data):
    text, load = JSON_LOADERS[name]
    doc, _ = data.draw(mutated_document(json.loads(text())))
    check(name, load, _file(name, ".json", to_json(doc).encode("utf-8")))


@pytest.mark.parametrize("name", sorted(JSON_LOADERS))
@given(data=st.data())
def test_json_loader_survives_byte_mutations(name, data):
    text, load = JSON_LOADERS[name]
    check(name, load, _file(name, ".json", data.draw(mutated_bytes(text()))))


_CELLS = st.sampled_from(
    ["nan", "inf", "-inf", "1e300", "-1", "0", "", "abc", "1,2", "0x10", "1e-300", "15.0"]
)


@st.composite
def _mutated_csv(draw: st.DrawFn) -> bytes:
    lines = valid_files.wind_csv().splitlines()
    head, rows = lines[0], lines[1:]
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(("cell", "drop", "dup", "ms", "header", "swap", "short")))
        i = draw(st.integers(0, len(rows) - 1)) if rows else 0
        if op == "cell" and rows:
            t, v = rows[i].split(",", 1)
            rows[i] = f"{draw(_CELLS)},{v}" if draw(st.booleans()) else f"{t},{draw(_CELLS)}"
        elif op == "drop" and rows:
            del rows[i : i + draw(st.integers(1, 300))]
        elif op == "dup" and rows:
            rows.insert(i, rows[i])
        elif op == "ms":
            rows = [
                f"{float(r.split(',')[0]) * 1000.0!r},{r.split(',')[1]}"
                for r in rows
                if r.count(",") == 1 and _is_float(r.split(",")[0])
            ]
        elif op == "header":
            head = draw(st.sampled_from(("t,v,x", "time", "v,t", "t,torque", "t,t", "", "x,y")))
        elif op == "swap" and rows:
            rows[i] = ",".join(reversed(rows[i].split(",")))
        elif op == "short":
            rows = rows[: draw(st.integers(0, 3))]
    return ("\n".join([head, *rows]) + "\n").encode()


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


@given(data=st.data())
def test_wind_record_survives_mutations(data):
    blob = data.draw(st.one_of(_mutated_csv(), mutated_bytes(valid_files.wind_csv(step=0.5))))
    check("wind record CSV", _wind, _file("wind", ".csv", blob))


# -------------------------------------------------------------------- argument layer


def _options() -> dict[tuple[str, ...], list[argparse.Action]]:
    """Every subcommand path to its options (help excluded)."""
    out: dict[tuple[str, ...], list[argparse.Action]] = {}

    def walk(parser: argparse.ArgumentParser, path: tuple[str, ...]) -> None:
        acts = []
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sub in a.choices.items():
                    walk(sub, (*path, name))
            elif not isinstance(a, argparse._HelpAction):
                acts.append(a)
        if path:
            out[path] = acts

    walk(cli_main.build_parser(), ())
    return out


OPTIONS = _options()
VALUES = st.sampled_from(
    [
        "0",
        "-1",
        "1",
        "3",
        "nan",
        "inf",
        "-inf",
        "1e300",
        "abc",
        "",
        "99999999999999999999",
        "../../x",
        "a\nb",
        "300",
        "1000",
        "100-163",
        "5-1",
        "1,1",
        "tcp://127.0.0.1:1",
        "tls://h:1",
        "v15-a6",
        "envelope",
        "dask",
        "serial",
        "p",
        "hinf+lqrdob",
    ]
)


@st.composite
def _argv(draw: st.DrawFn) -> list[str]:
    path = draw(st.sampled_from(sorted(OPTIONS)))
    argv = list(path)
    for a in draw(st.lists(st.sampled_from(OPTIONS[path]), max_size=5)) if OPTIONS[path] else []:
        if not a.option_strings:  # a positional
            argv.append(draw(VALUES))
        elif a.nargs == 0:
            argv.append(a.option_strings[0])
        else:
            argv += [a.option_strings[0], draw(VALUES)]
    if draw(st.booleans()):
        argv = [draw(st.sampled_from(["--max-memory", "--debug"])), "2", *argv]
    return argv


def _parse_and_validate(argv: list[str]) -> argparse.Namespace:
    """The argument layer: the parser's types, then the option checks every command makes
    before it computes (sampling, cluster security). SystemExit(2) is the parser's refusal."""
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        try:
            args = cli_main.build_parser().parse_args(argv)
        except SystemExit as exc:
            if exc.code not in (0, 2):
                raise
            raise LctOptError("refused by the parser") from None
    if hasattr(args, "rate") and hasattr(args, "bits_A") and hasattr(args, "diff_velocity"):
        sampling_from(args, 1e-3)
    if hasattr(args, "connect_timeout"):
        kind = getattr(args, "executor", None) or "dask"
        executor_options(args, kind, getattr(args, "workers", 0))
    return args


@given(argv=_argv())
def test_argument_layer_survives_hostile_options(argv):
    def load(_: Path) -> dict[str, Any]:
        return {k: v for k, v in vars(_parse_and_validate(argv)).items() if k != "func"}

    check("command-line arguments", load, _DIR)
