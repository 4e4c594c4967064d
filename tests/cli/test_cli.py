"""The command line: exit codes, the safety net, help on every option, writes only to --out."""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lct_opt.cli import main as cli_main
from lct_opt.cli.common import EXIT_CODES, EXIT_INTERNAL, EXIT_USAGE
from lct_opt.io.resources import data_root
from lct_opt.model.params import load_model

REPO = Path(__file__).resolve().parents[2]


def _walk(parser: argparse.ArgumentParser, path: str = "lct-opt"):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, f"{path} {name}")
        else:
            yield path, action


def test_every_option_has_help_text():
    missing = [
        f"{path} {'/'.join(a.option_strings) or a.dest}"
        for path, a in _walk(cli_main.build_parser())
        if a.help is None
        and not isinstance(a, argparse._HelpAction)
        and a.dest not in ("spec", "dir")  # positionals documented by their parser's help
    ]
    assert missing == []


def test_readme_lists_every_exit_code():
    text = (REPO / "README.md").read_text()
    table = [
        ln for ln in text.splitlines() if ln.startswith("| ") and ln.split("|")[1].strip().isdigit()
    ]
    codes = {int(ln.split("|")[1]) for ln in table}
    assert codes == set(EXIT_CODES)


def test_internal_error_is_one_line_and_status_70(monkeypatch, capsys):
    def boom(args):
        raise RuntimeError("a bug")

    parser = cli_main.build_parser()
    parser._subparsers._group_actions[0].choices["model"].set_defaults(func=boom)
    monkeypatch.setattr(cli_main, "build_parser", lambda: parser)
    assert cli_main.main(["model"]) == EXIT_INTERNAL
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "internal error: RuntimeError: a bug" in err[0] and "--debug" in err[0]
    with pytest.raises(RuntimeError, match="a bug"):
        cli_main.main(["--debug", "model"])


def test_bad_input_names_the_file_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "scen.toml"
    bad.write_text("[wind]\nmean_speed = -1\n")
    assert cli_main.main(["simulate", "--scenario", str(bad)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "scen.toml" in err and "wind.mean_speed" in err


def test_import_has_no_side_effects():
    code = (
        "import os, sys; os.environ.pop('OPENBLAS_NUM_THREADS', None); import lct_opt; "
        "print('OPENBLAS_NUM_THREADS' in os.environ, 'numpy' in sys.modules, "
        "'casadi' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "False"]


def _data_digest() -> dict[str, str]:
    return {
        str(p.relative_to(data_root())): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(data_root().rglob("*"))
        if p.is_file()
    }


def test_calibrate_writes_to_out_never_into_the_package(tmp_path, monkeypatch):
    before = _data_digest()
    monkeypatch.chdir(tmp_path)
    assert (
        cli_main.main(["calibrate", "--fit-seeds", "1000", "--report-seeds", "2000,2001", "--json"])
        == 0
    )
    written = tmp_path / "out" / "calibration.toml"
    assert written.is_file()
    assert _data_digest() == before
    # The file written is what --calibration and LCT_OPT_CALIBRATION load.
    cal = load_model(calibration=written)
    monkeypatch.setenv("LCT_OPT_CALIBRATION", str(written))
    via_env = load_model()
    assert via_env.hash == cal.hash != load_model(calibration=False).hash
    assert os.path.samefile(via_env.calibration_path, written)
