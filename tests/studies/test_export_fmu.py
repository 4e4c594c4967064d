"""The co-simulation FMU: FMPy validates it, and simulated over the recorded replay it gives
the Python controller's commands; fractional steps and a missing gcc are refused."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from lct_opt import load_gains, load_model, load_scenario, setup_controller
from lct_opt.cli import main as cli_main
from lct_opt.io.errors import LctOptError
from lct_opt.loop.structure import C_NAMES
from lct_opt.studies import export_fmu as fmu_mod
from lct_opt.studies.export_c import (
    ExportError,
    controller_function,
    record_run,
    relative_error,
    sampled_at_rate,
)
from lct_opt.studies.export_fmu import export_fmu
from lct_opt.studies.interop_files import check_identifier

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler (gcc)")
DT = 1e-3
INPUTS = ("theta_A", "omega_A", "theta_m", "ref")


@pytest.fixture(scope="module")
def fmpy():
    return pytest.importorskip("fmpy")


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("v15-a6")


@pytest.fixture(scope="module")
def exported(model, scenario, tmp_path_factory):
    """The hinf+lqrdob FMU at 1 kHz, and the Python controller's own replay of a 12 s run."""
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler (gcc)")
    setup = setup_controller("hinf+lqrdob", load_gains())
    res = export_fmu(setup, model, scenario, 1000.0, tmp_path_factory.mktemp("fmu") / "k.fmu")
    at = sampled_at_rate(setup, model, scenario, 1000.0)
    meas, u_py = record_run(at.setup, at.inputs, model, scenario, 12.0)
    r = float(at.inputs.c[C_NAMES.index("r")])
    rows = np.array([(*m, r) for m in meas])
    f = controller_function(at.setup, at.inputs, at.dt_c)
    return res, rows, u_py, f


def _slave(fmpy, path: Path, unzipdir: Path | None = None):
    from fmpy.fmi2 import FMU2Slave

    md = fmpy.read_model_description(str(path))
    unz = unzipdir or Path(fmpy.extract(str(path)))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=str(unz),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="azimuth",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def _replay(fmu, rows: np.ndarray, every: int = 1) -> np.ndarray:
    """Gauss-Seidel order at each communication point: set the inputs, read u_c, step."""
    us = []
    for j in range(0, len(rows), every):
        fmu.setReal([0, 1, 2, 3], list(rows[j]))
        us.append(fmu.getReal([4])[0])
        fmu.doStep(j * DT, every * DT)
    return np.array(us)


def _python(f, rows: np.ndarray, hold: int = 1) -> tuple[np.ndarray, list[np.ndarray]]:
    """The Python controller's commands at each tick, with each input row held ``hold`` ticks,
    and its state before each tick."""
    s = np.zeros(f.size1_in(0))
    us, states = [], []
    for j in range(0, len(rows), hold):
        for _ in range(hold):
            u, s_next = f(s, rows[j, :3], rows[j, 3])
            states.append(s)
            us.append(float(u))
            s = np.array(s_next).ravel()
    return np.array(us), states


def test_fmu_validates_and_describes_the_step(fmpy, exported):
    from fmpy.validation import validate_fmu

    res, *_ = exported
    assert validate_fmu(str(res.path)) == []
    md = fmpy.read_model_description(
        str(res.path), validate=True, validate_variable_names=True, validate_model_structure=True
    )
    assert md.fmiVersion == "2.0" and md.guid == res.guid
    assert md.coSimulation.modelIdentifier == "lct_dobcpc"
    got = [(v.name, v.causality, v.unit, v.valueReference) for v in md.modelVariables]
    assert got == [
        ("theta_A", "input", "rad", 0),
        ("omega_A", "input", "rad/s", 1),
        ("theta_m", "input", "rad", 2),
        ("ref", "input", "rad", 3),
        ("u_c", "output", "V", 4),
    ]
    assert [d.name for d in md.outputs[0].dependencies] == ["theta_A", "ref"]
    assert float(md.defaultExperiment.stepSize) == DT
    with zipfile.ZipFile(res.path) as zf:
        names = set(zf.namelist())
        assert "binaries/linux64/lct_dobcpc.so" in names
        for f in ("lct_fmi2.c", "lct_fmi2_decl.h", "lct_dobcpc.c", "lct_dobcpc_core.c"):
            assert f"sources/{f}" in names
        texts = [zf.read(n).decode() for n in names if not n.endswith(".so")]
    here = (str(res.path.parent), os.getcwd(), str(Path.home()), "/tmp/")
    assert not [t for t in texts for h in here if h in t]  # no absolute paths


def test_fmu_replays_the_python_controller(fmpy, exported):
    """Stepped one period at a time over the recorded replay (the measurements and reference
    of a 12 s closed-loop run), the FMU's u_c equals the Python controller's commands:
    max_k |u_fmu - u_py| / max(|u_py|, 1e-9 V) <= 1e-12 (export-c's relative error)."""
    res, rows, u_py, _ = exported
    with zipfile.ZipFile(res.path) as zf:
        bundled = np.loadtxt(
            io.BytesIO(zf.read("documentation/replay/inputs.csv")), delimiter=",", skiprows=1
        )
    np.testing.assert_array_equal(bundled, rows)  # the replay it ships is this run
    fmu = _slave(fmpy, res.path)
    u_fmu = _replay(fmu, rows)
    fmu.terminate()
    fmu.freeInstance()
    assert len(u_fmu) == res.replay_steps == 12000
    assert relative_error(u_fmu, u_py) <= 1e-12


def test_fmpy_simulate_fmu_holds_the_inputs_over_each_step(fmpy, exported):
    """fmpy.simulate_fmu reads u_c after each step, before it sets the next inputs: at t_k+1
    it reads the command of tick k+1 on the inputs of tick k, which the Python controller
    gives from its state after tick k (to 1e-12 relative, as above)."""
    res, rows, u_py, f = exported
    n = 3000
    sig = np.zeros(n, dtype=[("time", float)] + [(name, float) for name in INPUTS])
    sig["time"] = np.arange(n) * DT
    for i, name in enumerate(INPUTS):
        sig[name] = rows[:n, i]
    out = fmpy.simulate_fmu(
        str(res.path), stop_time=(n - 1) * DT, output_interval=DT, input=sig, output=["u_c"]
    )
    _, states = _python(f, rows[:n])
    want = [u_py[0]] + [float(f(states[k + 1], rows[k, :3], rows[k, 3])[0]) for k in range(n - 1)]
    assert len(out) == n
    assert relative_error(out["u_c"], np.array(want)) <= 1e-12


def test_a_communication_step_of_several_periods(fmpy, exported):
    """With a 4-period communication step the FMU ticks 4 times on the held inputs: its u_c
    at each communication point is the Python controller's on the same held inputs."""
    res, rows, _, f = exported
    rows = rows[:4000]
    fmu = _slave(fmpy, res.path)
    u_fmu = _replay(fmu, rows, every=4)
    fmu.terminate()
    fmu.freeInstance()
    u_held, _ = _python(f, rows, hold=4)
    assert relative_error(u_fmu, u_held[::4]) <= 1e-12


def test_fractional_step_and_wrong_time_are_refused(fmpy, exported, capsys):
    from fmpy.fmi1 import FMICallException

    res, rows, u_py, _ = exported
    fmu = _slave(fmpy, res.path)
    fmu.setReal([0, 1, 2, 3], list(rows[0]))
    with pytest.raises(FMICallException, match="status 3"):
        fmu.doStep(0.0, 1.5 * DT)
    assert "not a whole number of controller periods" in capsys.readouterr().out
    with pytest.raises(FMICallException, match="status 3"):
        fmu.doStep(5 * DT, DT)
    assert "is not the FMU's time" in capsys.readouterr().out
    assert _replay(fmu, rows[:50])[0] == u_py[0]  # refused steps changed nothing
    fmu.freeInstance()


@needs_gcc
def test_sources_build_against_the_standard_headers(fmpy, exported, tmp_path):
    """The sources compile against FMPy's copy of the standard fmi2Functions.h (so the
    wrapper's definitions match the standard's declarations) into a binary that replays the
    same commands."""
    res, rows, u_py, _ = exported
    headers = Path(fmpy.__file__).parent / "c-code"
    unz = Path(fmpy.extract(str(res.path), unzipdir=str(tmp_path / "fmu")))
    src = unz / "sources"
    lib = unz / "binaries" / "linux64" / "lct_dobcpc.so"
    lib.unlink()
    cfiles = [p.name for p in src.glob("*.c")]
    cmd = ["gcc", "-std=c99", "-Wall", "-Werror", "-O2", "-fPIC", "-shared", f"-I{headers}"]
    subprocess.run([*cmd, *cfiles, "-o", str(lib), "-lm"], cwd=src, check=True)
    fmu = _slave(fmpy, res.path, unzipdir=unz)
    u = _replay(fmu, rows[:2000])
    fmu.freeInstance()
    assert relative_error(u, u_py[:2000]) <= 1e-12


def test_export_is_deterministic_under_any_identifier(fmpy, model, scenario, tmp_path):
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler (gcc)")
    setup = setup_controller("p+lqrdob", load_gains())
    a = export_fmu(setup, model, scenario, 1000.0, tmp_path / "a.fmu", model_identifier="az1")
    b = export_fmu(setup, model, scenario, 1000.0, tmp_path / "b.fmu", model_identifier="az1")
    assert a.path.read_bytes() == b.path.read_bytes()
    assert "binaries/linux64/az1.so" in a.members
    md = fmpy.read_model_description(str(a.path), validate=True)
    assert md.coSimulation.modelIdentifier == "az1" and "p+lqrdob" in md.description


@pytest.mark.parametrize("name", ["a/../b", "1st", 'x"y', "lct dob", "x" * 64, ""])
def test_unsafe_identifiers_are_refused(name):
    with pytest.raises(LctOptError, match="not allowed"):
        check_identifier(name)


def test_without_gcc_the_export_refuses(model, scenario, tmp_path, monkeypatch):
    monkeypatch.setattr(fmu_mod, "find_gcc", lambda: None)
    setup = setup_controller("hinf+lqrdob", load_gains())
    with pytest.raises(ExportError, match="no gcc found"):
        export_fmu(setup, model, scenario, 1000.0, tmp_path / "k.fmu")
    assert list(tmp_path.iterdir()) == []


def test_cli_without_gcc_exits_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(fmu_mod, "find_gcc", lambda: None)
    monkeypatch.chdir(tmp_path)
    assert cli_main.main(["export-fmu", "--rate", "1000", "--out", "k.fmu"]) == 6
    assert "export refused: no gcc found" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_cli_export_mat_writes_only_its_out(tmp_path, monkeypatch, capsys):
    import scipy.io

    monkeypatch.chdir(tmp_path)
    assert cli_main.main(["export-mat", "--rate", "500", "--out", "m/k.mat", "--json"]) == 0
    assert [p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")] == ["m", "m/k.mat"]
    assert '"Ts": 0.002' in capsys.readouterr().out
    assert float(scipy.io.loadmat(tmp_path / "m" / "k.mat")["Ts"][0, 0]) == 0.002
    assert cli_main.main(["export-mat", "--rate", "300", "--out", "k.mat"]) == 2


def test_two_instances_in_one_process_are_independent(fmpy, exported):
    """Two instances of the same binary, stepped in turn on different inputs, each give the
    Python controller's commands on their own inputs (the wrapper keeps no globals)."""
    res, rows, u_py, f = exported
    rows = rows[:1500]
    other = rows.copy()
    other[:, 3] = np.deg2rad(2.0)  # a 2 deg reference instead
    unz = Path(fmpy.extract(str(res.path)))
    a, b = _slave(fmpy, res.path, unz), _slave(fmpy, res.path, unz)
    ua, ub = [], []
    for k in range(len(rows)):
        for fmu, row, us in ((a, rows[k], ua), (b, other[k], ub)):
            fmu.setReal([0, 1, 2, 3], list(row))
            us.append(fmu.getReal([4])[0])
            fmu.doStep(k * DT, DT)
    a.freeInstance()
    b.freeInstance()
    assert relative_error(np.array(ua), u_py[:1500]) <= 1e-12
    assert relative_error(np.array(ub), _python(f, other)[0]) <= 1e-12
    assert np.max(np.abs(np.array(ua) - np.array(ub))) > 1.0
