"""The context a failed H-inf claim gets: its numbers must follow the model it speaks of."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from lct_opt.analysis.frequency import analyze_controller
from lct_opt.loop.setup import setup_controller
from lct_opt.model.params import load_model
from lct_opt.studies.claims import hinf_context


@pytest.fixture(scope="module")
def model():
    return load_model()


def _gain_at_1(text: str) -> float:
    return float(re.search(r"and ([0-9.]+) V/deg at 1 rad/s", text).group(1))


@pytest.mark.parametrize("K_p", [20.0, 50.0])
def test_hinf_gain_is_placed_on_the_right_side_of_K_p(model, K_p):
    # The H-inf controller does not depend on K_p (only the P loop does), so one controller
    # sits above K_p = 20 and below K_p = 50 V/deg at 1 rad/s (its gain there: about 29).
    m = dataclasses.replace(model, K_p=K_p)
    text = hinf_context(m)
    g = _gain_at_1(text)
    assert (g < K_p) == ("below the existing" in text)
    assert (g > K_p) == ("above the existing" in text)
    assert ("rejects the slow wind less" in text) == (g < K_p)


def test_response_ratio_is_the_frequency_analysis_one(model):
    # The ratio quoted at 0.1 rad/s equals |T_d->e| of H-inf over P from analyze_controller
    # on a grid through 0.1 rad/s (same loops, to the 2 digits printed).
    text = hinf_context(model)
    quoted = float(re.search(r"response is ([0-9.]+) times P's at 0.1 rad/s", text).group(1))
    omega = np.array([0.1])
    p = analyze_controller(setup_controller("p", model=model), model, omega=omega)
    h = analyze_controller(setup_controller("hinf", model=model), model, omega=omega)
    assert quoted == pytest.approx(abs(h.Td_to_e[0]) / abs(p.Td_to_e[0]), abs=0.005)


def test_failed_ranking_says_where_the_switch_fell_back_to_p():
    # A made-up grid: H-inf is worse than P only at v20-a10, where its runs spent 19 % of
    # the window in fine tracking (the share compare measures; 1 for P, which has no switch).
    from lct_opt.studies.claims import judge_claims
    from lct_opt.studies.compare import CellResult, ComparisonResult

    scen = ["v15-a6", "v20-a10"]
    rms = {("v15-a6", "p"): 250.0, ("v15-a6", "hinf"): 200.0}
    rms |= {("v20-a10", "p"): 500.0, ("v20-a10", "hinf"): 502.0}
    fine = {("v20-a10", "hinf"): 0.19}
    cells = {
        k: CellResult(k[0], k[1], [v, v], [False, False], fine.get(k, 1.0)) for k, v in rms.items()
    }
    cmp = ComparisonResult(cells, scen, ["p", "hinf"], [100, 101], 0.0)
    (verdict,) = [v for v in judge_claims(cmp) if v.claim.startswith("H-inf beats P")]
    assert not verdict.holds
    assert "19 % (v20-a10)" in verdict.why and "falls back to P" in verdict.why
    assert "v15-a6)" not in verdict.why  # where H-inf wins, nothing is said of the switch
