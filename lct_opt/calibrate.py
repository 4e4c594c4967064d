"""Calibration of the unknown wind constants (k_T, L_u) to the paper's published RMS.

Owns the fit and the overlay file it writes. The paper's mathematical-model RMS for
H-inf+LQR-DOB is 1.9860 arcsec at (15, 6) and 7.8560 arcsec at (20, 10) (seed §4.2 B).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize

from .atomic import atomic_write_text
from .experiment import setup_controller, simulate
from .gains import GainSet
from .params import DEFAULT_CALIBRATION_FILE, ModelData
from .scenario import load_scenario
from .simulate import SimOptions

PAPER_TARGETS = {"v15-a6": 1.9860, "v20-a10": 7.8560}
"""Published mathematical-model RMS of H-inf+LQR-DOB, arcsec (seed §4.2 B, Table 5)."""

PAPER_LAMBDA = {"v15-a6": 0.002, "v20-a10": 0.003}
"""DOB filter time constants of the paper's mathematical model for those cases, s (seed §4.2
B: "change lambda from 0.002 to 0.01 ... from 0.003 to 0.02")."""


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
    ratio_reachable : bool
        Whether the target ratio RMS(20,10)/RMS(15,6) lies in the L_u search range.
    wall_s : float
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
    ratio_reachable: bool
    wall_s: float

    def to_toml(self, model: ModelData) -> str:
        ach = ", ".join(f'"{k}" = {v:.6f}' for k, v in self.achieved.items())
        tgt = ", ".join(f'"{k}" = {v:.4f}' for k, v in self.targets.items())
        return (
            "# Calibrated wind constants, written by `lct-opt calibrate`. Delete this file to\n"
            "# return to the physical constants of lct_azimuth.toml.\n\n"
            "[calibrated]\n"
            f"k_T = {self.k_T!r}   # N m s^2/m^2 (physical {self.k_T_physical:.6g})\n"
            f"L_u = {self.L_u!r}   # m (physical {self.L_u_physical:.6g})\n\n"
            "[provenance]\n"
            f"method = \"k_T and L_u fitted so that {self.controller} reproduces the paper's "
            'mathematical-model RMS (seed §4.2 B)"\n'
            f'controller = "{self.controller}"\n'
            f"seeds = {self.seeds}\n"
            f"targets_arcsec = {{ {tgt} }}\n"
            f"achieved_arcsec = {{ {ach} }}\n"
            f"max_relative_residual = {self.residual:.3e}\n"
            f'base_model_hash = "{model.hash}"\n'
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
        setup = setup_controller(controller, g, hinf)
        res = simulate(setup, load_scenario(name), m, seeds, options=SimOptions(keep_traces=False))
        if any(s.diverged for s in res.scores):
            raise RuntimeError(f"{controller} diverged on {name} during calibration")
        out[name] = float(np.mean([s.rms_arcsec for s in res.scores]))
    return out


def calibrate(
    model: ModelData,
    controller: str = "hinf+lqrdob",
    gains: GainSet | None = None,
    seeds: list[int] | None = None,
    hinf=None,
    L_u_range: tuple[float, float] = (100.0, 5000.0),
    gains_per_scenario: dict[str, GainSet] | None = None,
) -> CalibrationResult:
    """Fit k_T and L_u to the paper's two published RMS values.

    The ratio RMS(20, 10)/RMS(15, 6) does not depend on k_T in the linear fine-tracking
    regime (all torque scales with k_T), so L_u is found first by a bracketed root search on
    the ratio, then k_T by a secant search on the level. ``model`` must be uncalibrated.
    Unless ``gains_per_scenario`` is given, each target case uses the base gain set with the
    paper's own lambda for that case (:data:`PAPER_LAMBDA`). The L_u range is that of the
    Davenport filter fit.
    """
    t0 = time.perf_counter()
    base = gains or GainSet()
    gains = (
        {n: base.replace(lam=PAPER_LAMBDA[n]) for n in PAPER_TARGETS}
        if (gains_per_scenario is None)
        else gains_per_scenario
    )
    seeds = list(range(8)) if seeds is None else list(seeds)
    (sa, ta), (sb, tb) = PAPER_TARGETS.items()
    target_ratio = tb / ta
    k0 = model.wind.k_T_physical

    def log_ratio_err(logL: float) -> float:
        r = _rms(model, k0, math.exp(logL), controller, gains, seeds, hinf)
        return math.log(r[sb] / r[sa]) - math.log(target_ratio)

    lo, hi = math.log(L_u_range[0]), math.log(L_u_range[1])
    grid = np.linspace(lo, hi, 9)
    errs = [log_ratio_err(x) for x in grid]
    reachable = False
    best = grid[int(np.argmin(np.abs(errs)))]
    for i in range(len(grid) - 1):
        if errs[i] == 0 or errs[i] * errs[i + 1] < 0:
            best = scipy.optimize.brentq(log_ratio_err, grid[i], grid[i + 1], xtol=1e-4)
            reachable = True
            break
    L_u = math.exp(best)

    def level_err(logk: float) -> float:
        r = _rms(model, math.exp(logk), L_u, controller, gains, seeds, hinf)
        return math.log(r[sa] * r[sb]) - math.log(ta * tb)

    r0 = _rms(model, k0, L_u, controller, gains, seeds, hinf)
    logk = math.log(k0) - 0.5 * math.log(r0[sa] * r0[sb] / (ta * tb))
    logk = scipy.optimize.newton(level_err, logk, tol=1e-6, maxiter=20)
    k_T = math.exp(logk)
    ach = _rms(model, k_T, L_u, controller, gains, seeds, hinf)
    resid = max(abs(ach[n] / PAPER_TARGETS[n] - 1) for n in PAPER_TARGETS)
    return CalibrationResult(
        k_T,
        L_u,
        k0,
        model.wind.L_u,
        dict(PAPER_TARGETS),
        ach,
        resid,
        controller,
        seeds,
        reachable,
        time.perf_counter() - t0,
    )


def write_calibration(
    result: CalibrationResult, model: ModelData, path: str | Path = DEFAULT_CALIBRATION_FILE
) -> Path:
    """Write the overlay that :func:`lct_opt.params.load_model` applies by default."""
    return atomic_write_text(path, result.to_toml(model))
