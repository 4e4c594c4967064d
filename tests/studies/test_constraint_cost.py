"""The constraint-cost study on one scenario: a constrained set against its free twin.

References: the sets' own recorded figures (the nominal modulus margin the tuning checked,
the simulated RMS on the same seeds) and invariants (rates in [0, 1]); the Monte Carlo runs
on 4 plants of the shipped robustness spec.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from lct_opt.io.errors import ConfigError
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario
from lct_opt.report.constraint_cost import write_constraint_cost
from lct_opt.studies.constraint_cost import run_constraint_cost
from lct_opt.tuning.run import tune
from lct_opt.tuning.spec import load_tuning_spec
from tests.tuning.test_constraints import SMALL


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    model = load_model(calibration=False)
    root = tmp_path_factory.mktemp("sets")
    (root / "spec.toml").write_text(SMALL)
    spec = load_tuning_spec(root / "spec.toml")
    sc = load_scenario("v15-a6")
    for name, sp in (("robust", spec), ("free", dataclasses.replace(spec, constraints=None))):
        gs, _ = tune(sc, sp, model)
        gs.write(root / name / "v15-a6.json")
    return model, root


def test_constraint_cost_table(folders, tmp_path):
    model, root = folders
    study = run_constraint_cost(
        root / "robust", root / "free", model, n_samples=4, seeds=(100, 101)
    )
    (row,) = study.rows
    c, u = row.constrained, row.unconstrained
    assert row.scenario == "v15-a6" and study.samples == 4 and study.robust_seed == 20250
    assert c.modulus_margin >= 0.5 and c.active == ("modulus_margin",) and u.active == ()
    assert c.ensemble_seed == 1 and u.ensemble_seed is None
    recorded = json.loads((root / "robust" / "v15-a6.json").read_text())
    rep = recorded["provenance"]["constraints"]["report"]
    assert c.modulus_margin == pytest.approx(rep["plants"][0]["modulus_margin"], rel=1e-12)
    assert row.cost_pct == pytest.approx(100 * (c.heldout_rms / u.heldout_rms - 1))
    for s in (c, u):
        assert 0.0 <= s.pass_rate <= 1.0 and 0.0 <= s.stable_fraction <= 1.0
    files = write_constraint_cost(study, tmp_path)
    md = files[0].read_text()
    assert "| v15-a6 |" in md and f"{c.modulus_margin:.3f}" in md
    assert len(files[1].read_text().splitlines()) == 2


def test_a_set_tuned_on_the_monte_carlo_plants_is_refused(folders, tmp_path):
    model, root = folders
    doc = json.loads((root / "robust" / "v15-a6.json").read_text())
    doc["provenance"]["constraints"]["ensemble"]["seed"] = 20250  # the Monte Carlo's seed
    (tmp_path / "robust").mkdir()
    (tmp_path / "robust" / "v15-a6.json").write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="Monte Carlo"):
        run_constraint_cost(tmp_path / "robust", root / "free", model, n_samples=2, seeds=(100,))
