"""The paper's experiment (seed §4): the grid runs the simulator's own code path; its files."""

from __future__ import annotations

import numpy as np
import pytest

from lct_opt import GainSet, load_model, load_scenario, setup_controller, simulate
from lct_opt.report.compare import table_markdown, write_comparison
from lct_opt.studies.claims import judge_claims
from lct_opt.studies.compare import run_comparison


@pytest.fixture(scope="module")
def model():
    return load_model(calibration=False)


def test_reduced_comparison_same_code_path(model, tmp_path):
    scs = [load_scenario("v10-a2"), load_scenario("v20-a10")]
    cmp = run_comparison(model, GainSet(), seeds=[0, 1], scenarios=scs)
    # The grid's numbers are the simulator's, run by run.
    res = simulate(setup_controller("p+lqrdob", GainSet()), scs[1], model, [0, 1])
    assert cmp.cells[("v20-a10", "p+lqrdob")].rms_arcsec == [s.rms_arcsec for s in res.scores]
    claims = judge_claims(cmp)
    assert any("P+LQR-DOB beats H-inf" in c.claim for c in claims)
    files = write_comparison(cmp, claims, tmp_path)
    assert {f.name for f in files} == {"grid.json", "table.csv", "table.md", "claims.md"}
    md = table_markdown(cmp)
    assert "v20-a10" in md and "±" in md
    assert (tmp_path / "claims.md").read_text().count("## ") == len(claims)
    # The reduction against P is that of runs simulated here, outside the grid.
    rms = {
        c: np.mean(simulate(setup_controller(c, GainSet()), scs[0], model, [0, 1]).rms_arcsec)
        for c in ("p", "p+lqrdob")
    }
    red = cmp.reduction_vs_p("v10-a2", "p+lqrdob")
    assert red == pytest.approx(100 * (1 - rms["p+lqrdob"] / rms["p"]), rel=1e-12)
