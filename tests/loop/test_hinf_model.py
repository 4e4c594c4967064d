"""The H-inf controller follows the model: synthesised for the loaded plant, cached by its
hash, and a controller designed for another plant refused wherever it comes from.

The other model is the shipped model file with one plant value changed (K_amp 20 -> 25 V/V);
the invariant is the plant hash every controller file records in ``designed_for``
(lct_opt.synth.synthesize) and that lct_opt.loop.setup.check_designed_for compares.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from lct_opt.cli import main as cli_main
from lct_opt.cli.common import EXIT_OK, EXIT_USAGE
from lct_opt.controllers.feedback import load_controller
from lct_opt.io.errors import ConfigError
from lct_opt.io.resources import data_file
from lct_opt.loop.setup import DEFAULT_HINF_FILE, hinf_cache_file, setup_controller
from lct_opt.model.params import load_model

K_AMP_OTHER = 25.0
"""K_amp of the other model, V/V (the shipped model has 20)."""


def _other_model_file(tmp_path):
    """The shipped model file with [plant.K_amp] value = 25.0."""
    text = data_file("model", "lct_azimuth").read_text()
    head, sep, tail = text.partition("[plant.K_amp]")
    assert sep, "the shipped model file names [plant.K_amp]"
    block, nxt, rest = tail.partition("\n[")
    assert block.count("value = 20.0") == 1
    path = tmp_path / "other_model.toml"
    path.write_text(
        head + sep + block.replace("value = 20.0", f"value = {K_AMP_OTHER}") + nxt + rest
    )
    return path


@pytest.fixture
def other(tmp_path, monkeypatch):
    """(path, model) of the other model, with the user cache in a temporary folder."""
    monkeypatch.setenv("LCT_OPT_CACHE", str(tmp_path / "cache"))
    path = _other_model_file(tmp_path)
    model = load_model(path)
    assert model.plant.K_amp == K_AMP_OTHER
    assert model.plant.hash != load_model().plant.hash
    return path, model


def test_synth_with_model_designs_for_that_plant(other, tmp_path, capsys):
    path, model = other
    out = tmp_path / "k_other.json"
    assert cli_main.main(["synth", "--model", str(path), "--out", str(out), "--json"]) == EXIT_OK
    doc = json.loads(capsys.readouterr().out)
    assert doc["designed_for"]["plant_hash"] == model.plant.hash
    K = load_controller(out)
    shipped = load_controller(DEFAULT_HINF_FILE)
    assert K.designed_for["plant_hash"] == model.plant.hash
    assert shipped.designed_for["plant_hash"] == load_model().plant.hash
    assert K.A.shape == shipped.A.shape
    assert not np.allclose(K.C, shipped.C, rtol=1e-3)  # another plant, another controller
    assert str(tmp_path) not in out.read_text()  # no absolute path in the file
    # and that file is accepted for that model
    setup = setup_controller("hinf", hinf=out, model=model)
    assert np.array_equal(setup.hinf.A, K.A)


def test_default_hinf_is_synthesised_for_the_model_and_cached(other, tmp_path, caplog):
    path, model = other
    cached = hinf_cache_file(model.plant)
    assert cached.is_relative_to(tmp_path / "cache") and not cached.exists()
    with caplog.at_level(logging.WARNING, logger="lct_opt"):
        first = setup_controller("hinf", model=model)
    assert cached.is_file()
    assert "synthesising one for this model's plant" in caplog.text
    assert first.hinf.designed_for["plant_hash"] == model.plant.hash
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="lct_opt"):
        again = setup_controller("hinf+lqrdob", model=model)
    assert caplog.text == ""  # read from the cache, not synthesised again
    assert np.array_equal(again.hinf.A, first.hinf.A) and np.array_equal(again.hinf.C, first.hinf.C)
    shipped = setup_controller("hinf", model=load_model())
    assert shipped.hinf.designed_for["plant_hash"] == load_model().plant.hash
    assert not np.allclose(first.hinf.C, shipped.hinf.C, rtol=1e-3)


def test_cli_with_model_uses_the_controller_designed_for_it(other, capsys):
    # `analyze rms --model M` without --hinf runs the controller synthesised for M: its exact
    # RMS is the library's for setup_controller("hinf", model=M), not the shipped one's.
    from lct_opt.analysis.stationary import stationary_rms
    from lct_opt.model.scenario import load_scenario

    path, model = other
    argv = ["analyze", "rms", "--model", str(path), "--controller", "hinf", "--json"]
    assert cli_main.main(argv) == EXIT_OK
    got = json.loads(capsys.readouterr().out)["rms_arcsec"]
    sc = load_scenario("v15-a6")
    want = stationary_rms(setup_controller("hinf", model=model), model, sc).rms_arcsec
    assert got == want
    shipped_K = stationary_rms(
        setup_controller("hinf", hinf=load_controller(DEFAULT_HINF_FILE)), model, sc
    ).rms_arcsec
    assert got != shipped_K


def _refused(exc: ConfigError, path) -> None:
    assert exc.field == "designed_for.plant_hash"
    assert str(path) in str(exc) and "lct-opt synth --model" in str(exc)


def test_controller_file_for_another_plant_is_refused(other):
    _, model = other
    with pytest.raises(ConfigError) as info:
        setup_controller("hinf", hinf=DEFAULT_HINF_FILE, model=model)
    _refused(info.value, DEFAULT_HINF_FILE)
    # a controller object carries its designed_for too (a tuned set's feedback block)
    with pytest.raises(ConfigError) as info:
        setup_controller("hinf+lqrdob", hinf=load_controller(DEFAULT_HINF_FILE), model=model)
    assert info.value.field == "designed_for.plant_hash"


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "--controller", "hinf"],
        ["analyze", "rms", "--controller", "hinf"],
        ["analyze", "freq", "--controller", "hinf+lqrdob"],
        ["export-c", "--controller", "hinf", "--rate", "1000"],
    ],
)
def test_cli_refuses_hinf_file_for_another_plant(other, command, capsys, tmp_path):
    path, _ = other
    argv = [*command, "--model", str(path), "--hinf", str(DEFAULT_HINF_FILE)]
    if command[0] == "export-c":
        argv += ["--out", str(tmp_path / "never")]
    assert cli_main.main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "designed_for.plant_hash" in err and DEFAULT_HINF_FILE.name in err
    assert not (tmp_path / "never").exists()
