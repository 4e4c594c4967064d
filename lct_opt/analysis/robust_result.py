"""Typed results of a plant Monte Carlo: per-plant scores, their statistics, the whole run.

Owns :class:`SampleResult`, :class:`RobustStats`, :class:`RobustResult` and the empirical
quantile they use. Must not sample plants, evaluate loops or render: lct_opt.analysis.robust
produces these results and lct_opt.report.robust renders them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

METRICS = ("stationary", "simulated")
"""Per-plant RMS figures: exact stationary (linear loop) or simulated (compiled simulator)."""


# ------------------------------------------------------------------------ per plant


@dataclass(frozen=True)
class SampleResult:
    """Scores of one controller on one sampled plant.

    Attributes
    ----------
    index : int
        Sample number (-1: the nominal plant).
    values : dict
        Sampled parameter values, SI units (and ``mode3_*`` for the extra mode).
    stable_7 : bool
        Linear fine-tracking loop on the 7-state sampled plant stable.
    spectral_radius_7 : float
        Of that loop, 1.
    stable : bool
        Linear loop on the true plant (with the extra mode when sampled) stable.
    spectral_radius : float
        Of that loop, 1.
    stationary_rms : float
        Exact stationary RMS on the true plant, mean over scenarios, arcsec (inf if unstable).
    stationary_rms_7 : float
        The same on the 7-state plant, arcsec.
    sim_rms : tuple of float
        Simulated window RMS per (scenario, seed), scenario-major, arcsec (NaN where
        diverged; empty when the spec does not simulate).
    sim_diverged : tuple of bool
        Per (scenario, seed).
    sim_has_extra_mode : bool
        The simulated runs had the sampled extra mode in their plant (9 states); False
        when the plant has none or nothing was simulated.
    """

    index: int
    values: dict[str, float]
    stable_7: bool
    spectral_radius_7: float
    stable: bool
    spectral_radius: float
    stationary_rms: float
    stationary_rms_7: float
    sim_rms: tuple[float, ...] = ()
    sim_diverged: tuple[bool, ...] = ()
    sim_has_extra_mode: bool = False

    @property
    def simulated(self) -> bool:
        return bool(self.sim_rms)

    @property
    def sim_mean(self) -> float:
        """Mean simulated RMS over (scenario, seed), arcsec; inf if any run diverged."""
        if not self.sim_rms:
            return math.nan
        if any(self.sim_diverged):
            return math.inf
        return float(np.mean(self.sim_rms))

    def metric(self, name: str) -> float:
        """Per-plant RMS for ``"stationary"`` or ``"simulated"``, arcsec (inf: failed)."""
        if name == "stationary":
            return self.stationary_rms if self.stable else math.inf
        if name == "simulated":
            return self.sim_mean
        raise ValueError(f"metric must be one of {METRICS}")


# ---------------------------------------------------------------------- statistics


def _quantile(vals: np.ndarray, q: float) -> float:
    """Empirical quantile (inverted CDF: a sample value, no interpolation; inf allowed)."""
    if vals.size == 0:
        return math.nan
    return float(np.quantile(vals, q, method="inverted_cdf"))


@dataclass(frozen=True)
class RobustStats:
    """Distribution of a per-plant RMS over the sampled plants.

    Failed plants (unstable linear loop for ``stationary``, a diverged run for
    ``simulated``) count as an infinite RMS: they fail the requirement and pull the upper
    quantiles up. Quantiles are empirical (inverted CDF).

    Attributes
    ----------
    metric : str
        ``"stationary"`` or ``"simulated"``.
    n : int
        Plants.
    stable_fraction : float
        Plants that did not fail, 1.
    median, p90, worst : float
        Of the per-plant RMS, arcsec (inf when failed plants reach the quantile).
    pass_rate : float
        Plants with RMS below the requirement, 1.
    requirement_arcsec : float
    nominal : float
        The nominal plant's RMS, arcsec.
    """

    metric: str
    n: int
    stable_fraction: float
    median: float
    p90: float
    worst: float
    pass_rate: float
    requirement_arcsec: float
    nominal: float


@dataclass(frozen=True)
class RobustResult:
    """A plant Monte Carlo of one controller and gain set.

    Attributes
    ----------
    label : str
        Gain-set label.
    controller : str
    spec_name, spec_hash : str
    scenarios : tuple of str
    seeds : tuple of int
    requirement_arcsec : float
    extra_mode : bool
        The spec sampled the unmodelled mode (in the linear, stationary and, when simulated,
        the simulated figures).
    nominal : SampleResult
        The nominal plant through the public API.
    samples : tuple of SampleResult
    wall_s : float
        Wall time, s.
    """

    label: str
    controller: str
    spec_name: str
    spec_hash: str
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    requirement_arcsec: float
    extra_mode: bool
    nominal: SampleResult
    samples: tuple[SampleResult, ...]
    wall_s: float = field(default=0.0, compare=False)

    @property
    def linear_stable_fraction(self) -> float:
        """Plants whose linear loop on the true plant is stable, 1."""
        return float(np.mean([s.stable for s in self.samples]))

    @property
    def linear_stable_fraction_7(self) -> float:
        """Plants whose linear loop on the 7-state sampled plant is stable, 1."""
        return float(np.mean([s.stable_7 for s in self.samples]))

    @property
    def simulated(self) -> bool:
        return bool(self.samples) and self.samples[0].simulated

    def stats(self, metric: str = "simulated") -> RobustStats:
        """Statistics of ``metric`` (``"stationary"`` or ``"simulated"``) over the plants."""
        vals = np.array([s.metric(metric) for s in self.samples], dtype=float)
        ok = np.isfinite(vals)
        return RobustStats(
            metric=metric,
            n=int(vals.size),
            stable_fraction=float(np.mean(ok)) if vals.size else math.nan,
            median=_quantile(vals, 0.5),
            p90=_quantile(vals, 0.9),
            worst=float(np.max(vals)) if vals.size else math.nan,
            pass_rate=float(np.mean(ok & (vals < self.requirement_arcsec))),
            requirement_arcsec=self.requirement_arcsec,
            nominal=self.nominal.metric(metric),
        )

    def to_dict(self) -> dict:
        metrics = ["stationary"] + (["simulated"] if self.simulated else [])
        return {
            "label": self.label,
            "controller": self.controller,
            "spec": {"name": self.spec_name, "hash": self.spec_hash},
            "scenarios": list(self.scenarios),
            "seeds": list(self.seeds),
            "requirement_arcsec": self.requirement_arcsec,
            "extra_mode": self.extra_mode,
            "extra_mode_simulated": self.extra_mode and self.simulated,
            "linear_stable_fraction": self.linear_stable_fraction,
            "linear_stable_fraction_7_state": self.linear_stable_fraction_7,
            "stats": {m: self.stats(m).__dict__ for m in metrics},
            "nominal": self.nominal.__dict__,
            "samples": [s.__dict__ for s in self.samples],
        }
