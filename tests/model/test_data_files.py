"""Bad data files give errors that name the file and the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from lct_opt.controllers.gains import load_gains
from lct_opt.io.errors import ConfigError
from lct_opt.io.resources import data_file
from lct_opt.model.params import DEFAULT_MODEL_FILE, load_model
from lct_opt.model.scenario import list_scenarios, load_scenario

GOOD = data_file("scenario", "v15-a6").read_text()


def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_nine_scenarios_load():
    names = list_scenarios()
    assert names == [f"v{v}-a{a}" for v in (10, 15, 20) for a in (2, 6, 10)]
    for n in names:
        sc = load_scenario(n)
        v, a = (float(x[1:]) for x in n.split("-"))
        assert (sc.mean_speed, sc.gust_amplitude) == (v, a)  # seed §4.1 grid
        assert sc.window == (10.0, 20.0)  # seed §4.2
        assert sc.n_steps == 20000


@pytest.mark.parametrize(
    ("old", "new", "field", "hint"),
    [
        ("mean_speed = 15.0", "mean_speed = -15.0", "wind.mean_speed", ">= 0"),
        ("mean_speed = 15.0", 'mean_speed = "fast"', "wind.mean_speed", "number"),
        ("seed = 1005", "seed = 1.5", "wind.seed", "integer"),
        ("dt = 0.001", "dt = 0.0", "simulation.dt", "> 0"),
        ("window_start = 10.0", "window_start = 25.0", "score.window_end", "after"),
        ("window_end = 20.0", "window_end = 30.0", "score.window_end", "horizon"),
        ('gust_scaling = "realization"', 'gust_scaling = "loud"', "wind.gust_scaling", "one of"),
        ("[score]", "[score]\nwindow_mid = 3", "score.window_mid", "unknown"),
    ],
)
def test_bad_scenario_names_file_and_field(tmp_path, old, new, field, hint):
    assert old in GOOD
    p = _write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    msg = str(err.value)
    assert str(p) in msg and f"'{field}'" in msg and hint in msg and "Fix:" in msg


def test_missing_field_and_syntax(tmp_path):
    p = _write(tmp_path, GOOD.replace("gust_amplitude = 6.0", ""))
    with pytest.raises(ConfigError, match="wind.gust_amplitude"):
        load_scenario(p)
    p = _write(tmp_path, GOOD + "\n[oops", "syntax.toml")
    with pytest.raises(ConfigError, match="syntax.toml.*not valid TOML"):
        load_scenario(p)
    with pytest.raises(ConfigError, match="no scenario named 'v99-a1'.*v10-a2"):
        load_scenario("v99-a1")


def test_bad_model_file(tmp_path):
    text = DEFAULT_MODEL_FILE.read_text()
    p = _write(tmp_path, text.replace("value = 160560.0", "value = -160560.0"))
    with pytest.raises(ConfigError, match=r"plant\.J_A\.value.*> 0"):
        load_model(p)
    p = _write(tmp_path, text.replace('source = "seed §2, Eq. 4: rigid-body damping"', ""))
    with pytest.raises(ConfigError, match=r"plant\.D1\.source.*missing"):
        load_model(p)


def test_bad_gain_file(tmp_path):
    p = _write(tmp_path, "[gains]\nlam = -0.002\n")
    with pytest.raises(ConfigError, match=r"gains\.lam"):
        load_gains(p)
    p = _write(tmp_path, "[gains]\nlamda = 0.002\n")
    with pytest.raises(ConfigError, match=r"gains\.lamda.*unknown field"):
        load_gains(p)


def test_model_sources_all_present():
    m = load_model(calibration=False)
    for name, src in m.sources.items():
        assert src.startswith(("seed", "reconstructed", "literature")), name
