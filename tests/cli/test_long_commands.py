"""Progress of the long commands as a user sees it on a non-terminal stderr (a pipe).

Every command runs in a subprocess of its own with stderr piped, as in a CI log or
``2> file``. Two properties: ``tune`` writes a few dozen lines at most, not one per update;
and each long command says something before its first compilation ends: with an empty
compiled-simulator cache (``LCT_OPT_CACHE`` in a temporary folder), its first progress line
arrives while the cache holds no compiled library yet.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

SMALL_SPEC = """\
[tune]
controller = "p+lqrdob"
train_seeds = [0, 1]
heldout_seeds = [100, 101]

[params.L2]
lower = 8.0e4
upper = 9.6e6

[params.lam]
lower = 5.0e-4
upper = 0.2

[optimizer]
method = "two-stage"
global_evals = 24
popsize = 4
ipopt_iter = 3
ipopt_evals = 6
seed = 3
"""
"""Two parameters, 24 CMA-ES evaluations, at most 6 IPOPT evaluations."""

SWEEP_BASE = """\
name = "short"
[wind]
mean_speed = 15.0
gust_amplitude = 6.0
seed = 1005
[simulation]
dt = 0.001
horizon = 12.0
step_deg = 10.0
[score]
window_start = 10.0
window_end = 12.0
"""

SWEEP_SPEC = """\
controllers = ["p"]

[sweep]
base_scenario = "base.toml"
seeds = 1

[grid]
mean_speed = [10.0]
gust_amplitude = [2.0]
"""


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("LCT_OPT_QUIET", None)
    env.update(extra)
    return env


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "lct_opt.cli.main", *args]


@pytest.fixture(scope="module")
def tuned(tmp_path_factory) -> tuple[Path, list[str]]:
    """A small tune run (on the shared cache): its gain set and its stderr lines."""
    d = tmp_path_factory.mktemp("tune")
    spec = d / "small.toml"
    spec.write_text(SMALL_SPEC)
    proc = subprocess.run(
        _cli("tune", "--spec", str(spec), "--out", str(d / "gains")),
        capture_output=True,
        text=True,
        env=_env(),
        timeout=600,
        check=True,
    )
    return d / "gains" / "v15-a6.json", proc.stderr.splitlines()


def test_tune_writes_a_few_dozen_lines_off_a_terminal(tuned):
    _, lines = tuned
    assert 0 < len(lines) <= 40, lines
    assert all(ln.startswith("lct-opt: ") and "\r" not in ln for ln in lines)
    started = [ln for ln in lines if ln.endswith(")") and ": started (" in ln]
    for stage in ("start point", "CMA-ES", "IPOPT polish", "scoring"):
        assert any(stage in ln for ln in started), (stage, started)
    # the postfix is the best EXACT objective, never IPOPT's smoothed trial value as "best"
    assert all('" (exact)' in ln for ln in lines if "best " in ln and "best -" not in ln)


def test_quiet_tune_writes_nothing_on_stderr(tuned, tmp_path):
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL_SPEC.replace("global_evals = 24", "global_evals = 8"))
    proc = subprocess.run(
        _cli("tune", "--quiet", "--spec", str(spec), "--out", str(tmp_path / "g")),
        capture_output=True,
        text=True,
        env=_env(),
        timeout=600,
        check=True,
    )
    assert proc.stderr == ""
    assert "wrote:" in proc.stdout


def _first_line_before_compiling(argv: list[str], cache: Path, cwd: Path) -> str:
    """Run ``argv`` on an empty cache; return its first stderr line, checking that no
    compiled library was in the cache when it arrived. The process is then stopped."""
    cache.mkdir()
    proc = subprocess.Popen(
        argv,
        cwd=cwd,
        env=_env(LCT_OPT_CACHE=str(cache)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        assert proc.stderr is not None
        t0 = time.monotonic()
        line = proc.stderr.readline()
        compiled = sorted(p.name for p in cache.glob("lct_*.so"))
        assert time.monotonic() - t0 < 300
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert line.startswith("lct-opt: "), line
    assert compiled == [], (line, compiled)
    return line


def _commands(tmp: Path, gains: Path) -> dict[str, list[str]]:
    spec = tmp / "small.toml"
    spec.write_text(SMALL_SPEC)
    (tmp / "base.toml").write_text(SWEEP_BASE)
    (tmp / "sweep.toml").write_text(SWEEP_SPEC)
    return {
        "tune": ["tune", "--spec", str(spec), "--out", str(tmp / "g")],
        "embedded": ["embedded", "--gains", str(gains), "--seeds", "1", "--out", str(tmp / "e")],
        "analyze report": ["analyze", "report", "--out", str(tmp / "a"), "--seeds", "100-101"],
        "calibrate": ["calibrate", "--fit-seeds", "0", "--report-seeds", "1", "--dry-run"],
        "robust": ["robust", "--samples", "2"],
        "sweep": ["sweep", str(tmp / "sweep.toml"), "--out", str(tmp / "s"), "--workers", "1"],
        "compare": ["compare", "--seeds", "1", "--no-figures", "--out", str(tmp / "c")],
    }


@pytest.mark.parametrize(
    "command",
    ["tune", "embedded", "analyze report", "calibrate", "robust", "sweep", "compare"],
)
def test_first_progress_line_comes_before_the_first_compilation_ends(command, tuned, tmp_path):
    gains, _ = tuned
    argv = _cli(*_commands(tmp_path, gains)[command])
    line = _first_line_before_compiling(argv, tmp_path / "cache", tmp_path)
    assert line.strip() != "lct-opt:"
