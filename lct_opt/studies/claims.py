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

"""Cases where the paper's H-inf+LQR-DOB exceeds 3 arcsec (seed §4.2)."""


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
    import numpy as np

    from lct_opt.loop.setup import load_hinf

    K = load_hinf(hinf, model)

    def gain(w: float) -> float:
        n = K.A.shape[0]
        return float(abs((K.C @ np.linalg.solve(1j * w * np.eye(n) - K.A, K.B) + K.D)[0, 0]))

    return (
        f"with the paper's weights the H-inf gain is {gain(0.1):.1f} V/deg at 0.1 rad/s and "
        f"{gain(1.0):.1f} V/deg at 1 rad/s, below the existing K_p = {model.K_p:g} V/deg, "
        "so it rejects the slow wind less than P does (its near-integrator at -1e-3 rad/s "
        "acts only over hundreds of seconds)"
    )


def judge_claims(cmp: ComparisonResult, hinf_context: str = "") -> list[ClaimVerdict]:
    """Verdicts, with numbers, on the claims listed in the model spec (seed §4.2).

    ``hinf_context`` (see :func:`hinf_context`) is added where an H-inf claim fails.
    """
    S = cmp.scenarios
    m = cmp.mean
    out: list[ClaimVerdict] = []

    def fmt(pairs: list[tuple[str, float]], unit: str = '"') -> str:
        return ", ".join(f"{s} {v:.3g}{unit}" for s, v in pairs)

    def has(*ctrls: str) -> bool:
        return all(c in cmp.controllers for c in ctrls)

    if has("p"):
        vals = [(s, m(s, "p")) for s in S]
        bad = [(s, v) for s, v in vals if not v > REQUIREMENT_ARCSEC]
        out.append(
            ClaimVerdict(
                "P exceeds 3 arcsec RMS in all nine cases (seed §4.2, Table 4)",
                not bad,
                f"P RMS: {fmt(vals)}",
                ""
                if not bad
                else f'P already meets 3" at {fmt(bad)}: the mean-wind bias '
                "K_p-limited offset and the gusts are smaller on this model than the paper's",
            )
        )
    if has("p", "hinf+lqrdob"):
        red = [(s, cmp.reduction_vs_p(s, "hinf+lqrdob")) for s in S]
        bad = [(s, r) for s, r in red if not r > CLAIMED_REDUCTION_PCT]
        out.append(
            ClaimVerdict(
                "H-inf+LQR-DOB cuts RMS by over 90 % relative to P in all cases (seed §4.2)",
                not bad,
                f"reduction: {fmt(red, ' %')}",
                "" if not bad else f"below 90 % at {fmt(bad, ' %')}",
            )
        )
        if "v10-a2" in S:
            r = cmp.reduction_vs_p("v10-a2", "hinf+lqrdob")
            out.append(
                ClaimVerdict(
                    "At 10 m/s mean, 2 m/s gust the reduction exceeds 92 % (seed §4.2)",
                    r > 92.0,
                    f"reduction at v10-a2: {r:.2f} %",
                    "" if r > 92.0 else "the reduction at the mildest wind is smaller",
                )
            )
    if has("hinf+lqrdob"):
        vals = [(s, m(s, "hinf+lqrdob")) for s in S]
        expect = {s: s not in PAPER_FAILS for s in S}
        wrong = [(s, v) for s, v in vals if (v < REQUIREMENT_ARCSEC) != expect[s]]
        out.append(
            ClaimVerdict(
                "H-inf+LQR-DOB meets 3 arcsec except at (15, 10), (20, 6) and (20, 10) (seed §4.2)",
                not wrong,
                f"H-inf+LQR-DOB RMS: {fmt(vals)}",
                ""
                if not wrong
                else "pass/fail differs from the paper at "
                + fmt(wrong)
                + " (the paper's pattern follows from its wind-to-torque factor; "
                "see `lct-opt calibrate`)",
            )
        )
    pairs = [
        ("p+lqrdob", "hinf", "P+LQR-DOB beats H-inf alone (seed §4.2)"),
        ("hinf", "p", "H-inf beats P (seed §4.2)"),
        ("hinf+lqrdob", "p+lqrdob", "H-inf+LQR-DOB beats P+LQR-DOB (seed §4.2)"),
    ]
    for better, worse, text in pairs:
        if not has(better, worse):
            continue
        diff = [(s, m(s, better) - m(s, worse)) for s in S]
        bad = [(s, d) for s, d in diff if not d < 0]
        why = "" if not bad else f"{better} is not better at " + ", ".join(s for s, _ in bad)
        if bad and "hinf" in better and hinf_context:
            why += "; " + hinf_context
        out.append(
            ClaimVerdict(
                text,
                not bad,
                "RMS difference (" + better + " minus " + worse + "): " + fmt(diff),
                why,
            )
        )
    out += _table5(cmp)
    if has("hinf+lqrdob"):
        grid = _grid(cmp, "hinf+lqrdob")
        if grid is not None:
            mono_v = bool(np.all(np.diff(grid, axis=0) > 0))
            mono_a = bool(np.all(np.diff(grid, axis=1) > 0))
            out.append(
                ClaimVerdict(
                    "Error grows with mean speed and with gust amplitude (seed §4.2)",
                    mono_v and mono_a,
                    "H-inf+LQR-DOB grid (rows 10/15/20 m/s, cols 2/6/10 m/s):\n"
                    + "\n".join("  " + " ".join(f"{x:8.3f}" for x in row) for row in grid),
                    ""
                    if mono_v and mono_a
                    else ("not monotone in mean speed; " if not mono_v else "")
                    + ("not monotone in gust amplitude" if not mono_a else ""),
                )
            )
    return out


TABLE5_TOLERANCE = 0.05
"""Relative tolerance within which the expected RMS meets a Table 5 value."""


def _table5(cmp: ComparisonResult) -> list[ClaimVerdict]:
    """Table 5's two published values, met in expectation within 5 %, with the seed spread."""
    if "hinf+lqrdob" not in cmp.controllers:
        return []
    cases = [s for s in TABLE5_ARCSEC if s in cmp.scenarios]
    if not cases:
        return []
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
    return [
        ClaimVerdict(
            "H-inf+LQR-DOB gives Table 5's 1.9860 arcsec at (15, 6) and 7.8560 at (20, 10) "
            "(seed §4.2 B), met in expectation within 5 %",
            ok,
            "\n".join(rows),
            ""
            if ok
            else "the expected RMS misses a published value by more than 5 %; the "
            "spread of single windows shows how far one realisation can fall from it",
        )
    ]


def _grid(cmp: ComparisonResult, ctrl: str) -> np.ndarray | None:
    speeds, amps = (10, 15, 20), (2, 6, 10)
    names = [[f"v{v}-a{a}" for a in amps] for v in speeds]
    if not all(n in cmp.scenarios for row in names for n in row):
        return None
    return np.array([[cmp.mean(n, ctrl) for n in row] for row in names])
