"""The typed report of a tuning run's hard constraints: figures per plant, checks, feasibility.

Owns :class:`PlantFigures`, :class:`ConstraintCheck`, :class:`ConstraintReport` (what a gain
set's provenance records) and :class:`InfeasibleError`. Must not evaluate loops: the figures
come from lct_opt.tuning.constraints.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from lct_opt.io.errors import LctOptError


class InfeasibleError(LctOptError):
    """No candidate satisfied a tuning spec's hard constraints.

    Attributes
    ----------
    report : ConstraintReport or None
        The constraints at the least-violating candidate.
    """

    def __init__(self, message: str, report: ConstraintReport | None = None) -> None:
        super().__init__(message)
        self.report = report


@dataclass(frozen=True)
class PlantFigures:
    """The constrained figures of one loop on one plant (NaN where not evaluated).

    Attributes
    ----------
    index : int
        Ensemble number (-1: nominal).
    modulus_margin : float
        min |1 + L|, 1.
    modulus_frequency : float
        Where, rad/s.
    gain_margin : float
        At the first phase crossover above the first gain crossover, dB (inf without one).
    phase_margin : float
        At the first gain crossover, deg (inf without one).
    stability : float
        Slowest decay rate -ln(spectral radius)/dt, 1/s (< 0: unstable).
    controller_gain : float
        Max |u_c/theta_A| above the bounded frequency, V/deg (the controller's, on every plant).
    encoder : float
        Stationary RMS pointing error from encoder quantisation, arcsec (inf when unstable).
    """

    index: int
    modulus_margin: float
    modulus_frequency: float
    gain_margin: float
    phase_margin: float
    stability: float
    controller_gain: float
    encoder: float

    def value(self, name: str) -> float:
        return float(getattr(self, name))


@dataclass(frozen=True)
class ConstraintCheck:
    """How one constraint holds at a candidate.

    Attributes
    ----------
    name, unit, kind : str
    nominal_bound : float
    ensemble_bound : float or None
    nominal_value : float
        The figure on the nominal plant.
    ensemble_worst : float or None
        The worst figure over the ensemble (None when the ensemble is not bounded).
    worst_plant : int
        Where the smallest slack is (-1: nominal).
    slack : float
        Smallest slack over the bounded plants, in the unit (< 0: violated).
    relative_slack : float
        ``slack`` over the constraint's scale, 1.
    holds, active : bool
        Holds everywhere; and its relative slack is within the spec's ``active_tol``.
    violation : float
        Sum over plants of the normalised shortfalls, 1 (0 when it holds).
    """

    name: str
    unit: str
    kind: str
    nominal_bound: float
    ensemble_bound: float | None
    nominal_value: float
    ensemble_worst: float | None
    worst_plant: int
    slack: float
    relative_slack: float
    holds: bool
    active: bool
    violation: float

    def text(self) -> str:
        sign = ">=" if self.kind == "min" else "<="
        where = "nominal plant" if self.worst_plant < 0 else f"ensemble plant {self.worst_plant}"
        b = self.nominal_bound if self.worst_plant < 0 else self.ensemble_bound
        v = self.nominal_value if self.worst_plant < 0 else self.ensemble_worst
        return f"{self.name} {sign} {b:g} {self.unit}: {v:.4g} on the {where}"


@dataclass(frozen=True)
class ConstraintReport:
    """The hard constraints at one candidate.

    Attributes
    ----------
    checks : tuple of ConstraintCheck
    plants : tuple of PlantFigures
        Nominal first, then the ensemble.
    refined : bool
        Crossings and extrema refined (the final report), or on the optimiser's grid.
    synthesis_error : str
        Why the H-inf synthesis failed at this candidate ("" when it did not).
    """

    checks: tuple[ConstraintCheck, ...]
    plants: tuple[PlantFigures, ...]
    refined: bool = False
    synthesis_error: str = ""

    @property
    def feasible(self) -> bool:
        return not self.synthesis_error and all(c.holds for c in self.checks)

    @property
    def violation(self) -> float:
        """Total normalised violation (a failed synthesis counts as 1e3)."""
        return 1e3 if self.synthesis_error else float(sum(c.violation for c in self.checks))

    @property
    def active(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.checks if c.active)

    def check(self, name: str) -> ConstraintCheck | None:
        return next((c for c in self.checks if c.name == name), None)

    def failure_text(self) -> str:
        """The violated constraints, most violated first."""
        if self.synthesis_error:
            return f"H-inf synthesis failed: {self.synthesis_error}"
        bad = sorted((c for c in self.checks if not c.holds), key=lambda c: -c.violation)
        return "; ".join(c.text() for c in bad)

    def to_dict(self) -> dict[str, Any]:
        """The report as the gain set's provenance records it (strict JSON after finite_or_none)."""
        from lct_opt.io.atomic import finite_or_none

        def clean(d: dict[str, Any]) -> dict[str, Any]:
            return {k: finite_or_none(v) if isinstance(v, float) else v for k, v in d.items()}

        return {
            "feasible": self.feasible,
            "active": list(self.active),
            "refined": self.refined,
            "synthesis_error": self.synthesis_error,
            "checks": [clean(dataclasses.asdict(c)) for c in self.checks],
            "plants": [clean(dataclasses.asdict(p)) for p in self.plants],
        }


def synthesis_failure(message: str) -> ConstraintReport:
    """The report of a candidate whose H-inf synthesis failed (infeasible by definition)."""
    return ConstraintReport((), (), False, message or "synthesis failed")
