"""The refined robustness figures of a tuned controller, as its final constraint report has them.

Owns recomputing every constrained figure to the precision the analysis commands print: the
nominal margins from :func:`lct_opt.analysis.frequency.analyze_controller` (what ``lct-opt
analyze freq`` reports), the ensemble's from :func:`lct_opt.analysis.margins.loop_margins` on
the same kind of grid, and the controller gain's maximum refined by bounded search. Must not
decide feasibility: lct_opt.tuning.constraints does that.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from lct_opt.analysis.frequency import frequency_grid
from lct_opt.analysis.margins import Margins, loop_margins
from lct_opt.tuning.loop_figures import (
    ControllerResponse,
    decay_rates,
    grid_extrema,
    loop_gain,
    unit_circle,
)


def _resonances(mats: list[np.ndarray], dt: float) -> list[float]:
    """Angular frequencies arg(p)/dt (rad/s) of the complex eigenvalues of the matrices."""
    out: list[float] = []
    for M in mats:
        if M.size:
            ev = np.linalg.eigvals(M)
            ang = np.abs(np.angle(ev)) / dt
            out.extend(float(a) for a in ang[(ang > 0) & (np.abs(ev) > 1e-12)])
    return out


def first_margins(m: Margins) -> tuple[float, float]:
    """(phase margin at the first gain crossover, deg; gain margin in dB at the first phase
    crossover above it), inf where there is none."""
    pm = m.first_phase_margin
    wc = m.first_gain_crossover
    gm = math.inf
    for w, g in zip(m.phase_crossovers, m.gain_margins, strict=True):
        if math.isnan(wc) or w > wc:
            gm = 20.0 * math.log10(g) if g > 0 else -math.inf
            break
    return float(pm), float(gm)


def _controller_gain(cs, resp: ControllerResponse) -> float:
    """Max |u_c / theta_A| over the bounded band, V/deg, each local maximum refined by bounded
    search."""
    w = cs.gain_omega
    kg = cs.controller_gain(resp, w)
    best = float(np.max(kg))
    for k in grid_extrema(-kg, 4):
        lo, hi = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
        if hi > lo:
            res = minimize_scalar(
                lambda t: -float(cs.controller_gain(resp, np.array([math.exp(t)]))[0]),
                bounds=(math.log(lo), math.log(hi)),
                method="bounded",
                options={"xatol": 1e-12},
            )
            best = max(best, float(-res.fun))
    return best


def refined_figures(cs, setup) -> list:
    """Every plant's figures with crossings and extrema refined (see the module docstring)."""
    from lct_opt.analysis.frequency import analyze_controller
    from lct_opt.tuning.constraint_report import PlantFigures

    spec = cs.cspec
    lin = cs.linearize(setup)
    resp = ControllerResponse(lin)
    cgain = _controller_gain(cs, resp) if spec.bound("controller_gain") is not None else math.nan
    enc = spec.bound("encoder")
    out = []
    for k, p in enumerate(cs.plants):
        A, _, _ = lin.closed_loop(p.plant)
        rate = float(decay_rates(A, cs.dt, k=1)[0][0])
        if p.nominal:
            m = analyze_controller(setup, cs.model, cs.dt).margins
        else:
            omega = frequency_grid(cs.dt, _resonances([p.plant.Ad, lin.Ac, A], cs.dt))

            def L(x: np.ndarray, presp=p.resp) -> np.ndarray:
                z = unit_circle(x, cs.dt)
                return loop_gain(resp.K(z), presp.P(z))

            m = loop_margins(L, cs.dt, omega)
        pm, gm = first_margins(m)
        noise = math.nan
        wants = (enc is not None and enc.bound(not p.nominal) is not None) or (
            p.nominal and spec.needs_noise
        )
        if wants:
            noise = cs.noise_rms(lin, k) if rate > 0 else math.inf
        out.append(
            PlantFigures(
                p.index,
                float(m.modulus_margin),
                float(m.modulus_frequency),
                gm,
                pm,
                rate,
                cgain,
                noise,
            )
        )
    return out
