"""The committed constrained gain sets keep what their constraints promise.

``results/gains_robust/`` holds the nine H-inf+LQR-DOB sets tuned under
``dob_cpc_constrained`` (``scripts/make_results.sh``). Their spec bounds the modulus margin
at 0.5 on the nominal plant and a tuning ensemble drawn from seed 1. Checked here, on what
an engineer would run (``lct-opt analyze freq`` and ``lct-opt robust``):

- the nominal modulus margin of every set is at least 0.5;
- a set stays stable on every plant of the shipped robustness spec's Monte Carlo (200
  plants from seed 20250, never used in tuning).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from lct_opt.analysis.frequency import analyze_controller
from lct_opt.analysis.robust import run_robust
from lct_opt.analysis.robust_spec import load_robust_spec
from lct_opt.model.params import load_model
from lct_opt.tuning.sources import load_gain_sources

SETS = Path(__file__).resolve().parents[2] / "results" / "gains_robust"
SCENARIOS = (
    "v10-a2",
    "v10-a6",
    "v10-a10",
    "v15-a2",
    "v15-a6",
    "v15-a10",
    "v20-a2",
    "v20-a6",
    "v20-a10",
)
MODULUS_BOUND = 0.5  # the [constraints.modulus_margin] min of dob_cpc_constrained.toml


@pytest.fixture(scope="module")
def model():
    return load_model()


def _setup(model, scenario: str):
    (src,) = load_gain_sources(model, SETS / f"{scenario}.json")
    return src.setup


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_nominal_modulus_margin_meets_the_bound(model, scenario):
    fa = analyze_controller(_setup(model, scenario), model)
    assert fa.stable
    assert fa.summary()["modulus_margin"] >= MODULUS_BOUND


def test_stable_on_every_monte_carlo_plant(model):
    spec = load_robust_spec(None)
    res = run_robust(_setup(model, "v15-a6"), model, spec, executor=None)
    assert len(res.samples) == 200
    assert res.linear_stable_fraction == 1.0
