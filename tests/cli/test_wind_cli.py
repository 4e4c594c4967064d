"""``lct-opt wind``: the record it writes is what the simulator applies, to the last bit.

The simulator is lct_opt.loop.runs.simulate (wind through wind_torque_batch); the seeded run
is the reference the replayed record must equal exactly (invariant, no tolerance).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from lct_opt.cli import main as cli_main
from lct_opt.cli.common import EXIT_OK, EXIT_USAGE
from lct_opt.loop.runs import simulate, wind_torque_batch
from lct_opt.loop.setup import setup_controller
from lct_opt.model import wind
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario


@pytest.fixture(scope="module")
def model():
    return load_model()


def _write(tmp_path, *extra: str, seed: int = 3) -> tuple[int, object]:
    out = tmp_path / f"wind-{seed}.csv"
    code = cli_main.main(
        ["wind", "--scenario", "v15-a6", "--seed", str(seed), "--out", str(out), *extra]
    )
    return code, out


def test_record_is_the_realisation(tmp_path, model):
    code, out = _write(tmp_path)
    assert code == EXIT_OK
    rec = wind.load_wind_record(out)
    real = wind.realize(load_scenario("v15-a6"), model.wind, 3)
    assert (rec.time_column, rec.speed_column, rec.value_column) == ("t_s", "v_mps", "torque")
    assert np.array_equal(rec.t, np.arange(20000) * 1e-3)
    assert np.array_equal(rec.speed, real.v)  # free stream, before the admittance
    assert np.array_equal(rec.values, real.T_d)  # k_T v_e|v_e|
    assert not np.array_equal(real.v_e, real.v)  # the shipped model has an admittance


@pytest.mark.parametrize("name", ["p", "hinf+lqrdob"])
def test_replayed_record_equals_the_seeded_run_bit_for_bit(tmp_path, model, name):
    code, out = _write(tmp_path)
    assert code == EXIT_OK
    sc = load_scenario("v15-a6")
    setup = setup_controller(name, model=model)
    assert np.array_equal(wind_torque_batch(sc, model, [3], out), wind_torque_batch(sc, model, [3]))
    seeded = simulate(setup, sc, model, [3])
    replayed = simulate(setup, sc, model, [3], wind_file=out)
    assert np.array_equal(replayed.e_arcsec, seeded.e_arcsec)
    assert replayed.scores[0].rms_arcsec == seeded.scores[0].rms_arcsec


def test_simulate_cli_replays_the_record(tmp_path, capsys):
    code, out = _write(tmp_path, seed=5)
    assert code == EXIT_OK
    capsys.readouterr()
    base = ["simulate", "--scenario", "v15-a6", "--controller", "p", "--seed", "5", "--json"]
    assert cli_main.main(base) == EXIT_OK
    seeded = json.loads(capsys.readouterr().out)
    assert cli_main.main([*base, "--wind-file", str(out)]) == EXIT_OK
    replayed = json.loads(capsys.readouterr().out)
    assert replayed["rms_arcsec"] == seeded["rms_arcsec"]
    assert replayed["max_abs_arcsec"] == seeded["max_abs_arcsec"]


def test_duration_sets_the_eq35_horizon(tmp_path, model, capsys):
    # v15-a6 scales each realisation so that (max dv - min dv)/2 = 6 m/s over the horizon
    # (seed Eq. 35); with --duration 30 that holds over the 30 s record.
    code, out = _write(tmp_path, "--duration", "30", "--json")
    assert code == EXIT_OK
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_samples"] == 30000 and doc["duration_s"] == 30.0
    rec = wind.load_wind_record(out)
    assert rec.t.size == 30000 and rec.t[-1] == 29999 * 1e-3
    dv = rec.speed - 15.0
    assert 0.5 * (dv.max() - dv.min()) == pytest.approx(6.0, rel=1e-12)
    real = wind.realize(load_scenario("v15-a6").with_horizon(30.0), model.wind, 3)
    assert np.array_equal(rec.values, real.T_d)


def test_plot_and_spectra(tmp_path, capsys):
    png = tmp_path / "w.png"
    code, _ = _write(tmp_path, "--plot", str(png), "--psd")
    assert code == EXIT_OK
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"plot: {png}" in capsys.readouterr().out


def test_bad_record_names_file_field_and_fix(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,v_mps,torque\n0,15,16000\n0.001,15,fast\n")
    code = cli_main.main(["simulate", "--scenario", "v15-a6", "--wind-file", str(bad)])
    assert code == EXIT_USAGE
    err = capsys.readouterr().err
    assert "bad.csv" in err and "field 'torque'" in err and "line 3" in err
    assert "Fix: write plain decimal numbers" in err


def test_short_record_is_refused_not_padded(tmp_path, capsys):
    code, out = _write(tmp_path, "--duration", "5")
    assert code == EXIT_OK
    capsys.readouterr()
    code = cli_main.main(["simulate", "--scenario", "v15-a6", "--wind-file", str(out)])
    assert code == EXIT_USAGE
    err = capsys.readouterr().err
    assert out.name in err and "field 't_s'" in err and "never padded" in err


def test_duration_not_longer_than_dt_is_refused(tmp_path, capsys):
    code, _ = _write(tmp_path, "--duration", "0.0005")
    assert code == EXIT_USAGE
    assert "--duration" in capsys.readouterr().err
