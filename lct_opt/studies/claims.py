"""The paper's qualitative claims (§4.2) judged against a comparison, with their numbers.

Owns the verdicts. Must not simulate or format.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lct_opt.model.paper import CLAIMED_REDUCTION_PCT, REQUIREMENT_ARCSEC, TABLE5_ARCSEC
from lct_opt.model.paper import FAILING_CASES as PAPER_FAILS
from lct_opt.model.params import ModelData
from lct_opt.studies.compare import ComparisonResult

FINE_TRACKING_SHARE = 0.99
"""Below this share of the window in fine tracking, a failed ranking claim says that the
switch fell back to P (the controller compared is then partly the P loop)."""


@dataclass(frozen=True)
class ClaimVerdict:
    """One of the paper's qualitative claims, judged on our model.

    Attributes
    ----------
    claim : str
        The claim, with its place in the paper.
    holds : bool
    evidence : str
        The numbers behind the verdict.
    why : str
        Where it does not hold: what the numbers say about why.
    """

    claim: str
    holds: bool
    evidence: str
    why: str = ""


def hinf_context(model: ModelData, hinf=None) -> str:
    """Why the paper's H-inf loop is weaker than P here: its gains beside K_p."""
    from lct_opt.loop.setup import load_hinf

    K = load_hinf(hinf, model)

    def gain(w: float) -> float:
        n = K.A.shape[0]
        return float(abs((K.C @ np.linalg.solve(1j * w * np.eye(n) - K.A, K.B) + K.D)[0, 0]))

    g_lo, g_1 = gain(0.1), gain(1.0)
    side = "below" if g_1 < model.K_p else "above"
    text = (
        f"with the paper's weights the H-inf gain is {g_lo:.1f} V/deg at 0.1 rad/s and "
        f"{g_1:.1f} V/deg at 1 rad/s, {side} the existing K_p = {model.K_p:g} V/deg"
    )
    if side == "below":
        text += (
            ", so it rejects the slow wind less than P does (its near-integrator at -1e-3 "
            "rad/s acts only over hundreds of seconds)"
        )
    lo, peak, f_peak = _torque_response_ratios(model, hinf)
    return text + (
        f"; its torque-to-error response is {lo:.2f} times P's at 0.1 rad/s and {peak:.2f} "
        f"times P's at {f_peak:.2f} Hz, the peak of P's response (the reflector mode)"
    )


def _torque_response_ratios(model: ModelData, hinf) -> tuple[float, float, float]:
    """|T_d -> e| of the H-inf loop over the P loop at 0.1 rad/s and at P's peak (Hz)."""
    from lct_opt.analysis.frequency import analyze_controller
    from lct_opt.loop.setup import setup_controller

    a_p = analyze_controller(setup_controller("p", model=model), model)
    w_pk = a_p.Td_to_e_peak_frequency
    omega = np.array([0.1, w_pk])
    p = analyze_controller(setup_controller("p", model=model), model, omega=omega)
    h = analyze_controller(setup_controller("hinf", hinf=hinf, model=model), model, omega=omega)
    r = np.abs(h.Td_to_e) / np.abs(p.Td_to_e)
    return float(r[0]), float(r[1]), float(w_pk / (2 * np.pi))


def judge_claims(cmp: ComparisonResult, hinf_context: str = "") -> list[ClaimVerdict]:
    """Verdicts, with numbers, on the claims listed in the model spec (seed §4.2).

    ``hinf_context`` (see :func:`hinf_context`) is added where an H-inf claim fails. A claim
    about a controller (or a case) the comparison does not hold is left out.
    """
    verdicts = [
        _p_exceeds_requirement(cmp),
        _dob_cpc_reduction(cmp),
        _dob_cpc_reduction_mildest_wind(cmp),
        _dob_cpc_meets_requirement(cmp),
        *(_beats(cmp, better, worse, text, hinf_context) for better, worse, text in _RANKING),
        _table5(cmp),
        _error_grows_with_wind(cmp),
    ]
    return [v for v in verdicts if v is not None]


_RANKING = (
    ("p+lqrdob", "hinf", "P+LQR-DOB beats H-inf alone (seed §4.2)"),
    ("hinf", "p", "H-inf beats P (seed §4.2)"),
    ("hinf+lqrdob", "p+lqrdob", "H-inf+LQR-DOB beats P+LQR-DOB (seed §4.2)"),
)
"""The paper's pairwise ranking claims: (better, worse, claim)."""


def _fmt(pairs: list[tuple[str, float]], unit: str = '"') -> str:
    return ", ".join(f"{s} {v:.3g}{unit}" for s, v in pairs)


def _has(cmp: ComparisonResult, *ctrls: str) -> bool:
    return all(c in cmp.controllers for c in ctrls)


def _p_exceeds_requirement(cmp: ComparisonResult) -> ClaimVerdict | None:
    """P exceeds the 3 arcsec requirement in every case."""
    if not _has(cmp, "p"):
        return None
    vals = [(s, cmp.mean(s, "p")) for s in cmp.scenarios]
    bad = [(s, v) for s, v in vals if not v > REQUIREMENT_ARCSEC]
    return ClaimVerdict(
        "P exceeds 3 arcsec RMS in all nine cases (seed §4.2, Table 4)",
        not bad,
        f"P RMS: {_fmt(vals)}",
        ""
        if not bad
        else f'P already meets 3" at {_fmt(bad)}: the mean-wind bias '
        "K_p-limited offset and the gusts are smaller on this model than the paper's",
    )


def _dob_cpc_reduction(cmp: ComparisonResult) -> ClaimVerdict | None:
    """H-inf+LQR-DOB cuts the RMS by more than the claimed share relative to P, everywhere."""
    if not _has(cmp, "p", "hinf+lqrdob"):
        return None
    red = [(s, cmp.reduction_vs_p(s, "hinf+lqrdob")) for s in cmp.scenarios]
    bad = [(s, r) for s, r in red if not r > CLAIMED_REDUCTION_PCT]
    return ClaimVerdict(
        "H-inf+LQR-DOB cuts RMS by over 90 % relative to P in all cases (seed §4.2)",
        not bad,
        f"reduction: {_fmt(red, ' %')}",
        "" if not bad else f"below 90 % at {_fmt(bad, ' %')}",
    )


def _dob_cpc_reduction_mildest_wind(cmp: ComparisonResult) -> ClaimVerdict | None:
    """At the mildest wind (v10-a2) the reduction relative to P exceeds 92 %."""
    if not _has(cmp, "p", "hinf+lqrdob") or "v10-a2" not in cmp.scenarios:
        return None
    r = cmp.reduction_vs_p("v10-a2", "hinf+lqrdob")
    return ClaimVerdict(
        "At 10 m/s mean, 2 m/s gust the reduction exceeds 92 % (seed §4.2)",
        r > 92.0,
        f"reduction at v10-a2: {r:.2f} %",
        "" if r > 92.0 else "the reduction at the mildest wind is smaller",
    )


def _dob_cpc_meets_requirement(cmp: ComparisonResult) -> ClaimVerdict | None:
    """H-inf+LQR-DOB meets 3 arcsec exactly where the paper says it does."""
    if not _has(cmp, "hinf+lqrdob"):
        return None
    vals = [(s, cmp.mean(s, "hinf+lqrdob")) for s in cmp.scenarios]
    expect = {s: s not in PAPER_FAILS for s in cmp.scenarios}
    wrong = [(s, v) for s, v in vals if (v < REQUIREMENT_ARCSEC) != expect[s]]
    return ClaimVerdict(
        "H-inf+LQR-DOB meets 3 arcsec except at (15, 10), (20, 6) and (20, 10) (seed §4.2)",
        not wrong,
        f"H-inf+LQR-DOB RMS: {_fmt(vals)}",
        ""
        if not wrong
        else "pass/fail differs from the paper at "
        + _fmt(wrong)
        + " (the paper's pattern follows from its wind-to-torque factor; "
        "see `lct-opt calibrate`)",
    )


def _beats(
    cmp: ComparisonResult, better: str, worse: str, text: str, hinf_context: str
) -> ClaimVerdict | None:
    """Controller ``better`` has the lower mean RMS than ``worse`` in every case."""
    if not _has(cmp, better, worse):
        return None
    diff = [(s, cmp.mean(s, better) - cmp.mean(s, worse)) for s in cmp.scenarios]
    bad = [(s, d) for s, d in diff if not d < 0]
    why = "" if not bad else f"{better} is not better at " + ", ".join(s for s, _ in bad)
    fell_back = [
        (s, cmp.cells[(s, better)].fine_fraction)
        for s, _ in bad
        if cmp.cells[(s, better)].fine_fraction < FINE_TRACKING_SHARE
    ]
    if fell_back:
        why += (
            f"; there {better} spends "
            + ", ".join(f"{100 * f:.0f} % ({s})" for s, f in fell_back)
            + " of the window in fine tracking: its error reaches delta_h, and the switch "
            "falls back to P for the rest"
        )
    if bad and "hinf" in better and hinf_context:
        why += "; " + hinf_context
    return ClaimVerdict(
        text,
        not bad,
        "RMS difference (" + better + " minus " + worse + "): " + _fmt(diff),
        why,
    )


def _error_grows_with_wind(cmp: ComparisonResult) -> ClaimVerdict | None:
    """H-inf+LQR-DOB's error grows with mean speed and with gust amplitude (3x3 grid)."""
    if not _has(cmp, "hinf+lqrdob"):
        return None
    grid = _grid(cmp, "hinf+lqrdob")
    if grid is None:
        return None
    mono_v = bool(np.all(np.diff(grid, axis=0) > 0))
    mono_a = bool(np.all(np.diff(grid, axis=1) > 0))
    return ClaimVerdict(
        "Error grows with mean speed and with gust amplitude (seed §4.2)",
        mono_v and mono_a,
        "H-inf+LQR-DOB grid (rows 10/15/20 m/s, cols 2/6/10 m/s):\n"
        + "\n".join("  " + " ".join(f"{x:8.3f}" for x in row) for row in grid),
        ""
        if mono_v and mono_a
        else ("not monotone in mean speed; " if not mono_v else "")
        + ("not monotone in gust amplitude" if not mono_a else ""),
    )


TABLE5_TOLERANCE = 0.05
"""Relative tolerance within which the expected RMS meets a Table 5 value."""


def _table5(cmp: ComparisonResult) -> ClaimVerdict | None:
    """Table 5's two published values, met in expectation within 5 %, with the seed spread."""
    if "hinf+lqrdob" not in cmp.controllers:
        return None
    cases = [s for s in TABLE5_ARCSEC if s in cmp.scenarios]
    if not cases:
        return None
    rows, ok = [], True
    for s in cases:
        c = cmp.cells[(s, "hinf+lqrdob")]
        v = np.array(c.rms_arcsec)
        mean, target = c.mean, TABLE5_ARCSEC[s]
        hit = bool(abs(mean / target - 1.0) <= TABLE5_TOLERANCE)
        ok = ok and hit
        lo, hi = np.percentile(v, [10, 90]) if v.size > 1 else (mean, mean)
        rows.append(
            f"{s}: mean {mean:.3f} (paper {target:.4f}, {100 * (mean / target - 1):+.1f} %); "
            f"single 20 s windows {lo:.3f}..{hi:.3f} (10th-90th percentile of {v.size} seeds)"
        )
    return ClaimVerdict(
        "H-inf+LQR-DOB gives Table 5's 1.9860 arcsec at (15, 6) and 7.8560 at (20, 10) "
        "(seed §4.2 B), met in expectation within 5 %",
        ok,
        "\n".join(rows),
        ""
        if ok
        else "the expected RMS misses a published value by more than 5 %; the spread of "
        "single windows shows how far one realisation can fall from it",
    )


def _grid(cmp: ComparisonResult, ctrl: str) -> np.ndarray | None:
    speeds, amps = (10, 15, 20), (2, 6, 10)
    names = [[f"v{v}-a{a}" for a in amps] for v in speeds]
    if not all(n in cmp.scenarios for row in names for n in row):
        return None
    return np.array([[cmp.mean(n, ctrl) for n in row] for row in names])
