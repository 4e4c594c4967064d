"""Every bad input of the hardening review ends in a clear refusal that names the file (or the
option), the field and the fix: gain sets, specs, the model, scenarios, wind records and the
command line. One test per case of the review's lists, in their order."""

from __future__ import annotations

import json
import math
import socket
from pathlib import Path

import pytest
import valid_files

from lct_opt.cli import main as cli_main
from lct_opt.cli.common import EXIT_TOO_BIG, EXIT_USAGE
from lct_opt.controllers.gains import load_gains
from lct_opt.io.errors import ConfigError
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario
from lct_opt.tuning.gainfile import load_gainset
from lct_opt.tuning.objective import TuningObjective
from lct_opt.tuning.spec import load_tuning_spec


@pytest.fixture(scope="module")
def model():
    return load_model()


def _refused(exc: pytest.ExceptionInfo, path: Path, field: str) -> None:
    msg = str(exc.value)
    assert str(path) in msg, msg
    assert f"field '{field}'" in msg, msg
    assert "Fix:" in msg, msg


def _write_json(tmp_path: Path, doc, name: str = "set.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


# ------------------------------------------------------------------------ gain-set JSON


def _drop(*keys):
    def edit(d):
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]

    return edit


def _set(value, *keys):
    def edit(d):
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return edit


def _first(value, *keys):
    def edit(d):
        for k in keys:
            d = d[k]
        row = d[0] if isinstance(d[0], list) else d
        row[0] = value

    return edit


GAINSET_CASES = [
    ("missing controller", _drop("controller"), "controller"),
    ("missing B", _drop("feedback", "B"), "feedback.B"),
    ("missing objective", _drop("objective"), "objective"),
    ("matrix as a string", _set("[[1, 2]]", "feedback", "A"), "feedback.A"),
    ("matrix of the wrong shape", _set([[1.0, 2.0]], "feedback", "B"), "feedback.B"),
    ("NaN in a matrix", _first(math.nan, "feedback", "A"), "feedback.A"),
    ("Infinity in a matrix", _first(math.inf, "feedback", "C"), "feedback.C"),
    ('bumpless: "yes"', _set("yes", "params", "bumpless", "value"), "params.bumpless"),
    ("sampling.every = 0", _set(0, "sampling", "every"), "sampling"),
    ("an extra top-level field", _set(1, "comment"), "comment"),
    ("tampered lqr_dob.K1", _first(99.0, "lqr_dob", "K1"), "lqr_dob.K1"),
    ("feedback: null", _set(None, "feedback"), "feedback"),
    ("a gain of 1e300", _set(1e300, "params", "L2", "value"), "params.L2"),
]


@pytest.mark.parametrize(
    ("what", "edit", "field"), GAINSET_CASES, ids=[c[0] for c in GAINSET_CASES]
)
def test_bad_gain_set_is_refused(tmp_path, model, what, edit, field):
    doc = valid_files.gainset_doc()
    edit(doc)
    p = tmp_path / "set.json"
    p.write_text(json.dumps(doc))  # Python's json writes NaN and Infinity tokens
    with pytest.raises(ConfigError) as err:
        load_gainset(p, model)
    _refused(err, p, field)


def test_the_valid_gain_set_loads(tmp_path, model):
    p = _write_json(tmp_path, valid_files.gainset_doc())
    assert load_gainset(p, model).controller == "hinf+lqrdob"


@pytest.mark.parametrize(
    ("what", "data", "field"),
    [
        ("a document that is a list", b"[1, 2, 3]", "<root>"),
        ("a binary file", bytes(range(256)), "<syntax>"),
    ],
)
def test_non_document_gain_set_is_refused_by_the_cli(tmp_path, capsys, what, data, field):
    p = tmp_path / "set.json"
    p.write_bytes(data)
    assert cli_main.main(["simulate", "--gains", str(p)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert str(p) in err and f"field '{field}'" in err and "Fix:" in err


# -------------------------------------------------------------------------------- CLI


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--runs", "0"],
        ["simulate", "--runs", "-1"],
        ["compare", "--seeds", "5-3"],
        ["simulate", "--delay", "100000"],
        ["simulate", "--seed", "-3"],
        ["simulate", "--rate", "nan"],
    ],
    ids=lambda a: " ".join(a),
)
def test_bad_option_values_are_refused_by_the_parser(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli_main.main(argv)
    assert exc.value.code == EXIT_USAGE
    err = capsys.readouterr().err
    assert argv[1] in err and "Traceback" not in err


def test_delay_limit_is_named(capsys):
    with pytest.raises(SystemExit):
        cli_main.main(["simulate", "--delay", "100000"])
    assert "above the delay limit of 100" in capsys.readouterr().err


def test_rate_that_does_not_divide_the_plant_rate_is_refused(capsys):
    assert cli_main.main(["simulate", "--rate", "300"]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "--rate" in err and "Traceback" not in err


def test_gains_pointing_at_a_folder_is_refused(tmp_path, capsys):
    assert cli_main.main(["simulate", "--gains", str(tmp_path)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert str(tmp_path) in err and "is a folder" in err and "Fix:" in err


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_cluster_is_a_clear_error_after_the_timeout(tmp_path, capsys):
    pytest.importorskip("distributed")
    addr = f"tcp://127.0.0.1:{_closed_port()}"
    argv = ["sweep", "envelope", "--cluster", addr, "--insecure", "--connect-timeout", "1"]
    assert cli_main.main([*argv, "--out", str(tmp_path / "sw")]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert f"--cluster {addr}: cannot connect within 1 s" in err and "Fix:" in err


def test_plain_tcp_cluster_needs_insecure(tmp_path, capsys):
    argv = ["sweep", "envelope", "--cluster", "tcp://127.0.0.1:8786", "--out", str(tmp_path)]
    assert cli_main.main(argv) == EXIT_USAGE
    assert "--insecure" in capsys.readouterr().err


def test_too_many_runs_are_refused_before_allocating(capsys):
    assert cli_main.main(["simulate", "--controller", "p", "--runs", "100000"]) == EXIT_TOO_BIG
    err = capsys.readouterr().err
    assert "100000 run(s) x 20000 steps" in err and "GiB" in err and "--max-memory" in err


def test_long_horizon_is_refused_before_allocating(tmp_path, capsys):
    text = valid_files.shipped_text("scenario", "v15-a6").replace(
        "horizon = 20.0", "horizon = 80000.0"
    )
    p = tmp_path / "long.toml"
    p.write_text(text.replace("window_end = 20.0", "window_end = 80000.0"))
    argv = ["--max-memory", "2", "simulate", "--controller", "p", "--scenario", str(p)]
    assert cli_main.main([*argv, "--runs", "4"]) == EXIT_TOO_BIG
    assert "4 run(s) x 80000000 steps" in capsys.readouterr().err


# ------------------------------------------------------------------- specs and model


def _edited(tmp_path: Path, kind: str, name: str, old: str, new: str) -> Path:
    text = valid_files.shipped_text(kind, name)
    assert old in text, old
    p = tmp_path / f"{name}_bad.toml"
    p.write_text(text.replace(old, new, 1))
    return p


SCENARIO_CASES = [
    ("mean_speed = 1e300", "mean_speed = 15.0", "mean_speed = 1e300", "wind.mean_speed"),
    ("horizon = 1e7 s", "horizon = 20.0", "horizon = 1e7", "simulation.horizon"),
    ("a traversal name", 'name = "v15-a6"', 'name = "../../evil"', "name"),
]


@pytest.mark.parametrize(
    ("what", "old", "new", "field"), SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES]
)
def test_bad_scenario_is_refused(tmp_path, what, old, new, field):
    p = _edited(tmp_path, "scenario", "v15-a6", old, new)
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    _refused(err, p, field)


SPEC_CASES = [
    ("popsize = 1", "popsize = 12", "popsize = 1", "optimizer.popsize"),
    ("optimizer.seed = 0", "seed = 1", "seed = 0", "optimizer.seed"),
    (
        "repeated train_seeds",
        "train_seeds = [0, 1, 2, 3]",
        "train_seeds = [0, 1, 1, 3]",
        "tune.train_seeds",
    ),
]


@pytest.mark.parametrize(
    ("what", "old", "new", "field"), SPEC_CASES, ids=[c[0] for c in SPEC_CASES]
)
def test_bad_tuning_spec_is_refused(tmp_path, what, old, new, field):
    p = _edited(tmp_path, "tuning", "dob_cpc", old, new)
    with pytest.raises(ConfigError) as err:
        load_tuning_spec(p)
    _refused(err, p, field)


def _spec_with(tmp_path: Path, extra: str = "", bounds: str = "") -> Path:
    text = (
        '[tune]\ncontroller = "p+lqrdob"\ntrain_seeds = [0]\nheldout_seeds = [100]\n'
        f"[params.L2]\nlower = 8.0e4\nupper = {bounds or '9.6e6'}\n"
        '[optimizer]\nmethod = "cma"\nglobal_evals = 4\npopsize = 2\nseed = 3\n' + extra
    )
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


def test_upper_bound_of_1e300_is_refused(tmp_path):
    p = _spec_with(tmp_path, bounds="1e300")
    with pytest.raises(ConfigError) as err:
        load_tuning_spec(p)
    _refused(err, p, "params.L2.upper")
    assert "plausible range" in str(err.value)


def test_rate_that_does_not_divide_the_plant_rate_in_a_tuning_spec_is_refused(tmp_path, model):
    p = _spec_with(tmp_path, extra="[sampling]\nrate_hz = 300\n")
    spec = load_tuning_spec(p)
    with pytest.raises(ConfigError) as err:
        TuningObjective(spec, [load_scenario("v15-a6")], model, load_gains())
    _refused(err, p, "sampling.rate_hz")


def test_bounds_that_exclude_the_start_value_are_refused(tmp_path, model):
    p = _spec_with(tmp_path).read_text().replace("lower = 8.0e4", "lower = 1.0e6")
    path = tmp_path / "spec2.toml"
    path.write_text(p)
    spec = load_tuning_spec(path)  # L2 of the default gain set is 321120 N m s/rad
    with pytest.raises(ConfigError) as err:
        TuningObjective(spec, [load_scenario("v15-a6")], model, load_gains())
    _refused(err, path, "params.L2")
    assert "321120" in str(err.value)


@pytest.mark.parametrize("value", ["1e-300", "1e300"])
def test_implausible_inertia_is_refused(tmp_path, value):
    p = _edited(tmp_path, "model", "lct_azimuth", "value = 160560.0", f"value = {value}")
    with pytest.raises(ConfigError) as err:
        load_model(p, calibration=False)
    _refused(err, p, "plant.J_A.value")
    assert "plausible range" in str(err.value)


def test_model_entry_may_state_its_own_range(tmp_path):
    p = _edited(
        tmp_path, "model", "lct_azimuth", "value = 160560.0", "value = 2e10\nplausible = [1, 1e11]"
    )
    assert load_model(p, calibration=False).plant.J_A == 2e10


# ------------------------------------------------------------------------ wind records


def test_wind_record_in_milliseconds_is_refused(tmp_path, capsys):
    """A 100 Hz anemometer record of 25 s with its time in milliseconds: read as seconds,
    three samples (t = 0, 10, 20) would cover the 20 s run."""
    p = tmp_path / "wind_ms.csv"
    p.write_text("t,v\n" + "".join(f"{10 * k},{15.0 + 0.01 * (k % 7)}\n" for k in range(2501)))
    assert cli_main.main(["simulate", "--controller", "p", "--wind-file", str(p)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert str(p) in err and "field 't'" in err and "milliseconds" in err and "Fix:" in err


def test_wind_record_in_seconds_replays(tmp_path, capsys):
    p = tmp_path / "wind.csv"
    p.write_text(valid_files.wind_csv())
    assert cli_main.main(["simulate", "--controller", "p", "--wind-file", str(p), "--json"]) == 0


# ------------------------------------------------------------------- strict JSON output


def test_diverging_run_prints_strict_json_with_a_reason(tmp_path, capsys):
    """A P loop with 1e4 V/deg diverges: its RMS is null (not a bare NaN token) and the
    document says why."""
    gains = tmp_path / "k_p_high.toml"
    gains.write_text("[gains]\nK_p = 1.0e4\n")
    code = cli_main.main(["simulate", "--controller", "p", "--json", "--gains", str(gains)])
    out = capsys.readouterr().out
    doc = json.loads(out, parse_constant=lambda c: pytest.fail(f"bare {c} token in --json"))
    assert code == 3 and doc["diverged"] is True
    assert doc["rms_arcsec"] is None and doc["diverge_reason"]


# ------------------------------------------------------------------- paths themselves


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--scenario", "é" * 300],
        ["simulate", "--gains", "x" * 5000 + ".json"],
        ["simulate", "--controller", "hinf", "--hinf", "y" * 5000 + ".json"],
        ["simulate", "--wind-file", "."],
        ["tune", "--spec", "z" * 300],
    ],
    ids=["long name", "long gains path", "long hinf path", "wind file is a folder", "long spec"],
)
def test_unreadable_paths_are_refused_cleanly(argv, capsys):
    """A name too long for the file system, or a folder where a file is wanted, is a bad
    input (status 2), never an internal error."""
    assert cli_main.main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "internal error" not in err and "Fix:" in err
