"""Sweeps: the same bits on every executor, a lost Dask worker, resume, spec errors, report.

The reference for "identical" is the serial run of the same spec in this process: the other
executors must reproduce every score to the last bit (compared through ``repr`` of the floats,
which round-trips exactly). Nothing here depends on timing: the Dask worker is killed, and the
sweep interrupted, from the progress callback after a given number of tasks.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from lct_opt.cli.sweep import register as add_sweep_commands
from lct_opt.io.errors import ConfigError
from lct_opt.parallel.executors import ExecutorOptions
from lct_opt.report.sweep.page import write_report
from lct_opt.studies.sweep.plan import plan_cells
from lct_opt.studies.sweep.results import SweepDocument, SweepProgress, SweepResult
from lct_opt.studies.sweep.run import SweepOptions, run_sweep
from lct_opt.studies.sweep.spec import load_sweep_spec

BASE = """\
name = "short"
[wind]
mean_speed = 15.0
gust_amplitude = 6.0
seed = 1005
[simulation]
dt = 0.001
horizon = 12.0     # s: the 10 deg step has settled by 10 s (model spec, Simulation)
step_deg = 10.0
[score]
window_start = 10.0
window_end = 12.0
"""

SPEC = """\
controllers = ["p", "p+lqrdob"]

[sweep]
base_scenario = "base.toml"
seeds = 2

[grid]
mean_speed = [10.0, 20.0]
gust_amplitude = [2.0, 8.0]

[[param_sweeps]]
controller = "p+lqrdob"
seeds = [0, 1]

[param_sweeps.axes]
lam = [0.001, 0.01]
R = [100.0, 1.0e5]   # 1/V^2; R = 100 makes the internal LQR-DOB loop unstable at 1 kHz
"""
"""8 grid cells and 4 curve cells of 2 runs each; one curve cell diverges (R = 100)."""

N_CELLS = 12


def _write(d: Path, name: str, text: str) -> Path:
    p = d / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("spec")
    _write(d, "base.toml", BASE)
    return _write(d, "tiny.toml", SPEC)


@pytest.fixture(scope="module")
def serial(spec_file, tmp_path_factory) -> SweepResult:
    out = tmp_path_factory.mktemp("serial")
    return run_sweep(load_sweep_spec(spec_file), out, SweepOptions(ExecutorOptions("serial")))


def numbers(res: SweepResult) -> list[str]:
    """Every cell's definition and scores as exact text (keys left out: they hash sources)."""
    out = []
    for c in res.cells:
        d = c.to_dict()
        d.pop("key")
        out.append(json.dumps(d, sort_keys=True))
    return out


def _same_file_when_same_sources(a: SweepResult, b: SweepResult) -> None:
    da, db = a.document, b.document
    if da.provenance.numerics_hash == db.provenance.numerics_hash:
        assert a.results_file.read_bytes() == b.results_file.read_bytes()


def test_serial_reference(serial):
    assert serial.stats.cells_total == N_CELLS
    assert serial.stats.cells_computed == N_CELLS and serial.stats.cells_cached == 0
    assert len(list((serial.out / "cache").glob("*.json"))) == N_CELLS
    div = [c for c in serial.cells if any(c.diverged)]
    assert [(c.cell.param, c.cell.value) for c in div] == [("R", 100.0)]
    assert all(c.mean > 0 for c in serial.cells if not any(c.diverged))


def test_local_pool_is_bit_identical(serial, spec_file, tmp_path):
    res = run_sweep(
        load_sweep_spec(spec_file),
        tmp_path,
        SweepOptions(ExecutorOptions("local", workers=2), batch_runs=4),
    )
    assert res.stats.executor == "local" and res.stats.cells_computed == N_CELLS
    assert numbers(res) == numbers(serial)
    _same_file_when_same_sources(res, serial)


def test_dask_cluster_is_bit_identical(serial, spec_file, tmp_path, cluster):
    assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    res = run_sweep(
        load_sweep_spec(spec_file),
        tmp_path,
        SweepOptions(ExecutorOptions("dask", cluster=cluster.scheduler_address), batch_runs=4),
    )
    assert res.stats.executor == "dask" and res.stats.cells_computed == N_CELLS
    assert numbers(res) == numbers(serial)
    _same_file_when_same_sources(res, serial)


def test_dask_survives_a_killed_worker(serial, spec_file, tmp_path, cluster):
    from lct_opt.parallel.executors import DaskExecutor

    ex = DaskExecutor(2, cluster.scheduler_address)
    killed: list[int] = []
    lost: list[int] = []  # tasks running on, or results held by, the killed worker

    def kill_after_first_task(p: SweepProgress) -> None:
        if p.batches_done == 1 and not killed:
            pids = ex.client.run(os.getpid)
            held = {w: len(k) for w, k in ex.client.has_what().items()}
            for w, k in ex.client.processing().items():
                held[w] = held.get(w, 0) + len(k)
            victim = max(sorted(pids), key=lambda w: held.get(w, 0))
            os.kill(pids[victim], signal.SIGKILL)
            killed.append(pids[victim])
            lost.append(held.get(victim, 0))

    try:
        res = run_sweep(
            load_sweep_spec(spec_file),
            tmp_path,
            SweepOptions(batch_runs=2),  # one cell per task: 12 tasks
            progress=kill_after_first_task,
            executor=ex,
        )
        assert killed, "the callback never ran after the first task"
        assert lost[0] > 0, "the killed worker held no work: nothing was tested"
        assert killed[0] not in ex.client.run(os.getpid).values()
    finally:
        ex.close()
    assert res.stats.batches == N_CELLS and res.stats.cells_computed == N_CELLS
    assert numbers(res) == numbers(serial)


class _Interrupt(Exception):
    pass


def test_interrupted_sweep_resumes_computing_only_missing_cells(serial, spec_file, tmp_path):
    spec = load_sweep_spec(spec_file)
    opts = SweepOptions(ExecutorOptions("serial"), batch_runs=2)  # one cell per task
    k = 5

    def stop_after_k(p: SweepProgress) -> None:
        if p.batches_done == k:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        run_sweep(spec, tmp_path, opts, progress=stop_after_k)
    assert len(list((tmp_path / "cache").glob("*.json"))) == k
    assert not (tmp_path / "results.json").exists()

    seen: list[SweepProgress] = []
    res = run_sweep(spec, tmp_path, opts, progress=seen.append)
    assert (res.stats.cells_cached, res.stats.cells_computed) == (k, N_CELLS - k)
    assert seen[0].cells_done == k and seen[-1].cells_remaining == 0
    assert numbers(res) == numbers(serial)

    again = run_sweep(spec, tmp_path, opts)
    assert (again.stats.cells_cached, again.stats.cells_computed) == (N_CELLS, 0)
    assert again.stats.batches == 0
    assert again.results_file.read_bytes() == res.results_file.read_bytes()


def test_results_file_round_trips_to_identical_bytes(serial, tmp_path):
    text = serial.results_file.read_text(encoding="utf-8")
    doc = SweepDocument.load(serial.out)
    assert doc.to_json() == serial.document.to_json() == text
    assert doc.write(tmp_path / "again.json").read_bytes() == serial.results_file.read_bytes()
    assert doc.to_dict() == json.loads(text)
    assert doc.cells[0].mean_rms_arcsec == serial.cells[0].mean  # typed, not a dict
    assert SweepDocument.load(serial.results_file).provenance == doc.provenance


def test_committed_default_results_round_trip():
    """The shipped default sweep's results.json, read and written again, byte for byte."""
    p = Path(__file__).resolve().parents[2] / "results" / "sweeps" / "default" / "results.json"
    text = p.read_text(encoding="utf-8")
    assert SweepDocument.from_json(text, p).to_json() == text


def _edit(key_path: tuple, value=None, delete: bool = False):
    def apply(d: dict) -> None:
        for k in key_path[:-1]:
            d = d[k]
        if delete:
            del d[key_path[-1]]
        else:
            d[key_path[-1]] = value

    return apply


BAD_RESULTS = [
    (_edit(("schema",), "lct-opt/gainset"), "schema", "expected 'lct-opt/sweep'"),
    (_edit(("schema_version",), 2), "schema_version", "expected 1, got 2"),
    (_edit(("cells", 3, "mean_rms_arcsec"), delete=True), "cells[3].mean_rms_arcsec", "missing"),
    (_edit(("axes", "mean_speed", 1), "fast"), "axes.mean_speed[1]", "expected a number"),
    (_edit(("provenance", "colour"), "blue"), "provenance.colour", "unknown field"),
    (
        _edit(("provenance", "base_scenario", "window_s"), [10.0]),
        "provenance.base_scenario.window_s",
        "a list of 2",
    ),
    (_edit(("cells", 0, "diverged", 0), "no"), "cells[0].diverged[0]", "true or false"),
]


@pytest.mark.parametrize(("edit", "field", "hint"), BAD_RESULTS)
def test_malformed_results_name_file_field_and_fix(serial, tmp_path, edit, field, hint):
    d = json.loads(serial.results_file.read_text(encoding="utf-8"))
    edit(d)
    p = tmp_path / "results.json"
    p.write_text(json.dumps(d))
    with pytest.raises(ConfigError) as err:
        SweepDocument.load(tmp_path)
    msg = str(err.value)
    assert str(p) in msg and f"'{field}'" in msg and hint in msg and "Fix:" in msg, msg


def test_missing_or_broken_results_file(tmp_path):
    with pytest.raises(ConfigError, match="no sweep results here.*lct-opt sweep"):
        SweepDocument.load(tmp_path)
    (tmp_path / "results.json").write_text("{")
    with pytest.raises(ConfigError, match="not valid JSON"):
        write_report(tmp_path)


def test_cache_key_covers_gains_seeds_and_wind(spec_file, tmp_path):
    spec = load_sweep_spec(spec_file)
    from lct_opt.model.params import load_model

    keys = [p.key for p in plan_cells(spec, load_model())]
    assert len(set(keys)) == len(keys) == N_CELLS
    # one more seed on the grid: every grid key changes, the curves' (own seeds) do not
    _write(tmp_path, "base.toml", BASE)
    more = _write(tmp_path, "more.toml", SPEC.replace("seeds = 2", "seeds = 3"))
    keys3 = [p.key for p in plan_cells(load_sweep_spec(more), load_model())]
    assert not set(keys3[:8]) & set(keys[:8])
    assert keys3[8:] == keys[8:]


BAD = [
    (
        'controllers = ["p", "p+lqrdob"]',
        'controllers = ["p", "pid"]',
        "controllers[1]",
        "unknown controller",
    ),
    (
        'controller = "p+lqrdob"\nseeds',
        'controller = "pid"\nseeds',
        "param_sweeps[0].controller",
        "unknown value",
    ),
    ("mean_speed = [10.0, 20.0]", "mean_speed = [20.0, 10.0]", "grid.mean_speed[1]", "increasing"),
    (
        "gust_amplitude = [2.0, 8.0]",
        "gust_amplitude = [-2.0, 8.0]",
        "grid.gust_amplitude[0]",
        ">= 0",
    ),
    (
        "mean_speed = [10.0, 20.0]",
        "mean_speed = { start = 20.0, stop = 10.0, num = 3 }",
        "grid.mean_speed.stop",
        "reversed",
    ),
    (
        "gust_amplitude = [2.0, 8.0]",
        'gust_amplitude = [2.0, "high"]',
        "grid.gust_amplitude[1]",
        "expected a number",
    ),
    (
        "lam = [0.001, 0.01]",
        "lam = [0.001, 0.01]\nlamda = [1.0]",
        "param_sweeps[0].axes.lamda",
        "unknown gain parameter",
    ),
    ("lam = [0.001, 0.01]", "lam = [-0.001, 0.01]", "param_sweeps[0].axes.lam[0]", "lam"),
    ("seeds = 2", 'seeds = "two"', "sweep.seeds", "expected a count"),
    ("seeds = 2", "seeds = 2\nsedes = 3", "sweep.sedes", "unknown field"),
    (
        'base_scenario = "base.toml"',
        'base_scenario = "v99-a1"',
        "sweep.base_scenario",
        "no scenario named",
    ),
    ('controllers = ["p", "p+lqrdob"]', "", "controllers", "missing"),
]


@pytest.mark.parametrize(("old", "new", "field", "hint"), BAD)
def test_malformed_spec_names_file_and_field(spec_file, tmp_path, old, new, field, hint):
    assert old in SPEC
    _write(tmp_path, "base.toml", BASE)
    p = _write(tmp_path, "bad.toml", SPEC.replace(old, new, 1))
    with pytest.raises(ConfigError) as err:
        load_sweep_spec(p)
    msg = str(err.value)
    assert str(p) in msg and f"'{field}'" in msg and hint in msg and "Fix:" in msg, msg


def test_missing_tuned_gain_sets_name_the_entry(tmp_path):
    from lct_opt.model.params import load_model

    _write(tmp_path, "base.toml", BASE)
    (tmp_path / "gains").mkdir()
    spec = SPEC.replace(
        'controllers = ["p", "p+lqrdob"]',
        '[[controllers]]\ncontroller = "p+lqrdob"\ngains = "tuned"\ngains_dir = "gains"\n',
    )
    # TOML: the array of tables must come after the root keys; move it to the end
    head, _, rest = spec.partition("[sweep]")
    p = _write(tmp_path, "tuned.toml", "[sweep]" + rest + "\n" + head)
    with pytest.raises(ConfigError) as err:
        plan_cells(load_sweep_spec(p), load_model())
    msg = str(err.value)
    assert "'controllers[0].gains'" in msg and "v10-a2.json" in msg and "lct-opt tune" in msg


def test_tuned_source_takes_the_nearest_paper_case(tmp_path):
    from lct_opt.controllers.gains import GainSet
    from lct_opt.model.params import load_model
    from lct_opt.studies.sweep.keys import PAPER_POINTS
    from lct_opt.studies.sweep.plan import nearest_paper_scenario
    from lct_opt.tuning.gainfile import Scores, make_gainset

    model = load_model()
    lam = {}
    for k, (v, a) in enumerate(PAPER_POINTS):
        name = f"v{v:g}-a{a:g}"
        lam[name] = 0.001 * (k + 1)  # s; a different value per case, to see which was taken
        one = Scores((0,), {name: (1.0,)})
        gs = make_gainset(
            controller="p+lqrdob",
            gains=GainSet(lam=lam[name]),
            model=model,
            scenarios=[name],
            dt=1e-3,
            feedback=None,
            train=one,
            heldout=one,
            baseline_gains=GainSet(),
            baseline_train=one,
            baseline_heldout=one,
        )
        gs.write(tmp_path / "gains" / f"{name}.json")
    _write(tmp_path, "base.toml", BASE)
    head, _, rest = SPEC.partition("[sweep]")
    entry = '[[controllers]]\ncontroller = "p+lqrdob"\ngains = "tuned"\ngains_dir = "gains"\n'
    p = _write(tmp_path, "tuned.toml", "[sweep]" + rest + "\n" + entry)
    planned = [q for q in plan_cells(load_sweep_spec(p), model) if q.cell.kind == "grid"]
    got = {(q.cell.mean_speed, q.cell.gust_amplitude): q.resolved.scenario for q in planned}
    # (10, 8) is 2 m/s from both v10-a6 and v10-a10: ties go to the stronger wind
    assert got == {
        (10.0, 2.0): "v10-a2",
        (20.0, 2.0): "v20-a2",
        (10.0, 8.0): "v10-a10",
        (20.0, 8.0): "v20-a10",
    }
    assert all(q.gains.lam == lam[q.resolved.scenario] for q in planned)
    assert nearest_paper_scenario(12.4, 4.1) == "v10-a6"


TUNE = """\
[tune]
controller = "p+lqrdob"
train_seeds = [0]
heldout_seeds = [100]
[params.lam]
lower = 5.0e-4
upper = 0.2
[params.delta_h]
lower = 0.01
upper = 0.5
[optimizer]
method = "cma"
global_evals = 6
popsize = 3
ipopt_iter = 0
"""

RETUNE = """\
[sweep]
base_scenario = "base.toml"
seeds = 2
[grid]
mean_speed = [15.0]
gust_amplitude = [6.0]
[[controllers]]
controller = "p+lqrdob"
retune = true
tuning_spec = "tune.toml"
"""


def test_retune_hook_tunes_then_scores_and_caches(tmp_path):
    _write(tmp_path, "base.toml", BASE)
    _write(tmp_path, "tune.toml", TUNE)
    spec = load_sweep_spec(_write(tmp_path, "retune.toml", RETUNE))
    opts = SweepOptions(ExecutorOptions("serial"))
    res = run_sweep(spec, tmp_path / "out", opts)
    (cell,) = res.cells
    tuned = cell.retuned["params"]
    assert tuned["lam"] != 0.002 and tuned["delta_h"] != 0.1  # moved off the default set
    assert cell.retuned["gainset"]["schema"] == "lct-opt/gainset"
    assert res.document.cells[0].retuned == tuned
    assert run_sweep(spec, tmp_path / "out", opts).stats.cells_cached == 1


def test_dask_without_the_extra_names_it(spec_file, tmp_path, monkeypatch):
    from lct_opt.parallel.executors import MissingExtraError

    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import now fails
    with pytest.raises(MissingExtraError, match=r"\[dask\]"):
        run_sweep(load_sweep_spec(spec_file), tmp_path, SweepOptions(ExecutorOptions("dask")))


def test_report_from_saved_results_only(serial):
    files = write_report(serial.out)
    page = files.html.read_text(encoding="utf-8")
    assert page.count("data:image/png;base64,") == len(files.figures) >= 4
    assert "http://" not in page.replace("http://www.w3.org", "") and "https://" not in page
    assert "<link" not in page and "<script" not in page
    assert "diverged" in page and serial.document.provenance.model_hash in page
    rows = (serial.out / "cells.csv").read_text().splitlines()
    assert len(rows) == N_CELLS + 1
    div = [r for r in rows if ",R,100.0," in r]
    assert len(div) == 1 and ",True," in div[0] and ",,," in div[0]  # no number for diverged
    assert files.markdown.exists() and all(f.exists() for f in files.figures)


def test_cli_handlers_resume_and_rerender(serial, spec_file, capsys):
    ap = argparse.ArgumentParser()
    add_sweep_commands(ap.add_subparsers(dest="command", required=True))
    args = ap.parse_args(
        [
            "sweep",
            str(spec_file),
            "--out",
            str(serial.out),
            "--executor",
            "serial",
            "--json",
            "--keep-allocator",
        ]
    )
    assert args.keep_allocator
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cells_cached"] == N_CELLS and out["cells_computed"] == 0
    args = ap.parse_args(["report", str(serial.out)])
    assert args.func(args) == 0
    assert "report:" in capsys.readouterr().out


def test_importing_the_sweep_does_not_import_dask():
    code = (
        "import sys, lct_opt.studies.sweep, lct_opt.report.sweep, lct_opt.cli.sweep; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_sampling_table_runs_the_sampled_controller(spec_file, serial, tmp_path):
    """[sampling] puts a slower controller in every cell; ideal keeps the cache keys."""
    text = spec_file.read_text().split("[[param_sweeps]]")[0]
    _write(tmp_path, "base.toml", BASE)
    ideal = load_sweep_spec(_write(tmp_path, "ideal.toml", text))
    slow = load_sweep_spec(_write(tmp_path, "slow.toml", text + "\n[sampling]\nrate_hz = 500.0\n"))
    from lct_opt import load_model

    model = load_model()
    k_ideal = {p.key for p in plan_cells(ideal, model)}
    assert k_ideal <= {c.key for c in serial.cells}  # unchanged by the new table
    assert not k_ideal & {p.key for p in plan_cells(slow, model)}
    res = run_sweep(slow, tmp_path / "out", SweepOptions(ExecutorOptions("serial")))

    def where(c):
        return (c.cell.controller, c.cell.mean_speed, c.cell.gust_amplitude)

    base = {where(c): c for c in serial.cells if c.cell.kind == "grid"}
    changed = [c for c in res.cells if c.rms_arcsec != base[where(c)].rms_arcsec]
    assert changed  # a 500 Hz controller scores differently from the 1 kHz one
    bad = _write(tmp_path, "bad.toml", text + "\n[sampling]\nrate_hz = 300.0\n")
    with pytest.raises(ConfigError, match="sampling.rate_hz"):
        load_sweep_spec(bad)
