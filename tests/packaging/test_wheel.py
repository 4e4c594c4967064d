"""The wheel works on its own: built, installed into a bare target and run from an empty folder.

The installed package must find its shipped data (scenarios, tuning specs, default gains and
the default H-inf controller) through importlib.resources, never through a source tree, and
write only where it is told.
"""

from __future__ import annotations

import json
import os
import site
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The project's wheel, installed with --no-deps into a fresh target folder."""
    pytest.importorskip("wheel", reason="building the wheel needs the wheel package")
    work = tmp_path_factory.mktemp("wheel")
    dist = work / "dist"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(dist),
            str(REPO),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    wheels = list(dist.glob("lct_opt-*.whl"))
    assert len(wheels) == 1, wheels
    target = work / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "-q",
            "--target",
            str(target),
            str(wheels[0]),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return target


def _run(target: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    """Python with only the target and the dependencies' site-packages on its path.

    ``-S`` keeps the site module from reading .pth files, so the editable install of the
    source tree cannot shadow the wheel.
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(target), *site.getsitepackages()])
    env.pop("LCT_OPT_CALIBRATION", None)
    return subprocess.run(
        [sys.executable, "-S", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )


def test_wheel_carries_its_data_and_runs_from_an_empty_folder(installed, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    where = _run(installed, empty, "-c", "import lct_opt; print(lct_opt.__file__)")
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(installed)  # the wheel, not the source

    model = _run(installed, empty, "-m", "lct_opt", "model", "--json")
    assert model.returncode == 0, model.stderr
    rep = json.loads(model.stdout)
    assert any(abs(f - 13.004) < 1e-6 for f in rep["modes_hz"])  # the reflector mode (seed Eq. 8)
    assert rep["model_file"] == "lct_opt:data/lct_azimuth.toml"

    sim = _run(
        installed,
        empty,
        "-m",
        "lct_opt",
        "simulate",
        "--controller",
        "hinf+lqrdob",
        "--scenario",
        "v10-a2",
        "--json",
    )
    assert sim.returncode == 0, sim.stderr
    assert json.loads(sim.stdout)["rms_arcsec"] > 0

    out = tmp_path / "gains"
    tune = _run(
        installed,
        empty,
        "-m",
        "lct_opt",
        "tune",
        "--scenario",
        "v10-a2",
        "--out",
        str(out),
        "--json",
    )
    assert tune.returncode == 0, tune.stderr
    assert (out / "v10-a2.json").is_file() and (out / "run.json").is_file()
    back = _run(
        installed,
        empty,
        "-c",
        "import lct_opt; g = lct_opt.load_gainset(r'%s'); "
        "print(g.controller, g.file.heldout_seeds, g.gains.L2)" % (out / "v10-a2.json"),
    )
    assert back.returncode == 0, back.stderr
    assert back.stdout.split()[0] == "hinf+lqrdob"
    assert list(empty.iterdir()) == []  # nothing written where nobody asked
