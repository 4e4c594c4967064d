"""Calibration of the unknown wind constants to the paper's published RMS, on expectations.

Owns the fit of k_T (and, when asked, L_u and the admittance area within 30 % of the
geometric one) so that the expected RMS of H-inf+LQR-DOB meets Table 5's 1.9860 arcsec at
(15, 6) and 7.8560 arcsec at (20, 10) (seed §4.2 B), with the DOB-CPC tuned inside the fit
under the paper's protocol (L2, lambda, R tuned; Q, k_b, k_f, delta_h held). Must not write
anywhere but the calibration file it is given.

How the fit runs. The exact stationary RMS (:mod:`lct_opt.analysis.stationary`, milliseconds
per point) drives a bounded least squares on ``log(E[RMS] / target)``; the expectation of
the simulated window RMS under the paper's per-realisation scaling (Eq. 35) differs from it
by a few per cent (the window is 10 s and each realisation has its own scale), so each round
measures that ratio with 128 simulated seeds at the current point and fits the corrected
stationary RMS. The published values are likely single realisations: the result reports the
seed-to-seed spread of one 20 s window beside them, on seeds the fit never saw.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.optimize

from lct_opt.controllers.gains import GainSet, load_gains
from lct_opt.io.seeds import seed_text
from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.simulator import SimOptions
from lct_opt.model.calibration import FIT_SEEDS, REPORT_SEEDS, CalibrationFile
from lct_opt.model.paper import PROTOCOL_FIXED, TUNED_LAMBDA_S
from lct_opt.model.paper import TABLE5_ARCSEC as PAPER_TARGETS
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import load_scenario

AREA_RANGE = (0.7, 1.3)
"""Admittance area bounds, relative to the model file's area, when it is fitted."""

L_U_RANGE = (100.0, 5000.0)
"""L_u bounds, m: the range of the Davenport filter fit."""

CONVERGED_RTOL = 0.05
"""Both targets met in expectation within 5 % counts as converged."""


@dataclass(frozen=True)
class TargetResult:
    """The calibrated model at one Table 5 case.

    Attributes
    ----------
    scenario : str
    target : float
        Table 5's value, arcsec.
    mean : float
        Expected RMS (mean over :data:`REPORT_SEEDS`), arcsec.
    std, p10, p90, lo, hi : float
        Spread of a single 20 s window's RMS over those seeds: standard deviation, 10th and
        90th percentiles, minimum and maximum, arcsec.
    stationary : float
        The exact stationary RMS at the calibrated point, arcsec.
    """

    scenario: str
    target: float
    mean: float
    std: float
    p10: float
    p90: float
    lo: float
    hi: float
    stationary: float

    @property
    def residual(self) -> float:
        """mean / target - 1."""
        return self.mean / self.target - 1.0


@dataclass(frozen=True)
class CalibrationResult:
    """Fitted wind constants and how well they meet Table 5.

    Attributes
    ----------
    k_T, L_u : float
        Calibrated torque factor (N m s^2/m^2) and length scale (m).
    admittance_area : float or None
        Calibrated admittance area, m^2 (None when not fitted).
    k_T_physical, L_u_physical, area_physical : float
        The model file's values, same units.
    targets : tuple of TargetResult
    controller : str
    converged : bool
        Both expectations within :data:`CONVERGED_RTOL` of Table 5.
    wall_s : float
        Run-dependent; the CLI writes it to the run file.
    gains : dict
        Gain set per target case (tuned inside the fit under the paper's protocol).
    ratio_spread : dict
        The ratio RMS(20, 10) / RMS(15, 6) of pairs of single windows: its mean, and the
        fraction of pairs reaching the paper's 3.956.
    correction : tuple of float
        Last round's simulated-over-stationary ratio per target case (fit seeds), 1.
    fit_seeds, report_seeds : tuple of int
        Seeds of the simulated correction and of the reported expectations (disjoint).
    """

    k_T: float
    L_u: float
    admittance_area: float | None
    k_T_physical: float
    L_u_physical: float
    area_physical: float
    targets: tuple[TargetResult, ...]
    controller: str
    converged: bool
    wall_s: float
    gains: dict = field(default_factory=dict)
    ratio_spread: dict = field(default_factory=dict)
    correction: tuple[float, ...] = ()
    fit_seeds: tuple[int, ...] = FIT_SEEDS
    report_seeds: tuple[int, ...] = REPORT_SEEDS

    @property
    def residual(self) -> float:
        """Largest |mean/target - 1| over the targets."""
        return max(abs(t.residual) for t in self.targets)

    def file(self, model: ModelData) -> CalibrationFile:
        """The calibration file of this fit (``model`` is the uncalibrated model fitted on)."""
        return CalibrationFile(
            self.k_T,
            self.L_u,
            self.admittance_area,
            provenance={
                "method": "k_T"
                + (" and L_u" if self.L_u != self.L_u_physical else "")
                + (" and the admittance area" if self.admittance_area else "")
                + f" fitted so that the expected RMS of {self.controller} meets the paper's "
                "mathematical-model values (seed §4.2 B), tuned under the paper's protocol "
                "inside the fit",
                "controller": self.controller,
                "fit_seeds": seed_text(self.fit_seeds),
                "report_seeds": seed_text(self.report_seeds),
                "k_T_physical": self.k_T_physical,
                "L_u_physical": self.L_u_physical,
                "area_physical_m2": self.area_physical,
                "targets_arcsec": {t.scenario: t.target for t in self.targets},
                "expected_arcsec": {t.scenario: round(t.mean, 6) for t in self.targets},
                "single_window_p10_p90_arcsec": {
                    t.scenario: [round(t.p10, 4), round(t.p90, 4)] for t in self.targets
                },
                "max_relative_residual": float(f"{self.residual:.3e}"),
                "converged": self.converged,
                "base_model_hash": model.base_hash,
                "gains": {n: dict(g) for n, g in self.gains.items()},
            },
        )


@dataclass(frozen=True)
class _Free:
    """Which constants the fit moves: k_T always; L_u and the area when asked."""

    L_u: bool
    area: bool

    def start(self, model: ModelData) -> np.ndarray:
        z = [math.log(model.wind.k_T_physical)]
        z += [math.log(model.wind.L_u)] if self.L_u else []
        z += [0.0] if self.area else []
        return np.array(z)

    def bounds(self, model: ModelData) -> tuple[list[float], list[float]]:
        k0 = math.log(model.wind.k_T_physical)
        lo, hi = [k0 - math.log(1e3)], [k0 + math.log(1e3)]
        if self.L_u:
            lo.append(math.log(L_U_RANGE[0]))
            hi.append(math.log(L_U_RANGE[1]))
        if self.area:
            lo.append(math.log(AREA_RANGE[0]))
            hi.append(math.log(AREA_RANGE[1]))
        return lo, hi

    def apply(self, model: ModelData, z: np.ndarray) -> ModelData:
        i = 1
        L_u = model.wind.L_u
        if self.L_u:
            L_u, i = float(math.exp(z[i])), i + 1
        area = float(model.wind.area * math.exp(z[i])) if self.area else None
        wind = dataclasses.replace(
            model.wind,
            k_T_override=float(math.exp(z[0])),
            L_u=L_u,
            admittance_area_override=area,
        )
        return model.replace(wind=wind)


def _stationary(model: ModelData, controller: str, gains: dict[str, GainSet], hinf) -> np.ndarray:
    from lct_opt.analysis.stationary import stationary_rms

    out = []
    for name in PAPER_TARGETS:
        setup = setup_controller(controller, gains[name], hinf, model=model)
        st = stationary_rms(setup, model, load_scenario(name))
        out.append(st.rms_arcsec if st.stable else math.inf)
    return np.array(out)


def _simulated(
    model: ModelData, controller: str, gains: dict[str, GainSet], seeds: Sequence[int], hinf
) -> dict[str, np.ndarray]:
    """Window RMS per seed at the target cases (NaN where a run diverged)."""
    out = {}
    for name in PAPER_TARGETS:
        setup = setup_controller(controller, gains[name], hinf, model=model)
        res = simulate(
            setup, load_scenario(name), model, list(seeds), options=SimOptions(keep_traces=False)
        )
        out[name] = np.array([s.rms_arcsec for s in res.scores])
    return out


def _fit(
    model: ModelData,
    controller: str,
    gains: dict[str, GainSet],
    hinf,
    z0: np.ndarray,
    corr: np.ndarray,
    free: _Free,
    progress: Callable[[dict], None] | None = None,
) -> np.ndarray:
    """Least squares on log(corr * stationary / target) within the bounds.

    ``progress`` gets ``{"stage": "fit", "evals": n}`` after each evaluation of the residual.
    """
    targets = np.array(list(PAPER_TARGETS.values()))
    evals = 0

    def resid(z: np.ndarray) -> np.ndarray:
        nonlocal evals
        evals += 1
        if progress is not None:
            progress({"stage": "fit", "evals": evals})
        r = corr * _stationary(free.apply(model, z), controller, gains, hinf)
        if not np.all(np.isfinite(r)):
            return np.full(targets.size, 10.0)
        return np.log(r / targets)

    lo, hi = free.bounds(model)
    start = np.clip(z0, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
    sol = scipy.optimize.least_squares(
        resid, start, bounds=(lo, hi), diff_step=1e-4, xtol=1e-12, ftol=1e-12, max_nfev=200
    )
    return sol.x


def _tune(
    model: ModelData,
    controller: str,
    start: dict[str, GainSet],
    spec,
    hinf,
    progress: Callable[[dict], None] | None = None,
) -> dict:
    """Tune both target cases; the tuner's reports go to ``progress`` with the case prefixed."""
    from lct_opt.tuning.run import tune

    sp = dataclasses.replace(spec, controller=controller)
    out = {}
    for name in PAPER_TARGETS:
        report = None
        if progress is not None:

            def report(info: dict, name: str = name) -> None:
                progress({**info, "stage": f"{name} {info['stage']}"})

        out[name] = tune(load_scenario(name), sp, model, start[name], hinf, progress=report)[
            1
        ].gains
    return out


def _targets(
    model: ModelData, controller: str, gains: dict[str, GainSet], hinf, seeds: Sequence[int]
) -> tuple[tuple[TargetResult, ...], dict]:
    sim = _simulated(model, controller, gains, seeds, hinf)
    stat = _stationary(model, controller, gains, hinf)
    rows = []
    for (name, target), st in zip(PAPER_TARGETS.items(), stat, strict=True):
        v = sim[name]
        rows.append(
            TargetResult(
                name,
                target,
                float(np.mean(v)),
                float(np.std(v, ddof=1)),
                float(np.percentile(v, 10)),
                float(np.percentile(v, 90)),
                float(np.min(v)),
                float(np.max(v)),
                float(st),
            )
        )
    a, b = (sim[n] for n in PAPER_TARGETS)
    ratio = b[:, None] / a[None, :]  # every pair of single windows
    paper = PAPER_TARGETS["v20-a10"] / PAPER_TARGETS["v15-a6"]
    spread = {
        "mean": float(np.mean(ratio)),
        "paper": paper,
        "fraction_at_or_above_paper": float(np.mean(ratio >= paper)),
    }
    return tuple(rows), spread


def calibrate(
    model: ModelData,
    controller: str = "hinf+lqrdob",
    gains: GainSet | None = None,
    hinf=None,
    tune_spec=None,
    rounds: int = 2,
    fit_L_u: bool = False,
    fit_area: bool = False,
    fit_seeds: Sequence[int] = FIT_SEEDS,
    report_seeds: Sequence[int] = REPORT_SEEDS,
    progress: Callable[[dict], None] | None = None,
) -> CalibrationResult:
    """Fit the wind constants to Table 5 on expectations.

    Parameters
    ----------
    model : ModelData
        Uncalibrated (its k_T, L_u and area are the starting point and the bounds' centre).
    controller : str
    gains : GainSet, optional
        Base gain set (the shipped defaults); the paper's fixed values are applied, and each
        target case starts from the paper's own lambda for it.
    hinf : optional
        H-inf controller (the one designed for ``model``'s plant by default).
    tune_spec : TuningSpec, optional
        When given, L2, lambda and R are tuned at both cases in every round (the paper's
        protocol: use the shipped ``paper_protocol`` spec).
    rounds : int
        Tune, correct, fit rounds.
    fit_L_u : bool
        Also fit L_u within :data:`L_U_RANGE`. By default it stays the model file's: the
        ratio RMS(20, 10) / RMS(15, 6) that it alone could move changes by a few per cent over
        100-3000 m, so two targets do not identify it.
    fit_area : bool
        Also fit the admittance area within :data:`AREA_RANGE` of the geometric area.
    fit_seeds, report_seeds : sequence of int
        Seeds of the simulated correction and of the reported expectations; they must not
        overlap, so that the reported expectations are held out.
    progress : callable, optional
        Gets a dict per step: ``{"stage": "fit", "evals": n}`` in the fit, and the tuner's
        reports (:data:`lct_opt.tuning.ipopt_callback.ProgressFn`) with the stage prefixed by the
        target case (``"v15-a6 cma"``) while tuning.
    """
    overlap = sorted(set(fit_seeds) & set(report_seeds))
    if overlap:
        raise ValueError(
            f"fit_seeds and report_seeds overlap at {overlap[:5]}: the reported expectations "
            "must come from seeds the fit never saw; choose disjoint ranges"
        )
    t0 = time.perf_counter()
    base = (gains or load_gains()).replace(**PROTOCOL_FIXED)
    per = {n: base.replace(lam=TUNED_LAMBDA_S[n]) for n in PAPER_TARGETS}
    free = _Free(fit_L_u, fit_area)
    z = free.start(model)
    for _ in range(max(rounds, 1)):
        m = free.apply(model, z)
        if tune_spec is not None:
            per = _tune(m, controller, per, tune_spec, hinf, progress)
        sim = _simulated(m, controller, per, fit_seeds, hinf)
        stat = _stationary(m, controller, per, hinf)
        corr = np.array([np.mean(sim[n]) for n in PAPER_TARGETS]) / stat
        corr = np.where(np.isfinite(corr), corr, 1.0)
        z = _fit(model, controller, per, hinf, z, corr, free, progress)
    m = free.apply(model, z)
    targets, spread = _targets(m, controller, per, hinf, report_seeds)
    res = CalibrationResult(
        k_T=m.wind.k_T,
        L_u=m.wind.L_u,
        admittance_area=m.wind.admittance_area_override,
        k_T_physical=model.wind.k_T_physical,
        L_u_physical=model.wind.L_u,
        area_physical=model.wind.area,
        targets=targets,
        controller=controller,
        converged=False,
        wall_s=time.perf_counter() - t0,
        gains={n: g.as_dict() for n, g in per.items()},
        ratio_spread=spread,
        correction=tuple(float(c) for c in corr),
        fit_seeds=tuple(fit_seeds),
        report_seeds=tuple(report_seeds),
    )
    return dataclasses.replace(res, converged=res.residual <= CONVERGED_RTOL)


def write_calibration(result: CalibrationResult, model: ModelData, path: str | Path) -> Path:
    """Write the calibration file of a fit to ``path`` (never into the package)."""
    return result.file(model).write(path)
