"""The drive-reconstruction table: each candidate's calibration and which paper claims hold.

Owns the rendering of :func:`lct_opt.studies.reconstruction.run_reconstruction`'s results as
Markdown and CSV. Must not compute.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lct_opt.io.atomic import atomic_write_json, atomic_write_text
from lct_opt.studies.reconstruction import CandidateResult

SHORT = {
    "P exceeds": 'P > 3"',
    "H-inf+LQR-DOB cuts RMS by over 90 %": "-90 %",
    "At 10 m/s mean": "-92 % (10, 2)",
    "H-inf+LQR-DOB meets 3 arcsec except": '3" pattern',
    "P+LQR-DOB beats H-inf": "P+DOB < H-inf",
    "H-inf beats P": "H-inf < P",
    "H-inf+LQR-DOB beats P+LQR-DOB": "H+DOB < P+DOB",
    "H-inf+LQR-DOB gives Table 5": "Table 5 (5 %)",
    "Error grows": "trend",
}
"""Column headings of the claims, by the start of the claim's text."""


def _short(claim: str) -> str:
    for k, v in SHORT.items():
        if claim.startswith(k):
            return v
    return claim[:20]


def reconstruction_markdown(results: Sequence[CandidateResult], seeds: Sequence[int]) -> str:
    """One row per candidate: drive, slew, velocity constant, calibration, claims."""
    claims = [c.claim for c in results[0].claims] if results else []
    head = [
        "K_p V/deg",
        "K_amp",
        "U_COM V",
        "slew deg/s",
        "K_v 1/s",
        "P GM",
        "k_T",
        "L_u m",
        "Table 5 residuals",
        *[_short(c) for c in claims],
        "holds",
    ]
    lines = [
        "# The lost drive numbers, re-derived with the aerodynamic admittance",
        "",
        "Each candidate keeps the slew limit near 1.8 deg/s. Per candidate: k_T and L_u "
        "calibrated on expectations (the paper's protocol tuned inside the fit), the paper's "
        "protocol tuned case by case, the four controllers compared on held-out seeds "
        f"{seeds[0]}-{seeds[-1]}; each claim: yes (holds) or no. K_v = K_p K_amp / (K_b N) "
        "with K_p per rad.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in results:
        c, cal = r.candidate, r.calibration
        res = ", ".join(f"{t.scenario} {100 * t.residual:+.0f} %" for t in cal.targets)
        row = [
            f"{c.K_p:g}",
            f"{c.K_amp:g}",
            f"{c.U_COM:g}",
            f"{r.slew_deg_s:.2f}",
            f"{r.velocity_constant:.2f}",
            f"{r.p_gain_margin:.2f}",
            f"{cal.k_T:.4g}",
            f"{cal.L_u:.4g}",
            res,
            *["yes" if v.holds else "no" for v in r.claims],
            f"{r.n_hold} of {len(r.claims)}",
        ]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def write_reconstruction(
    results: Sequence[CandidateResult], seeds: Sequence[int], out: str | Path
) -> list[Path]:
    """``reconstruction.md`` and ``reconstruction.json`` under ``out``."""
    out = Path(out)
    doc = [
        {
            "candidate": {
                "K_p": r.candidate.K_p,
                "K_amp": r.candidate.K_amp,
                "U_COM": r.candidate.U_COM,
            },
            "slew_deg_s": r.slew_deg_s,
            "velocity_constant_1_s": r.velocity_constant,
            "p_gain_margin": r.p_gain_margin,
            "k_T": r.calibration.k_T,
            "L_u_m": r.calibration.L_u,
            "admittance_area_m2": r.calibration.admittance_area,
            "table5": [
                {
                    "scenario": t.scenario,
                    "target": t.target,
                    "expected": t.mean,
                    "residual": t.residual,
                    "p10": t.p10,
                    "p90": t.p90,
                }
                for t in r.calibration.targets
            ],
            "claims": [
                {"claim": v.claim, "holds": v.holds, "evidence": v.evidence} for v in r.claims
            ],
            "seeds": list(seeds),
        }
        for r in results
    ]
    return [
        atomic_write_text(out / "reconstruction.md", reconstruction_markdown(results, seeds)),
        atomic_write_json(out / "reconstruction.json", doc),
    ]
