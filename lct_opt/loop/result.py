"""Typed options and results of the simulator: SimOptions, RunScore, SimResult.

Owns the dataclasses every simulation path returns. Must not simulate or score.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SimOptions:
    """Options of the simulator.

    Attributes
    ----------
    divergence_bound_deg : float
        A run whose |e| exceeds this is diverged, deg.
    compile : bool
        Compile with gcc (cached); False forces the interpreted Function.
    keep_traces : bool
        Keep the full traces in the result (False keeps only the scores).
    """

    divergence_bound_deg: float = 30.0
    compile: bool = True
    keep_traces: bool = True

    def __post_init__(self) -> None:
        if self.divergence_bound_deg <= 0:
            raise ValueError("divergence_bound_deg must be > 0 deg")


@dataclass(frozen=True)
class RunScore:
    """Scores of one run over the scoring window.

    Attributes
    ----------
    rms_arcsec, mean_arcsec, max_abs_arcsec : float
        RMS, mean and max |e| over the window, arcsec (NaN when diverged).
    diverged : bool
    t_diverged : float or None
        When the run left its bounds, s.
    reason : str
        Why it diverged ("" when it did not).
    t_switch : float or None
        First time fine tracking was active, s.
    sat_fraction : float
        Fraction of the window with the command saturated.
    peak_u : float
        Max |u_c| over the window, V.
    """

    rms_arcsec: float
    mean_arcsec: float
    max_abs_arcsec: float
    diverged: bool
    t_diverged: float | None
    reason: str
    t_switch: float | None
    sat_fraction: float
    peak_u: float


@dataclass(frozen=True)
class SimResult:
    """A batch of closed-loop runs on one time grid.

    Attributes
    ----------
    t : ndarray, (N,)
        Time grid t_k = k dt, s; values are those at t_k, inputs are held over [t_k, t_k+dt).
    theta_A_deg, e_arcsec, u_c, T_d, sat, fine : ndarray, (n_runs, N)
        Pointing angle (deg), error r - theta_A (arcsec), command (V), wind torque (N m),
        saturation flag, fine-tracking weight. Empty arrays when traces were not kept.
    signals : dict
        Other traces (``d_hat``, ``T_do`` in N m; ``u_d``, ``u_b`` in V), (n_runs, N).
    scores : list of RunScore
    window : tuple of float
        Scoring window, s.
    labels : list of str
        One label per run (scenario and seed).
    linear_spectral_radius : float
        Largest |eig| of the discrete fine-tracking loop (no saturation); < 1 is stable.
        For a batch with per-run inputs, the largest over the runs (each run is scored
        with its own).
    wall_s : float
        Wall time of the whole batch, s: the simulation and the scoring, and, from
        :func:`lct_opt.loop.runs.simulate`, the loop's inputs and the wind as well.
    compiled : bool
    wall_breakdown : dict
        Where ``wall_s`` went, s: ``kernel`` (the compiled runs), ``scoring`` (scores,
        stability, traces) and, from ``simulate``, ``setup`` (loop inputs, simulator) and
        ``wind`` (drawing the noise and realising the torque).
    """

    t: np.ndarray
    theta_A_deg: np.ndarray
    e_arcsec: np.ndarray
    u_c: np.ndarray
    T_d: np.ndarray
    sat: np.ndarray
    fine: np.ndarray
    signals: dict[str, np.ndarray]
    scores: list[RunScore]
    window: tuple[float, float]
    labels: list[str]
    linear_spectral_radius: float
    wall_s: float
    compiled: bool = True
    meta: dict = field(default_factory=dict)
    wall_breakdown: dict[str, float] = field(default_factory=dict)

    @property
    def rms_arcsec(self) -> np.ndarray:
        return np.array([s.rms_arcsec for s in self.scores])

    @property
    def diverged(self) -> np.ndarray:
        return np.array([s.diverged for s in self.scores])

    def summary(self) -> dict:
        """JSON-ready summary; per-run lists when there is more than one run."""

        def agg(vals: list[float]) -> float | None:
            arr = np.array(vals, dtype=float)
            return None if np.any(np.isnan(arr)) else float(np.mean(arr))

        out: dict = {
            "rms_arcsec": agg([s.rms_arcsec for s in self.scores]),
            "mean_arcsec": agg([s.mean_arcsec for s in self.scores]),
            "max_abs_arcsec": agg([s.max_abs_arcsec for s in self.scores]),
            "diverged": bool(any(s.diverged for s in self.scores)),
            "wall_s": self.wall_s,
            "wall_breakdown_s": dict(self.wall_breakdown),
            "compiled": self.compiled,
            "linear_spectral_radius": self.linear_spectral_radius,
            "window_s": list(self.window),
        }
        if any(s.diverged for s in self.scores):
            first = next(s for s in self.scores if s.diverged)
            out["t_diverged"] = first.t_diverged
            out["diverge_reason"] = first.reason
        out["runs"] = [
            {"label": lab, **{k: getattr(s, k) for k in RunScore.__dataclass_fields__}}
            for lab, s in zip(self.labels, self.scores, strict=True)
        ]
        out.update(self.meta)
        return out
