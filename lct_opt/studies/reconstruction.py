"""Re-deriving the lost drive numbers: which (K_p, K_amp, U_COM) reproduces the paper's findings.

Owns the study behind the shipped model's drive reconstruction. The paper's Table 1 is lost,
so the existing P gain K_p, the amplifier gain K_amp and the command limit U_COM are
reconstructed; every candidate keeps the slew limit near 1.8 deg/s (K_amp U_COM fixed). For
each candidate the wind constants are calibrated on expectations (:mod:`lct_opt.tuning.calibrate`,
the paper's protocol inside the fit), the paper's protocol is tuned case by case
(:mod:`lct_opt.studies.protocol`), the four controllers are compared on held-out seeds, and
each of the paper's claims gets its verdict. Must not render.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from lct_opt.model.params import ModelData
from lct_opt.model.plant import RAD2DEG, build_plant
from lct_opt.studies.claims import ClaimVerdict, judge_claims
from lct_opt.studies.compare import ComparisonResult, run_comparison
from lct_opt.studies.protocol import tune_protocol
from lct_opt.tuning.calibrate import CalibrationResult, calibrate
from lct_opt.tuning.spec import load_tuning_spec


@dataclass(frozen=True)
class DriveCandidate:
    """One reconstruction of the lost drive numbers.

    Attributes
    ----------
    K_p : float
        Existing proportional gain, V/deg.
    K_amp : float
        Amplifier gain, V/V.
    U_COM : float
        Command limit, V.
    """

    K_p: float
    K_amp: float
    U_COM: float

    @property
    def label(self) -> str:
        return f"K_p {self.K_p:g}, K_amp {self.K_amp:g}, U_COM {self.U_COM:g}"

    def model(self, model: ModelData) -> ModelData:
        """``model`` with this drive."""
        plant = model.plant.replace(K_amp=self.K_amp, U_COM=self.U_COM)
        return model.replace(K_p=self.K_p, plant=plant)


CANDIDATES = (
    DriveCandidate(50.0, 20.0, 10.0),
    DriveCandidate(35.0, 20.0, 10.0),
    DriveCandidate(25.0, 20.0, 10.0),
    DriveCandidate(20.0, 20.0, 10.0),
    DriveCandidate(50.0, 10.0, 20.0),
)
"""The candidates of the study: the first build's drive, lower P gains at the same amplifier,
and the same P gain through a weaker amplifier with a larger command limit."""


@dataclass(frozen=True)
class CandidateResult:
    """One candidate's figures and verdicts.

    Attributes
    ----------
    candidate : DriveCandidate
    slew_deg_s : float
        Slew limit, deg/s.
    velocity_constant : float
        P loop velocity constant K_p K_amp / (K_b N), 1/s (K_p per rad).
    p_gain_margin : float
        Gain margin of the P loop, 1.
    calibration : CalibrationResult
    comparison : ComparisonResult
    claims : tuple of ClaimVerdict
    """

    candidate: DriveCandidate
    slew_deg_s: float
    velocity_constant: float
    p_gain_margin: float
    calibration: CalibrationResult
    comparison: ComparisonResult
    claims: tuple[ClaimVerdict, ...]

    @property
    def n_hold(self) -> int:
        return sum(c.holds for c in self.claims)


def _p_gain_margin(model: ModelData) -> float:
    import control
    import numpy as np

    pm = build_plant(model.plant)
    G = control.ss(pm.A, pm.B, pm.C * RAD2DEG, np.zeros((1, 1)))
    gm, _, _, _ = control.margin(model.K_p * G)
    return float(gm)


def evaluate_candidate(
    model: ModelData,
    cand: DriveCandidate,
    out: str | Path,
    seeds: Sequence[int],
    fit_area: bool = False,
) -> CandidateResult:
    """Calibrate, tune under the paper's protocol, compare and judge one candidate.

    ``model`` is the uncalibrated base model; the tuned sets go under ``out``.
    """
    m0 = cand.model(model)
    spec = load_tuning_spec("paper_protocol")
    cal = calibrate(m0, tune_spec=spec, fit_area=fit_area)  # L_u held: see calibrate
    wind = dataclasses.replace(
        m0.wind,
        k_T_override=cal.k_T,
        L_u=cal.L_u,
        admittance_area_override=cal.admittance_area,
    )
    m = m0.replace(wind=wind)
    sets = tune_protocol(m, out, spec=spec)
    cmp = run_comparison(m, sets.gains(), list(seeds))
    pm = build_plant(m.plant)
    p = m.plant
    return CandidateResult(
        candidate=cand,
        slew_deg_s=pm.slew_limit_rad_s() * RAD2DEG,
        velocity_constant=m.K_p * RAD2DEG * p.K_amp / (p.K_b * p.N),
        p_gain_margin=_p_gain_margin(m),
        calibration=cal,
        comparison=cmp,
        claims=tuple(judge_claims(cmp)),
    )


def run_reconstruction(
    model: ModelData,
    out: str | Path,
    seeds: Sequence[int],
    candidates: Sequence[DriveCandidate] = CANDIDATES,
    fit_area: bool = False,
    progress: Callable[[str], None] | None = None,
) -> list[CandidateResult]:
    """Every candidate in turn; each one's tuned sets in ``<out>/<index>/``."""
    results = []
    for i, cand in enumerate(candidates):
        if progress is not None:
            progress(cand.label)
        results.append(
            evaluate_candidate(model, cand, Path(out) / f"candidate_{i}", seeds, fit_area)
        )
    return results
