"""Security through the command line: a planted checkpoint never runs, a path cannot inject C,
a name cannot leave --out, and two tunes into one --out never crash."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from lct_opt.cli import main as cli_main
from lct_opt.cli.common import EXIT_BUSY, EXIT_OK, EXIT_USAGE
from lct_opt.io.errors import ConfigError, OutputBusyError
from lct_opt.io.outlock import locked_output
from lct_opt.io.safetext import c_comment, confined, markdown_cell

REPO = Path(__file__).resolve().parents[2]

TINY_SPEC = """
[tune]
controller = "p+lqrdob"
train_seeds = [0]
heldout_seeds = [100]

[params.L2]
lower = 8.0e4
upper = 9.6e6

[params.lam]
lower = 5.0e-4
upper = 0.2

[optimizer]
method = "cma"
global_evals = 6
popsize = 2
seed = 5
"""


class _Planted:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


@pytest.fixture
def spec(tmp_path) -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SPEC)
    return p


def test_planted_checkpoint_is_not_executed_on_resume(tmp_path, spec, capsys):
    out = tmp_path / "out"
    marker = tmp_path / "ran.txt"
    ck = out / ".checkpoints" / "v15-a6.ckpt"
    ck.parent.mkdir(parents=True)
    ck.write_bytes(pickle.dumps({"key": "x", "es": _Planted(marker)}))
    argv = ["tune", "--spec", str(spec), "--out", str(out), "--resume", "--json"]
    assert cli_main.main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert str(ck) in err and "not a JSON checkpoint" in err and "without --resume" in err
    assert not marker.exists()


def test_a_path_with_a_newline_cannot_inject_text_into_generated_c(tmp_path, capsys):
    gains = tmp_path / "g\n#define LCT_INJECTED 1\nint evil;\nx.toml"
    gains.write_text("[gains]\nL2 = 321120.0\n")
    out = tmp_path / "c"
    argv = ["export-c", "--gains", str(gains), "--controller", "p+lqrdob", "--rate", "1000"]
    assert cli_main.main([*argv, "--out", str(out), "--no-check", "--json"]) == EXIT_OK
    for f in out.iterdir():
        if f.suffix in (".c", ".h", ".md"):
            text = f.read_text()
            assert "LCT_INJECTED 1" not in text.replace("LCT_INJECTED_1", ""), f.name
            assert not any(ln.lstrip().startswith("#define LCT_INJ") for ln in text.splitlines())
            assert "int evil" not in text, f.name
    assert "g__define_LCT_INJECTED_1_int_evil__x" in (out / "lct_dobcpc.h").read_text()


def test_text_helpers_keep_user_text_on_one_inert_line():
    s = "a\nb */ #define X\r\x00??/ c|d"
    assert "\n" not in c_comment(s) and "*/" not in c_comment(s) and "??" not in c_comment(s)
    cell = markdown_cell("x|y\n# z")
    assert "\n" not in cell and "\\|" in cell and "\\#" in cell


def test_a_traversal_scenario_name_cannot_escape_out(tmp_path, spec, capsys):
    scen = tmp_path / "evil.toml"
    text = (
        Path(__file__).parents[2] / "lct_opt" / "data" / "scenarios" / "v15-a6.toml"
    ).read_text()
    scen.write_text(text.replace('name = "v15-a6"', 'name = "../../evil"'))
    out = tmp_path / "a" / "b" / "out"
    argv = ["tune", "--scenario", str(scen), "--spec", str(spec), "--out", str(out)]
    assert cli_main.main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "field 'name'" in err and "not a safe name" in err and "Fix:" in err
    assert not list(tmp_path.rglob("evil*.json"))


def test_writes_are_confined_to_out_even_through_links(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    assert confined(out, "v15-a6.json") == out / "v15-a6.json"
    with pytest.raises(ConfigError, match="outside the output folder"):
        confined(out, "..", "evil.json")
    (out / ".checkpoints").symlink_to(tmp_path)  # a link that leaves the folder
    with pytest.raises(ConfigError, match="outside the output folder"):
        confined(out, ".checkpoints", "v15-a6.ckpt")


def test_a_second_run_into_a_locked_out_refuses_clearly(tmp_path, spec, capsys):
    out = tmp_path / "out"
    with locked_output(out):
        with pytest.raises(OutputBusyError):
            with locked_output(out):
                pass
        argv = ["tune", "--spec", str(spec), "--out", str(out), "--json"]
        assert cli_main.main(argv) == EXIT_BUSY
        err = capsys.readouterr().err
        assert str(out) in err and "--wait" in err
        argv = ["sweep", "envelope", "--executor", "serial", "--out", str(out), "--json"]
        assert cli_main.main(argv) == EXIT_BUSY
        assert "another lct-opt run" in capsys.readouterr().err
    assert list(out.iterdir()) == []  # the lock adds no file


def _tune(spec: Path, out: Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    argv = [sys.executable, "-m", "lct_opt", "tune", "--spec", str(spec), "--out", str(out)]
    return subprocess.Popen(
        [*argv, "--json", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        text=True,
    )


def test_two_concurrent_tunes_into_one_out_never_crash(tmp_path, spec):
    """Started together: one tunes, the other refuses with status 75 (or runs after it);
    with --wait both finish and write the same gain set. No traceback, no internal error."""
    out = tmp_path / "out"
    for extra, allowed in (((), {EXIT_OK, EXIT_BUSY}), (("--wait",), {EXIT_OK})):
        procs = [_tune(spec, out, *extra) for _ in range(2)]
        results = [(p.wait(timeout=600), *p.communicate()) for p in procs]
        codes = [r[0] for r in results]
        assert set(codes) <= allowed and EXIT_OK in codes, results
        for code, _, err in results:
            assert "Traceback" not in err and "internal error" not in err, err
            if code == EXIT_BUSY:
                assert "another lct-opt run is writing into this folder" in err
    doc = json.loads((out / "v15-a6.json").read_text())
    assert doc["provenance"]["optimizer"]["seed"] == 5  # the seed actually used
