"""Calibration of the unknown wind constants (k_T, L_u) to the paper's published RMS.

Owns the fit and the overlay file it writes. The paper's mathematical-model RMS for
H-inf+LQR-DOB is 1.9860 arcsec at (15, 6) and 7.8560 arcsec at (20, 10) (seed §4.2 B).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize

from lct_opt.controllers.gains import GainSet
from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.simulator import SimOptions
from lct_opt.model.calibration import CalibrationFile
from lct_opt.model.paper import TABLE5_ARCSEC as PAPER_TARGETS
from lct_opt.model.paper import TUNED_LAMBDA_S
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import load_scenario

PAPER_LAMBDA = {n: TUNED_LAMBDA_S[n] for n in PAPER_TARGETS}
"""DOB filter time constants of the paper's mathematical model for the target cases, s."""


@dataclass(frozen=True)
class CalibrationResult:
    """Fitted wind constants.

    Attributes
    ----------
    k_T : float
        Calibrated wind-to-torque factor, N m s^2/m^2.
    L_u : float
        Calibrated Davenport length scale, m.
    k_T_physical, L_u_physical : float
        The model file's values, same units.
    targets, achieved : dict
        Scenario to RMS, arcsec.
    residual : float
        Max |achieved/target - 1| over the targets.
    controller : str
    seeds : list of int
    converged : bool
        Whether both targets were met to 0.1 %.
    wall_s : float
    gains : dict
        Gain set used per target case (tuned inside the fit when asked).
    """

    k_T: float
    L_u: float
    k_T_physical: float
    L_u_physical: float
    targets: dict[str, float]
    achieved: dict[str, float]
    residual: float
    controller: str
    seeds: list[int]
    converged: bool
    wall_s: float
    gains: dict = dataclasses.field(default_factory=dict)

    def file(self, model: ModelData) -> CalibrationFile:
        """The calibration file of this fit (``model`` is the uncalibrated model fitted on)."""
        return CalibrationFile(
            self.k_T,
            self.L_u,
            {
                "method": f"k_T and L_u fitted so that {self.controller} reproduces the paper's "
                "mathematical-model RMS (seed §4.2 B)",
                "controller": self.controller,
                "seeds": list(self.seeds),
                "k_T_physical": self.k_T_physical,
                "L_u_physical": self.L_u_physical,
                "targets_arcsec": dict(self.targets),
                "achieved_arcsec": {k: round(v, 6) for k, v in self.achieved.items()},
                "max_relative_residual": float(f"{self.residual:.3e}"),
                "converged": self.converged,
                "base_model_hash": model.base_hash,
                "gains": {n: dict(g) for n, g in self.gains.items()},
            },
        )


def _rms(
    model: ModelData,
    k_T: float,
    L_u: float,
    controller: str,
    gains: GainSet | dict[str, GainSet],
    seeds: list[int],
    hinf,
) -> dict[str, float]:
    wind = dataclasses.replace(model.wind, k_T_override=k_T, L_u=L_u)
    m = model.replace(wind=wind)
    out = {}
    for name in PAPER_TARGETS:
        g = gains.get(name, GainSet()) if isinstance(gains, dict) else gains
        setup = setup_controller(controller, g, hinf, model=m)
        res = simulate(setup, load_scenario(name), m, seeds, options=SimOptions(keep_traces=False))
        if any(s.diverged for s in res.scores):
            raise RuntimeError(f"{controller} diverged on {name} during calibration")
        out[name] = float(np.mean([s.rms_arcsec for s in res.scores]))
    return out


def _fit_constants(
    model: ModelData,
    controller: str,
    gains: dict[str, GainSet],
    seeds: list[int],
    hinf,
    k0: float,
    L0: float,
    L_u_range: tuple[float, float],
    progress: Callable[[dict], None] | None = None,
) -> tuple[float, float, dict[str, float]]:
    """Least squares on log(achieved/target) over (log k_T, log L_u), within bounds.

    ``progress`` gets ``{"stage": "fit", "evals": n}`` after each evaluation of the residual.
    """
    names = list(PAPER_TARGETS)
    targets = np.array([PAPER_TARGETS[n] for n in names])
    evals = 0

    def resid(z: np.ndarray) -> np.ndarray:
        nonlocal evals
        try:
            r = _rms(model, math.exp(z[0]), math.exp(z[1]), controller, gains, seeds, hinf)
        except RuntimeError:
            return np.full(len(names), 10.0)
        finally:
            evals += 1
            if progress is not None:
                progress({"stage": "fit", "evals": evals})
        return np.log(np.array([r[n] for n in names]) / targets)

    if progress is not None:
        progress({"stage": "fit", "evals": 0})

    # Start: level from k_T (RMS scales with k_T in the linear regime) at the given L_u.
    r0 = _rms(model, k0, L0, controller, gains, seeds, hinf)
    level = float(np.mean(np.log(np.array([r0[n] for n in names]) / targets)))
    z0 = np.array([math.log(k0) - level, math.log(L0)])
    lo = [math.log(k0) - math.log(1e3), math.log(L_u_range[0])]
    hi = [math.log(k0) + math.log(1e3), math.log(L_u_range[1])]
    z0 = np.clip(z0, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
    sol = scipy.optimize.least_squares(
        resid, z0, bounds=(lo, hi), diff_step=1e-3, xtol=1e-10, ftol=1e-10, max_nfev=60
    )
    k_T, L_u = math.exp(sol.x[0]), math.exp(sol.x[1])
    return k_T, L_u, _rms(model, k_T, L_u, controller, gains, seeds, hinf)


def calibrate(
    model: ModelData,
    controller: str = "hinf+lqrdob",
    gains: GainSet | None = None,
    seeds: list[int] | None = None,
    hinf=None,
    L_u_range: tuple[float, float] = (100.0, 5000.0),
    gains_per_scenario: dict[str, GainSet] | None = None,
    tune_spec=None,
    rounds: int = 2,
    progress: Callable[[dict], None] | None = None,
) -> CalibrationResult:
    """Fit k_T and L_u to the paper's two published RMS values.

    A bounded least-squares fit of log(RMS/target) at both cases over (log k_T, log L_u);
    in the linear fine-tracking regime the level follows k_T and the ratio
    RMS(20, 10)/RMS(15, 6) follows L_u, so the two are well separated. ``model`` must be
    uncalibrated. Unless ``gains_per_scenario`` is given, each target case uses the base gain
    set with the paper's own lambda for that case (:data:`PAPER_LAMBDA`). The L_u range is
    that of the Davenport filter fit.

    With ``tune_spec`` (a TuningSpec), the DOB-CPC parameters are tuned inside the fit, as
    the paper tuned them case by case: each round tunes both target cases at the current
    constants, then refits the constants with those gains.

    ``progress``, when given, gets a dict per step: ``{"stage": "fit", "evals": n}`` in the
    fit, and the tuner's reports (:data:`lct_opt.tuning.optimizers.ProgressFn`) with the
    stage prefixed by the target case (``"v15-a6 cma"``) while tuning.
    """
    t0 = time.perf_counter()
    base = gains or GainSet()
    per = (
        {n: base.replace(lam=PAPER_LAMBDA[n]) for n in PAPER_TARGETS}
        if gains_per_scenario is None
        else dict(gains_per_scenario)
    )
    seeds = list(range(8)) if seeds is None else list(seeds)
    k_T, L_u = model.wind.k_T_physical, model.wind.L_u
    n_rounds = rounds if tune_spec is not None else 1
    for _ in range(n_rounds):
        if tune_spec is not None:
            per = _tune_targets(model, k_T, L_u, per, tune_spec, hinf, progress)
        k_T, L_u, ach = _fit_constants(
            model, controller, per, seeds, hinf, k_T, L_u, L_u_range, progress
        )
    resid = max(abs(ach[n] / PAPER_TARGETS[n] - 1) for n in PAPER_TARGETS)
    return CalibrationResult(
        k_T,
        L_u,
        model.wind.k_T_physical,
        model.wind.L_u,
        dict(PAPER_TARGETS),
        ach,
        resid,
        controller,
        seeds,
        resid < 1e-3,
        time.perf_counter() - t0,
        {n: g.as_dict() for n, g in per.items()},
    )


def _tune_targets(
    model: ModelData,
    k_T: float,
    L_u: float,
    start: dict[str, GainSet],
    spec,
    hinf,
    progress: Callable[[dict], None] | None = None,
) -> dict[str, GainSet]:
    from lct_opt.tuning.objective import TuningObjective
    from lct_opt.tuning.optimizers import tune

    wind = dataclasses.replace(model.wind, k_T_override=k_T, L_u=L_u)
    m = model.replace(wind=wind)
    out = {}
    for name in PAPER_TARGETS:
        sc = [load_scenario(name)]
        obj = TuningObjective(spec, sc, m, start[name], hinf)
        held = TuningObjective(spec, sc, m, start[name], hinf, seeds=spec.heldout_seeds)
        report = None
        if progress is not None:

            def report(info: dict, name: str = name) -> None:
                progress({**info, "stage": f"{name} {info['stage']}"})

        out[name] = tune(obj, held, progress=report).gains
    return out


def write_calibration(result: CalibrationResult, model: ModelData, path: str | Path) -> Path:
    """Write the calibration file of a fit to ``path`` (never into the package)."""
    return result.file(model).write(path)
