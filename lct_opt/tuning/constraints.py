"""Hard robustness constraints of a tuning run, on the nominal plant and a fixed plant ensemble.

Owns drawing the ensemble once per run (from a robustness spec, with a seed of its own), the
figures each constraint bounds on every plant (fast on a grid; refined for the final report),
the typed report of which constraints hold and which are active, and their smooth forms with
exact derivatives for IPOPT. Must not optimise or simulate: the numerics of one loop are in
lct_opt.tuning.loop_figures.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.loop.inputs import DiscretePlant
from lct_opt.loop.structure import PLANT_CY
from lct_opt.model.plant import build_plant
from lct_opt.tuning.constraint_report import (
    ConstraintCheck,
    ConstraintReport,
    InfeasibleError,
    PlantFigures,
    synthesis_failure,
)
from lct_opt.tuning.constraint_spec import CONSTRAINTS, ConstraintBound, ConstraintsSpec
from lct_opt.tuning.loop_figures import (
    DEG_PER_RAD,
    ControllerResponse,
    PlantResponse,
    bracket,
    decay_rates,
    first_crossings,
    grid_extrema,
    loop_gain,
    noise_variance,
    refine_extrema,
    unit_circle,
)
from lct_opt.tuning.sensitivity import ControllerLinearization, linearize_controller

GRID_TIGHTENING = 2e-3
"""Relative tightening of the frequency-grid bounds (modulus margin, controller gain) while
optimising, so that the refined figures of the final report hold too."""

OMEGA_LOW = 1e-2
"""Lowest frequency of the margin grids, rad/s."""

CORNER_INDEX = 1000
"""Ensemble numbers of the corner plants start here (random draws count from 0)."""

SLOW_MODES = 6
"""Slowest closed-loop modes per plant given to IPOPT as decay-rate constraints."""

MODULUS_MINIMA = 3
"""Smallest local minima of |1 + L| per plant refined in the fast figures."""

GAIN_MAXIMA = 2
"""Largest local maxima of the controller gain refined in the fast figures."""


# ------------------------------------------------------------------------ the ensemble


@dataclass(frozen=True, eq=False)
class EnsemblePlant:
    """One plant the constraints are evaluated on, with its margin grid.

    Attributes
    ----------
    index : int
        Ensemble number (-1: the nominal plant; :data:`CORNER_INDEX` + k: corner plant k).
    plant : DiscretePlant
        Its discrete matrices (9 states with an unmodelled mode).
    values : Mapping
        The sampled parameters, SI units (empty for the nominal plant).
    omega : ndarray, (N,)
        Margin grid, rad/s: log-spaced, refined within +-15 % and +-2 % of each resonance.
    P : ndarray, (N, 3)
        Plant response from u_c to the measurements on the grid.
    resp : PlantResponse
        The same response at any frequency.
    """

    index: int
    plant: DiscretePlant
    values: Mapping[str, float]
    omega: np.ndarray
    P: np.ndarray
    resp: PlantResponse

    @property
    def nominal(self) -> bool:
        return self.index < 0


def _grid(plant: DiscretePlant, dt: float, n: int) -> np.ndarray:
    w_nyq = math.pi / dt
    parts = [np.geomspace(OMEGA_LOW, w_nyq * (1.0 - 1e-9), n)]
    ev = np.linalg.eigvals(plant.Ad)
    for w in np.abs(np.angle(ev[np.abs(ev.imag) > 1e-12])) / dt:
        if OMEGA_LOW < w < w_nyq:
            top = w_nyq * (1 - 1e-9)
            parts.append(np.linspace(0.85 * w, min(1.15 * w, top), 90))
            parts.append(np.linspace(0.98 * w, min(1.02 * w, top), 60))
    return np.unique(np.concatenate(parts))


def _view(index: int, plant: DiscretePlant, values: Mapping[str, float], n: int) -> EnsemblePlant:
    omega = _grid(plant, plant.dt, n)
    resp = PlantResponse(plant)
    return EnsemblePlant(
        index, plant, dict(values), omega, resp.P(unit_circle(omega, plant.dt)), resp
    )


def draw_plants(cspec: ConstraintsSpec, model, dt: float) -> tuple[list[EnsemblePlant], Any]:
    """The nominal plant and ``cspec.plants`` sampled plants, each with its margin grid.

    Returns
    -------
    (list of EnsemblePlant, RobustSpec)
        Nominal first; the robustness spec the ensemble was drawn from (with the seed used).

    Raises
    ------
    ConfigError
        When the ensemble seed is the robustness spec's own (its Monte Carlo would score the
        set on the plants it was tuned on).
    """
    from lct_opt.analysis.robust_plants import plant_with_extra_mode, sample_plants
    from lct_opt.analysis.robust_spec import load_robust_spec

    rspec = load_robust_spec(cspec.robust_spec)
    if cspec.seed == rspec.seed:
        raise ConfigError(
            None,
            "constraints.seed",
            f"the ensemble seed {cspec.seed} is the Monte Carlo seed of {rspec.name!r}, so the "
            "plants tuned on would be the plants the set is judged on",
            "choose another seed",
        )
    rspec = dataclasses.replace(rspec, seed=cspec.seed)
    Ad, Bu, Bw = build_plant(model.plant).discretize(dt)
    out = [_view(-1, DiscretePlant(Ad, Bu, Bw, PLANT_CY.copy(), dt), {}, cspec.grid_points)]
    names = [r.name for r in rspec.ranges]
    samples = sample_plants(rspec, model.plant, cspec.plants) if cspec.plants else []
    for smp in [*samples, *_corner_plants(rspec, model.plant, cspec.corner_modes)]:
        if smp.extra_mode is not None:
            plant = plant_with_extra_mode(smp.plant, smp.extra_mode, dt)
        else:
            Ad, Bu, Bw = build_plant(smp.plant).discretize(dt)
            plant = DiscretePlant(Ad, Bu, Bw, PLANT_CY.copy(), dt)
        out.append(_view(smp.index, plant, smp.values(names), cspec.grid_points))
    return out, rspec


def _corner_plants(rspec, nominal, n: int) -> list:
    """The nominal plant with the unmodelled mode at its worst corner (lowest damping, largest
    participation) at ``n`` frequencies spread evenly over the spec's range."""
    from lct_opt.analysis.robust_plants import ExtraMode, PlantSample

    em = rspec.extra_mode
    if not n or not em.enabled:
        return []
    freqs = np.linspace(em.f_hz[0], em.f_hz[1], n) if n > 1 else [0.5 * sum(em.f_hz)]
    return [
        PlantSample(CORNER_INDEX + k, nominal, ExtraMode(float(f), em.zeta[0], em.participation[1]))
        for k, f in enumerate(freqs)
    ]


# ------------------------------------------------------------------------ evaluation


@dataclass(frozen=True)
class SmoothLayout:
    """Which smooth inequalities IPOPT sees (fixed for one IPOPT run).

    Attributes
    ----------
    modulus : tuple of int
        Positions (in :attr:`ConstraintSet.plants`) with |1 + L| >= m rows, one per smallest
        local minimum (:data:`lct_opt.tuning.smooth.MINIMA_ROWS` each).
    gain : int
        Rows |K| <= K_max at the largest local maxima of the controller gain.
    margin_plants, encoder_plants, stability_plants : tuple of int
        Positions (in :attr:`ConstraintSet.plants`) with phase/gain-margin, noise and
        decay-rate rows.
    labels : tuple of str
        One per row, for reports.
    """

    modulus: tuple[int, ...]
    gain: int
    margin_plants: tuple[int, ...]
    encoder_plants: tuple[int, ...]
    stability_plants: tuple[int, ...]
    labels: tuple[str, ...] = field(default=())

    @property
    def size(self) -> int:
        return len(self.labels)


class ConstraintSet:
    """The hard constraints of one tuning spec, ready to evaluate at candidates.

    Parameters
    ----------
    cspec : ConstraintsSpec
    model : lct_opt.model.params.ModelData
        Nominal model: the controllers' constants and the centre of the ensemble.
    dt : float
        Loop step, s (ideal sampling).
    """

    def __init__(self, cspec: ConstraintsSpec, model, dt: float) -> None:
        self.cspec = cspec
        self.model = model
        self.dt = dt
        self.plants, self.robust_spec = draw_plants(cspec, model, dt)
        f0 = 2.0 * math.pi * cspec.controller_gain_above_hz
        w_nyq = math.pi / dt
        if cspec.bound("controller_gain") is not None and not f0 < w_nyq:
            raise ConfigError(
                None,
                "constraints.controller_gain.above_hz",
                f"{cspec.controller_gain_above_hz:g} Hz is above the Nyquist frequency "
                f"{w_nyq / (2 * math.pi):g} Hz of the {dt:g} s loop",
                "give a frequency below Nyquist",
            )
        self.gain_omega = np.geomspace(min(f0, w_nyq / 2), w_nyq * (1.0 - 1e-9), 300)
        self._union = np.unique(np.concatenate([p.omega for p in self.plants] + [self.gain_omega]))
        self._pos = [np.searchsorted(self._union, p.omega) for p in self.plants]
        self._gpos = np.searchsorted(self._union, self.gain_omega)
        self._z = unit_circle(self._union, dt)

    # -- provenance --------------------------------------------------------------------
    def provenance(self) -> dict[str, Any]:
        """What the gain set records about the constraints and the ensemble."""
        rs = self.robust_spec
        return {
            "spec": self.cspec.to_dict(),
            "ensemble": {
                "robust_spec": rs.name,
                "robust_spec_hash": rs.hash,
                "seed": rs.seed,
                "plants": [{"index": p.index, **p.values} for p in self.plants if not p.nominal],
            },
        }

    # -- helpers -------------------------------------------------------------------------
    def linearize(self, setup, names: Sequence[str] = ()) -> ControllerLinearization:
        return linearize_controller(setup, self.model, self.dt, names)

    def _bounded(self, b: ConstraintBound, p: EnsemblePlant) -> float | None:
        return b.bound(on_ensemble=not p.nominal)

    def _noise_inputs(self, lin: ControllerLinearization, plant: DiscretePlant, grad: bool):
        out = []
        for ch, bits in ((0, self.cspec.encoder_bits), (2, self.cspec.motor_bits)):
            if bits:
                q = 2.0 * math.pi / 2.0**bits
                b, db = lin.noise_input(plant, ch)
                out.append((q * q / 12.0, b, db if grad else None))
        return out

    def noise_rms(self, lin: ControllerLinearization, k: int = 0) -> float:
        """Quantisation-noise RMS pointing error on plant position ``k``, arcsec."""
        plant = self.plants[k].plant
        A, _, Ce = lin.closed_loop(plant)
        if not decay_rates(A, self.dt, k=1)[0][0] > 0:
            return math.inf
        V, _ = noise_variance(A, Ce, self._noise_inputs(lin, plant, False))
        return math.sqrt(V)

    # -- fast figures and the report ---------------------------------------------------
    def modulus_minima(
        self, resp: ControllerResponse, K: np.ndarray, k: int, count: int = MODULUS_MINIMA
    ) -> tuple[np.ndarray, np.ndarray]:
        """The ``count`` smallest local minima of |1 + L| on plant ``k``, refined between grid
        points: (where, rad/s; values, 1). ``K`` is the controller on the union grid."""
        w, f, _ = self.all_modulus_minima(resp, K, count, plants=[k])
        return w, f

    def all_modulus_minima(
        self,
        resp: ControllerResponse,
        K: np.ndarray,
        count: int = MODULUS_MINIMA,
        plants: Sequence[int] | None = None,
        brackets: Sequence[np.ndarray] | None = None,
        rounds: int = 4,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Refined local minima of |1 + L| on several plants at once (one controller response
        per round for all of them).

        Parameters
        ----------
        resp : ControllerResponse
        K : ndarray
            The controller on the union grid.
        count : int
            Smallest grid minima per plant (when ``brackets`` is None).
        plants : sequence of int, optional
            Plant positions (all by default).
        brackets : sequence of ndarray, optional
            Per plant of ``plants``, given brackets (k, 2) in rad/s instead of grid minima.

        Returns
        -------
        (ndarray, ndarray, ndarray)
            Where (rad/s), the minima (1) and the plant position of each.
        """
        ks = list(range(len(self.plants))) if plants is None else list(plants)
        rows_br, owner = [], []
        for j, k in enumerate(ks):
            if brackets is not None:
                br = np.asarray(brackets[j], dtype=float).reshape(-1, 2)
            else:
                p = self.plants[k]
                dist = np.abs(1.0 + loop_gain(K[self._pos[k]], p.P))
                idx = grid_extrema(dist, count)
                br = np.array([bracket(p.omega, int(i)) for i in idx])
            rows_br.append(br)
            owner += [k] * len(br)
        if not owner:
            return np.zeros(0), np.zeros(0), np.zeros(0, dtype=int)
        own = np.array(owner)
        allb = np.vstack(rows_br)
        points = 9

        def fun(w: np.ndarray) -> np.ndarray:
            W = w.reshape(own.size, points)
            z = unit_circle(W, self.dt)
            Kz = resp.K(z.ravel()).reshape(own.size, points, 3)
            out = np.empty_like(W)
            for k in np.unique(own):
                rows = own == k
                P = self.plants[k].resp.P(z[rows].ravel()).reshape(-1, points, 3)
                out[rows] = np.abs(1.0 - np.sum(Kz[rows] * P, axis=-1))
            return out.ravel()

        w, f = refine_extrema(fun, allb, rounds=rounds, points=points)
        return w, f, own

    def distance(self, resp: ControllerResponse, k: int, w: np.ndarray) -> np.ndarray:
        """|1 + L| on plant ``k`` at frequencies ``w`` (rad/s)."""
        z = unit_circle(w, self.dt)
        return np.abs(1.0 + loop_gain(resp.K(z), self.plants[k].resp.P(z)))

    def gain_maxima(
        self, resp: ControllerResponse, K: np.ndarray, count: int = GAIN_MAXIMA, rounds: int = 4
    ) -> tuple[np.ndarray, np.ndarray]:
        """The largest local maxima of |u_c / theta_A| above the bounded frequency, refined:
        (where, rad/s; values, V/deg)."""
        kg = np.abs(K[self._gpos, 0]) / DEG_PER_RAD
        idx = grid_extrema(-kg, count)
        brackets = np.array([bracket(self.gain_omega, int(i)) for i in idx])
        w, f = refine_extrema(lambda x: -self.controller_gain(resp, x), brackets, rounds=rounds)
        return w, -f

    def controller_gain(self, resp: ControllerResponse, w: np.ndarray) -> np.ndarray:
        """|u_c / theta_A| of the controller at frequencies ``w`` (rad/s), V/deg."""
        return np.abs(resp.K(unit_circle(w, self.dt))[:, 0]) / DEG_PER_RAD

    def figures(self, lin: ControllerLinearization) -> list[PlantFigures]:
        """Every plant's figures: grid extrema refined, crossings refined when bounded."""
        cs = self.cspec
        resp = ControllerResponse(lin)
        K = resp.K(self._z)
        cgain = math.nan
        if cs.bound("controller_gain") is not None:
            cgain = float(np.max(self.gain_maxima(resp, K)[1]))
        pmb, gmb, enc = cs.bound("phase_margin"), cs.bound("gain_margin"), cs.bound("encoder")
        w_all, d_all, own = self.all_modulus_minima(resp, K)
        out = []
        for k, p in enumerate(self.plants):
            A, _, _ = lin.closed_loop(p.plant)
            rate = float(decay_rates(A, self.dt, k=1)[0][0])
            w_min, d_min = w_all[own == k], d_all[own == k]
            j = int(np.argmin(d_min))
            pm = gm = math.nan
            if any(b is not None and b.bound(not p.nominal) is not None for b in (pmb, gmb)):
                L = loop_gain(K[self._pos[k]], p.P)
                c_pm, c_gm = first_crossings(resp, p.resp, p.omega, L, p.P)
                pm, gm = c_pm.margin, c_gm.margin
            noise = math.nan
            if (enc is not None and enc.bound(not p.nominal) is not None) or (
                p.nominal and cs.needs_noise
            ):
                noise = self.noise_rms(lin, k) if rate > 0 else math.inf
            out.append(
                PlantFigures(p.index, float(d_min[j]), float(w_min[j]), gm, pm, rate, cgain, noise)
            )
        return out

    def report(self, figures: Sequence[PlantFigures], refined: bool = False) -> ConstraintReport:
        """The checks of every bounded constraint over the plants' figures."""
        tight = 0.0 if refined else GRID_TIGHTENING
        checks = []
        for b in self.cspec.bounds:
            slacks: list[float] = []
            ens_vals: list[float] = []
            viol, worst = 0.0, -1
            for p, f in zip(self.plants, figures, strict=True):
                bound = self._bounded(b, p)
                if bound is None:
                    continue
                if b.name == "modulus_margin":
                    bound *= 1.0 + tight
                elif b.name == "controller_gain":
                    bound *= 1.0 - tight
                v = f.value(b.name)
                s = b.slack(v, bound)
                viol += b.violation(v, bound) + (
                    1.0 if b.name == "stability" and not v > 0 else 0.0
                )
                if not slacks or s < min(slacks):
                    worst = p.index
                slacks.append(s)
                if not p.nominal:
                    ens_vals.append(v)
            smin = float(min(slacks)) if slacks else math.inf
            rel = smin / b.scale(b.nominal)
            agg = min if b.kind == "min" else max
            checks.append(
                ConstraintCheck(
                    name=b.name,
                    unit=b.unit,
                    kind=b.kind,
                    nominal_bound=b.nominal,
                    ensemble_bound=b.ensemble,
                    nominal_value=figures[0].value(b.name),
                    ensemble_worst=float(agg(ens_vals)) if ens_vals else None,
                    worst_plant=worst,
                    slack=smin,
                    relative_slack=float(rel),
                    holds=bool(smin >= 0.0),
                    active=bool(0.0 <= rel <= self.cspec.active_tol),
                    violation=float(viol),
                )
            )
        return ConstraintReport(tuple(checks), tuple(figures), refined)

    def evaluate(self, setup) -> ConstraintReport:
        """The constraints at a controller, on the optimiser's grid."""
        return self.report(self.figures(self.linearize(setup)))

    def final_report(self, setup) -> ConstraintReport:
        """The constraints at a controller with every figure refined (the reported numbers).

        The nominal margins are those of :func:`lct_opt.analysis.frequency.analyze_controller`
        (what ``lct-opt analyze freq`` prints); the ensemble's come from
        :func:`lct_opt.analysis.margins.loop_margins` on the same kind of grid.
        """
        from lct_opt.tuning.refine import refined_figures

        return self.report(refined_figures(self, setup), refined=True)

    # The smooth forms IPOPT sees are lct_opt.tuning.smooth's (make_layout, smooth_rows).


__all__ = [
    "ConstraintCheck",
    "ConstraintReport",
    "ConstraintSet",
    "EnsemblePlant",
    "InfeasibleError",
    "PlantFigures",
    "SmoothLayout",
    "draw_plants",
    "synthesis_failure",
]


def constraint_names() -> tuple[str, ...]:
    """Every constraint a spec may bound, in report order."""
    return tuple(CONSTRAINTS)
