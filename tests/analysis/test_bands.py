"""The error variance by frequency band: the bands add up to the exact stationary variance,
one band agrees with an independent brute-force integral, and the admittance scales each
band's variance by chi^2 as the spectrum says.

Sources: the total is lct_opt.analysis.stationary.stationary_rms (a Lyapunov solve, itself
checked against a frequency-domain integral to 1e-8 in tests/analysis/test_stationary.py);
chi^2(f) = 1/(1 + (2 f sqrt(A)/vbar)^(4/3))^2 is Davenport's square plate (spec/model.md),
whose stored fit is within 0.12 dB (lct_opt.model.wind.admittance.ADMITTANCE_ERROR_BOUND_DB).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math

import numpy as np
import pytest

from lct_opt.analysis.bands import BAND_EDGES_HZ, BANDS_RTOL, admittance_bands, error_bands
from lct_opt.analysis.stationary import stationary_rms
from lct_opt.cli import main as cli_main
from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.io.errors import ConfigError
from lct_opt.loop.linearize import discrete_loop
from lct_opt.loop.setup import setup_controller
from lct_opt.model.params import load_model
from lct_opt.model.scenario import load_scenario
from lct_opt.model.wind import davenport_admittance
from lct_opt.model.wind.sampled import sampled_wind
from lct_opt.report.bands import bands_csv, bands_markdown
from lct_opt.studies.bands import band_sources

CLOSURE_RTOL = 1e-8
"""Bands' sum against the Lyapunov variance: the quadrature's bound 2 BANDS_RTOL (2e-9) plus
the Lyapunov solve's accuracy (4e-11, lct_opt.analysis.lyapunov), with a factor 4 margin."""


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def bare(model):
    return model.replace(wind=dataclasses.replace(model.wind, admittance="none"))


@pytest.fixture(scope="module")
def rows(model):
    sc = load_scenario("v15-a6")
    srcs = [(n, setup_controller(n, model=model)) for n in CONTROLLER_NAMES]
    return admittance_bands(srcs, model, sc)


def test_bands_add_up_to_the_stationary_variance(model, bare, rows):
    assert 2 * BANDS_RTOL < CLOSURE_RTOL
    sc = load_scenario("v15-a6")
    assert [(r.controller, r.admittance) for r in rows] == [
        (n, a) for n in CONTROLLER_NAMES for a in ("none", "davenport")
    ]
    for r in rows:
        m = bare if r.admittance == "none" else model
        ref = stationary_rms(setup_controller(r.controller, model=model), m, sc)
        assert r.stable and r.variance_arcsec2 == ref.std_arcsec**2
        assert r.rms_arcsec == ref.rms_arcsec and r.bias_arcsec == ref.bias_arcsec
        total = sum(b.variance_arcsec2 for b in r.bands)
        assert total == pytest.approx(ref.std_arcsec**2, rel=CLOSURE_RTOL), r.label
        assert abs(r.closure) < CLOSURE_RTOL
        assert sum(b.share for b in r.bands) == pytest.approx(1.0, rel=CLOSURE_RTOL)
        assert all(b.variance_arcsec2 >= 0 for b in r.bands)
        assert [(b.f_lo_hz, b.f_hi_hz) for b in r.bands] == [
            (0.0, 0.1),
            (0.1, 1.0),
            (1.0, 10.0),
            (10.0, 20.0),
            (20.0, 500.0),
        ]


def _brute_force_band(setup, model, sc, f_lo: float, f_hi: float, n: int = 400_001) -> float:
    """(1/pi) int Phi d theta over [2 pi f_lo dt, 2 pi f_hi dt], composite Simpson on a
    uniform grid, the spectrum written out here (as in test_stationary.py)."""
    loop = discrete_loop(setup.structure, setup.inputs(model, sc), sc.dt)
    w = sampled_wind(sc, model.wind)
    th = np.linspace(2 * math.pi * f_lo * sc.dt, 2 * math.pi * f_hi * sc.dt, n)
    nl, nf = loop.A.shape[0], w.Ad.shape[0]
    f = np.empty(n)
    for k0 in range(0, n, 5000):
        z = np.exp(1j * th[k0 : k0 + 5000])
        Mh = z[:, None, None] * np.eye(nl) - loop.A
        H = (loop.Ce @ np.linalg.solve(Mh, np.broadcast_to(loop.Bd, (z.size, nl, 1))))[:, 0, 0]
        Mf = np.swapaxes(z[:, None, None] * np.eye(nf) - w.Ad, 1, 2)
        c = np.linalg.solve(Mf, np.broadcast_to(w.C.T, (z.size, nf, 1)))[:, :, 0]
        S = w.g1**2 * np.real(np.einsum("ki,ij,kj->k", c, w.Qd, c.conj()))
        f[k0 : k0 + 5000] = np.abs(H) ** 2 * S
    h = th[1] - th[0]
    simpson = h / 3 * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum())
    return float(simpson / math.pi)


def test_13hz_band_agrees_with_brute_force_integral(bare, rows):
    # H-inf+LQR-DOB without the admittance: its 13 Hz closed-loop mode (decay 2.3e-4 per
    # sample) holds most of the variance. 400001 Simpson points over 10-20 Hz put about
    # 1500 points in the mode's half-width; Simpson's error there is below 1e-9 relative.
    sc = load_scenario("v15-a6")
    row = next(r for r in rows if r.controller == "hinf+lqrdob" and r.admittance == "none")
    ref = _brute_force_band(setup_controller("hinf+lqrdob", model=bare), bare, sc, 10.0, 20.0)
    assert row.bands[3].variance_arcsec2 == pytest.approx(ref, rel=1e-8)
    assert row.bands[3].share > 0.9  # spec: 87-95 % of the DOB-CPC variance at 13 Hz


def test_admittance_scales_each_band_by_chi_squared(model, rows):
    # Same loop, same free-stream gust: band by band, the variance with the admittance over
    # the one without is a weighted mean of |chi_fit|^2 over the band, so it lies between
    # chi^2 at the band's edges (chi^2 decreases), within the fit's 0.12 dB plus 0.03 dB
    # for the sampled (aliased) gust spectrum. The last band (up to Nyquist) is left out.
    tol = 10 ** ((0.12 + 0.03) / 10)
    A, vbar = model.wind.admittance_area, 15.0
    by = {(r.controller, r.admittance): r for r in rows}
    for name in CONTROLLER_NAMES:
        w, wo = by[(name, "davenport")], by[(name, "none")]
        for bw, bo in zip(w.bands[:4], wo.bands[:4], strict=True):
            ratio = bw.variance_arcsec2 / bo.variance_arcsec2
            hi = float(davenport_admittance(np.array([bw.f_lo_hz]), vbar, A)[0])
            lo = float(davenport_admittance(np.array([bw.f_hi_hz]), vbar, A)[0])
            assert lo / tol <= ratio <= hi * tol, (name, bw.label, ratio, lo, hi)


def test_finer_bands_split_a_band_additively(model):
    sc = load_scenario("v15-a6")
    setup = setup_controller("p+lqrdob", model=model)
    coarse = error_bands(setup, model, sc)
    fine = error_bands(setup, model, sc, (0.0, 0.1, 1.0, 10.0, 13.0, 20.0, math.inf))
    split = fine.bands[3].variance_arcsec2 + fine.bands[4].variance_arcsec2
    assert split == pytest.approx(coarse.bands[3].variance_arcsec2, rel=1e-8)
    assert fine.bands[5].variance_arcsec2 == pytest.approx(
        coarse.bands[4].variance_arcsec2, rel=1e-8
    )


@pytest.mark.parametrize(
    "edges", [(0.1, 1.0, math.inf), (0.0, 10.0, 1.0, math.inf), (0.0, 1.0, 100.0)]
)
def test_bad_band_edges_are_refused(model, edges):
    setup = setup_controller("p", model=model)
    with pytest.raises(ConfigError) as info:
        error_bands(setup, model, load_scenario("v15-a6"), edges)
    assert info.value.field == "bands" and "Nyquist" in str(info.value)


def test_tables_render_every_row(rows):
    md = bands_markdown(rows).splitlines()
    assert md[0].startswith("| controller | admittance |") and "10-20 Hz" in md[0]
    assert len(md) == 2 + len(rows)
    parsed = list(csv.DictReader(io.StringIO(bands_csv(rows))))
    assert len(parsed) == len(rows)
    for r, p in zip(rows, parsed, strict=True):
        assert p["label"] == r.label and p["admittance"] == r.admittance
        assert float(p["share_10-20Hz"]) == r.bands[3].share  # written exactly (repr)
        assert float(p["variance_arcsec2"]) == r.variance_arcsec2


def test_band_sources_give_the_lqrdob_rows_the_gain_set(model, tmp_path):
    g = tmp_path / "mine.toml"
    g.write_text("[gains]\nL2 = 250000.0\n")
    src = band_sources(model, [g])
    assert [s.label for s in src] == [
        "default:p",
        "default:hinf",
        "mine:p+lqrdob",
        "mine:hinf+lqrdob",
    ]
    assert [s.setup.gains.L2 for s in src] == [321120.0, 321120.0, 250000.0, 250000.0]
    again = band_sources(model, [g, g])  # a second set adds rows after the first
    assert [s.label for s in again][2:] == ["mine:p+lqrdob", "mine:p+lqrdob"] + [
        "mine:hinf+lqrdob",
        "mine:hinf+lqrdob",
    ]


def test_cli_analyze_bands_writes_the_tables(tmp_path, capsys):
    out = tmp_path / "bands"
    code = cli_main.main(["analyze", "bands", "--scenario", "v15-a6", "--out", str(out), "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["rows"]) == 8 and sorted(p.name for p in out.iterdir()) == [
        "bands.csv",
        "bands.json",
        "bands.md",
    ]
    assert json.loads((out / "bands.json").read_text()) == doc["rows"]
    md = (out / "bands.md").read_text()
    assert md.startswith("# Where the pointing error lives") and "(v15-a6)" in md
    assert md.count("| default:") == 8
    edges = [(b["f_lo_hz"], b["f_hi_hz"]) for b in doc["rows"][0]["bands"]]
    assert [lo for lo, _ in edges] == list(BAND_EDGES_HZ[:-1])
