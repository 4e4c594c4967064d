"""The embedded study and report: quantisation and the differenced rate apart, the unstable
rates explained, and agreement with export-c's refusal.

Reference for the gains: the H-inf+LQR-DOB set tuned for v15-a6 (results/gains/v15-a6.json,
rounded here); with it the ideal-rate loop at 200 Hz has a 12.8 Hz mode outside the unit
circle while the differenced rate keeps it inside (measured with
:func:`lct_opt.loop.simulator.linear_spectral_radius`, which the export checks use too).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lct_opt.controllers.gains import GainSet
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.structure import Sampling
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario
from lct_opt.report.embedded import CHATTER_MARK, embedded_markdown, write_embedded
from lct_opt.studies.embedded import EmbeddedCell, embedded_grid, load_embedded
from lct_opt.studies.export_c import ExportError, sampled_at_rate
from lct_opt.tuning.gainfile import Scores, make_gainset

TUNED = GainSet(L2=9.5571e6, lam=0.011929, R=5.6053e9, k_b=4.0, k_f=1.0013, delta_h=0.16512, Q=15.0)
"""H-inf+LQR-DOB gains like the ones tuned for v15-a6 (see the module docstring)."""


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def gainset(model, tmp_path_factory):
    setup = setup_controller("hinf+lqrdob", TUNED, model=model)
    scores = Scores((100, 101), {"v15-a6": (math.nan, math.nan)})
    gs = make_gainset(
        controller="hinf+lqrdob",
        gains=TUNED,
        model=model,
        scenarios=["v15-a6"],
        dt=1e-3,
        feedback=setup.hinf,
        train=scores,
        heldout=scores,
        baseline_gains=GainSet(),
        baseline_train=scores,
        baseline_heldout=scores,
    )
    return gs.write(tmp_path_factory.mktemp("gains") / "v15-a6.json")


def test_ideal_rate_unstable_at_200_hz_where_the_differenced_rate_is_not(model, gainset):
    seen = []
    cells = embedded_grid(
        [gainset],
        model,
        2,
        rates=(200.0,),
        bits=(0,),
        progress=lambda *a: seen.append(a),
    )
    assert seen == [("v15-a6", 0, 2), ("v15-a6", 1, 2), ("v15-a6", 2, 2)]
    ideal, diff = cells
    assert not ideal.diff_velocity and diff.diff_velocity
    assert ideal.status.startswith("unstable: linear") and math.isnan(ideal.rms_arcsec)
    assert ideal.loop_spectral_radius > 1.0 and 12.0 < ideal.loop_mode_hz < 14.0
    assert math.isnan(ideal.fine_fraction)  # not simulated
    assert diff.status == "ok" and diff.loop_spectral_radius < 1.0
    assert diff.fine_fraction == pytest.approx(1.0) and diff.rms_arcsec < 3.0
    assert not diff.chatters
    # export-c's check is the same linear loop: it refuses the ideal rate, takes the other
    sc = load_scenario("v15-a6")
    with pytest.raises(ExportError, match="200 Hz is unstable"):
        sampled_at_rate(setup_controller("hinf+lqrdob", TUNED, model=model), model, sc, 200.0)
    smp = Sampling.at_rate(1000.0, sc.dt, diff_velocity=True)
    setup = setup_controller("hinf+lqrdob", TUNED, None, smp, model=model)
    at = sampled_at_rate(setup, model, sc, 200.0)
    assert at.loop_spectral_radius == pytest.approx(diff.loop_spectral_radius, rel=1e-12)


def _cell(rate, bits, diff, rms, status="ok", fine=1.0, rho=0.99, hz=0.0):
    return EmbeddedCell(
        "gs", "v15-a6", "hinf+lqrdob", rate, bits, diff, rms, status, (100,), rho, hz, fine, 0.1
    )


def test_report_separates_quantisation_from_the_differenced_rate(model, tmp_path):
    cells = [
        _cell(1000.0, 0, False, 2.5),
        _cell(1000.0, 20, False, 10.0),
        _cell(250.0, 0, False, math.nan, "unstable: linear loop", rho=1.003, hz=12.8),
        _cell(250.0, 20, False, math.nan, "unstable: linear loop", rho=1.003, hz=12.8),
        _cell(1000.0, 0, True, 2.2),
        _cell(1000.0, 20, True, 10.4),
        _cell(250.0, 0, True, 99.6, fine=0.46),
        _cell(250.0, 20, True, 79.4, fine=0.59),
    ]
    md = embedded_markdown(cells, model)
    quant = md.split("### Quantisation alone")[1].split("###")[0]
    diffd = md.split("### Differenced antenna rate")[1].split("##")[0]
    assert "| 250 Hz | unstable | unstable |" in quant
    assert "| 1000 Hz | 2.500 | 10.000 |" in quant
    assert "| exact angles | 20 bit |" in diffd
    assert f"99.600 {CHATTER_MARK} (fine 46 %)" in diffd
    # the explanation uses the cells' own numbers
    assert "250 Hz with the ideal antenna rate: unstable" in md and "1.003" in md
    assert "12.8 Hz mode" in md and "--diff-velocity" in md
    assert "The switch chatters** (2 cells)" in md and "46-59 %" in md
    files = write_embedded(cells, tmp_path, model)
    assert (tmp_path / "rate_resolution.png").read_bytes()[:4] == b"\x89PNG"
    back = load_embedded(tmp_path / "rate_resolution.json")
    assert [(c.rate_hz, c.bits, c.diff_velocity, c.status) for c in back] == [
        (c.rate_hz, c.bits, c.diff_velocity, c.status) for c in cells
    ]
    np.testing.assert_array_equal([c.rms_arcsec for c in back], [c.rms_arcsec for c in cells])
    assert len(files) == 4
