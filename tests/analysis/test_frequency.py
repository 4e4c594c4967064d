"""Frequency views of the loop: margins against python-control, loop identities, DOB bandwidth.

References: python-control 0.10.2 (``control.stability_margins`` on a ``control.frd`` of the
same discrete loop, which python-control builds and evaluates from the matrices itself); the
spec (/work/shared/spec/model.md) for the P loop's continuous gain margin "about 7.7"; hand
formulas in comments. python-control's default route for these loops ("best": polynomial,
falling back to an FRD on its own coarse grid) is not a usable reference: its polynomial
method reports unit-gain crossings near 100-700 rad/s that the loop does not have (the
closed-loop poles crowd z = 1), and its default grid misses the H-inf crossover. So the
comparison is like with like: the same loop, the same frequency grid, every crossing. The
modulus margin is checked against a 50-digit evaluation (mpmath) instead, as python-control's
response of the LQR-DOB loops is itself off by up to 1.1e-5 relative at its minimum.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest
from reference_mp import return_difference_mp

from lct_opt.analysis.frequency import (
    analyze_controller,
    dob_bandwidth_analytic,
    state_space_response,
)
from lct_opt.analysis.stationary import stationary_rms
from lct_opt.loop.linearize import discrete_loop
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.structure import CONTROLLER_NAMES
from lct_opt.model.params import load_model
from lct_opt.model.plant import build_plant
from lct_opt.model.scenario import Scenario, load_scenario
from lct_opt.report.frequency import write_frequency_report

DT = 1e-3
"""Loop step, s (spec: 1 ms)."""


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def analyses(model):
    return {n: analyze_controller(setup_controller(n), model, DT) for n in CONTROLLER_NAMES}


def _loop(model, name):
    setup = setup_controller(name)
    return setup, discrete_loop(setup.structure, setup.inputs(model, Scenario("f", 0, 0, 0)), DT)


def _control_loop(loop) -> control.StateSpace:
    """L = -K P as python-control interconnects it (discrete, dt = DT)."""
    P = control.ss(loop.Ad, loop.Bu, loop.Cy, np.zeros((3, 1)), DT)
    if loop.Ac.size:
        K = control.ss(loop.Ac, loop.Bc, loop.Cc, loop.Dc, DT)
    else:
        K = control.ss(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((1, 0)), loop.Dc, DT)
    return -(K * P)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_margins_match_python_control(model, analyses, name):
    an = analyses[name]
    _, loop = _loop(model, name)
    frd = control.frd(_control_loop(loop), an.omega)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _, wpc, wgc, _ = control.stability_margins(frd, returnall=True)
    m = an.margins
    # every unit-gain crossing, with its phase margin
    np.testing.assert_allclose(m.gain_crossovers, wgc, rtol=1e-5)
    np.testing.assert_allclose(m.phase_margins, pm, atol=1e-2)
    # every phase crossover below Nyquist (an FRD ends just below it), with its gain margin
    inside = [i for i, w in enumerate(m.phase_crossovers) if w < math.pi / DT]
    np.testing.assert_allclose(np.array(m.phase_crossovers)[inside], wpc, rtol=1e-5)
    np.testing.assert_allclose(np.array(m.gain_margins)[inside], gm, rtol=1e-4)
    # modulus margin, min |1 + L|, refined between grid points. Reference: |1 + L| at the
    # reported frequency in 50-digit arithmetic (tests/reference_mp.py) from the same
    # matrices, and larger at +-0.1 % of that frequency. python-control is no reference here:
    # its own response of the H-inf+LQR-DOB loop there is off by 1.1e-5 relative (poles near
    # z = 1; `python tests/reference_mp.py` prints both errors), and stability_margins
    # inherits that.
    w_ms = m.modulus_frequency
    assert m.modulus_margin == pytest.approx(return_difference_mp(loop, w_ms, DT), rel=1e-9)
    for f in (0.999, 1.001):
        assert return_difference_mp(loop, f * w_ms, DT) > m.modulus_margin
    assert m.modulus_margin <= float(np.min(np.abs(1 + an.L))) + 1e-15


def _continuous_p_margins(model, K_p: float):
    """python-control's margins of the continuous loop K_p (180/pi) P(s) (polynomial method,
    exact for this 7th-order loop): gain margins, phase margins, crossovers in Hz."""
    pm = build_plant(model.plant)
    Lc = control.ss(pm.A, pm.B, pm.C * (180.0 / math.pi) * K_p, 0)
    gm, pmar, _, _, wgc, _ = control.stability_margins(Lc, returnall=True)
    return np.asarray(gm), np.asarray(pmar), np.asarray(wgc) / (2 * math.pi)


def test_p_loop_has_three_crossings_near_the_reflector_mode(model, analyses):
    # The 13 Hz reflector mode (seed Eq. 6-8) lifts |L| of the P loop above 0 dB again:
    # a crossing at the bandwidth, then a pair around the resonance. Reference: the same
    # crossings of the continuous loop (python-control); at 1 ms the ZOH loop is within
    # 1e-3 of them (measured: 5e-7 at the bandwidth, 1e-5 at the resonance).
    m = analyses["p"].margins
    f = np.array(m.gain_crossovers) / (2 * math.pi)
    _, _, f_c = _continuous_p_margins(model, model.K_p)
    assert f.size == f_c.size == 3
    np.testing.assert_allclose(f, f_c, rtol=1e-3)
    assert f[0] < 2.0 and 11.5 < f[1] < 13.0 < f[2] < 14.5
    assert m.first_phase_margin == pytest.approx(m.phase_margins[0])
    assert m.first_phase_margin > 45.0


def test_p_gain_margin_converges_to_the_continuous_one(model):
    # spec: "existing P gain K_p = 50 V/deg: gain margin about 7.7" (python-control on the
    # continuous loop K_p (180/pi) P(s): 7.684, crossover 1.289 Hz). A gain margin scales
    # as 1/K_p, so the shipped drive's K_p has 7.684 * 50 / K_p; the ZOH loop tends to it as
    # dt -> 0.
    gm_50, _, f_50 = _continuous_p_margins(model, 50.0)
    # (the integrator's phase crossing at w = 0 has a ~1e-11 "margin"; it is not one)
    gm_50 = gm_50[gm_50 > 1e-6].min()
    assert gm_50 == pytest.approx(7.7, abs=0.05)
    gm_all, _, _ = _continuous_p_margins(model, model.K_p)
    gm_c = float(gm_all[gm_all > 1e-6].min())
    assert gm_c == pytest.approx(gm_50 * 50.0 / model.K_p, rel=1e-6)  # root-finding accuracy
    an = analyze_controller(setup_controller("p"), model, dt=1e-5)
    assert an.margins.gain_margin == pytest.approx(gm_c, rel=2e-3)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_sensitivity_equals_closed_loop_input_sensitivity(model, analyses, name):
    # Independent route to S: inject d at the plant input of the closed-loop state space;
    # u_total = d + u_c with u_c = [Dc Cy, Cc] x, so S(z) = 1 + [Dc Cy, Cc](zI - A)^-1 [Bu; 0].
    an = analyses[name]
    _, loop = _loop(model, name)
    n_c = loop.Ac.shape[0]
    Cu = np.hstack([loop.Dc @ loop.Cy, loop.Cc])
    Bin = np.vstack([loop.Bu, np.zeros((n_c, 1))])
    w = an.omega[::50]
    S2 = state_space_response(loop.A, Bin, Cu, np.ones((1, 1)), np.exp(1j * w * DT))[:, 0, 0]
    # The closed-loop route computes 1 + (about -1) where |S| << 1 and solves (zI - A) near
    # the H-inf loop's pole at 1 - 1e-6, so it is good to about 1e-7 absolute there.
    np.testing.assert_allclose(an.S[::50], S2, rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(an.S + an.T, 1.0, atol=1e-12)


def test_td_to_e_dc_equals_the_stationary_dc_gain(model, analyses):
    sc = load_scenario("v15-a6")
    for name, an in analyses.items():
        r = stationary_rms(setup_controller(name), model, sc)
        assert an.Td_to_e_dc == pytest.approx(1e3 * r.dc_gain_arcsec_per_Nm, rel=1e-9, abs=1e-12)


def test_dob_bandwidth_analytic_formula():
    # |a / ((j w + a)(lam j w + 1))|^2 = 1/2 at the returned w; lam = 0 gives a.
    for a, lam in ((2.0, 0.002), (5.0, 0.02), (30.0, 0.05)):
        w = dob_bandwidth_analytic(a, lam)
        mag2 = a**2 / ((w**2 + a**2) * (lam**2 * w**2 + 1.0))
        assert mag2 == pytest.approx(0.5, rel=1e-12)
    assert dob_bandwidth_analytic(3.0, 0.0) == 3.0


@pytest.mark.parametrize("name", ["p+lqrdob", "hinf+lqrdob"])
def test_dob_bandwidth_from_the_loop_is_near_the_analytic_one(model, analyses, name):
    # The estimate obeys d(d_hat)/dt = (L2/J_A)(T_d - d_hat) for the continuous observer on
    # the rigid model (lct_opt.controllers.dob). In the discrete loop with the 13 Hz mode the
    # -3 dB point moves by under 1 % at L2/J_A = 2 rad/s, and the DC gain is exactly 1.
    dob = analyses[name].dob
    g = setup_controller(name).gains
    assert dob.d_hat_analytic == pytest.approx(g.L2 / model.plant.J_A, rel=1e-12)
    assert dob.T_do_loop == pytest.approx(dob.T_do_analytic, rel=1e-2)
    assert dob.d_hat_loop == pytest.approx(dob.d_hat_analytic, rel=1e-2)
    assert dob.T_do_dc == pytest.approx(1.0, rel=1e-9)
    assert analyses["p"].dob is None and analyses["hinf"].dob is None


def test_report_files(analyses, tmp_path):
    files = write_frequency_report(list(analyses.values()), tmp_path)
    names = sorted(p.name for p in files)
    figures = ["frequency_bode.png", "frequency_disturbance.png", "frequency_nyquist.png"]
    assert names == [*figures, "margins.csv", "margins.md"]
    for f in figures:
        assert (tmp_path / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    csv_lines = (tmp_path / "margins.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + len(CONTROLLER_NAMES)
    md = (tmp_path / "margins.md").read_text()
    assert "hinf+lqrdob" in md
    # the table an engineer reads: margins at the first crossovers, modulus, disk, delay;
    # the P loop's -48.6 deg at its 12.3 Hz crossing is listed below it, not in it
    table = [ln for ln in md.splitlines() if ln.startswith("| ")]
    head = [h.strip() for h in table[0].strip("|").split("|")]
    assert len(head) <= 11 and "delay margin [ms]" in head and "disk margin" in head
    p_row = next(ln for ln in table if ln.startswith("| p |"))
    cells = [c.strip() for c in p_row.strip("|").split("|")]
    pm = float(cells[head.index("PM [deg]")])
    assert pm == pytest.approx(analyses["p"].margins.first_phase_margin, abs=0.01) and pm > 0
    # the CSV keeps everything, the GM closest to 1 among it
    assert "gain_margin" in csv_lines[0].split(",") and "all_phase_margins_deg" in csv_lines[0]


def test_cli_analyze_freq(analyses, capsys, tmp_path):
    import argparse
    import json

    from lct_opt.cli.analyze import register as add_analysis_commands

    ap = argparse.ArgumentParser(prog="lct-opt")
    add_analysis_commands(ap.add_subparsers(dest="command", required=True))
    args = ap.parse_args(["analyze", "freq", "--controller", "p", "--json", "--out", str(tmp_path)])
    assert args.func(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["controllers"][0]["gain_margin"] == analyses["p"].margins.gain_margin
    assert len(doc["files"]) == 5
