"""The hard constraints as smooth inequalities g(theta) >= 0 with exact Jacobians, for IPOPT.

Owns the rows IPOPT sees: |1 + L| >= m at the smallest local minima of every bounded plant and
|K| <= K_max at the largest local maxima of the controller gain (found on the grid and refined
afresh at every point, as the fast figures find them; by the envelope theorem the derivative at
an interior extremum is the partial one), the slowest decay rates (eigenvalue derivatives), the
phase and gain margins at their refined crossings (implicit-function derivatives) and the
quantisation-noise RMS (Lyapunov sensitivities). Rows are normalised by each constraint's scale.
Must not choose points to optimise or report: lct_opt.tuning.constraints does that.
"""

from __future__ import annotations

import math

import numpy as np

from lct_opt.tuning.constraints import GRID_TIGHTENING, SLOW_MODES, ConstraintSet, SmoothLayout
from lct_opt.tuning.loop_figures import (
    DEG_PER_RAD,
    ControllerResponse,
    decay_rates,
    first_crossings,
    loop_gain,
    noise_variance,
    unit_circle,
)
from lct_opt.tuning.sensitivity import ControllerLinearization

MINIMA_ROWS = 4
"""Smallest local minima of |1 + L| per bounded plant given to IPOPT (the smallest is the
modulus margin; the next ones keep IPOPT from running into a dip that overtakes it)."""

MAXIMA_ROWS = 3
"""Largest local maxima of the controller gain given to IPOPT."""

_ROUNDS = 6
"""Nested-grid rounds refining each extremum (its bracket shrinks 4^6-fold)."""


def _modulus_bound(cs: ConstraintSet, k: int) -> float | None:
    mod = cs.cspec.bound("modulus_margin")
    b = None if mod is None else mod.bound(not cs.plants[k].nominal)
    return b if b is not None and b > 0 else None


def make_layout(cs: ConstraintSet, lin: ControllerLinearization | None = None) -> SmoothLayout:
    """Which rows the constraints give IPOPT (their number is fixed; their frequencies are
    found afresh at every point)."""
    spec = cs.cspec
    modulus = tuple(k for k in range(len(cs.plants)) if _modulus_bound(cs, k) is not None)
    gain = MAXIMA_ROWS if spec.bound("controller_gain") is not None else 0
    stab = spec.bound("stability")
    stability = tuple(
        k
        for k, p in enumerate(cs.plants)
        if stab is not None and stab.bound(not p.nominal) is not None
    )
    margins: set[int] = set()
    for name in ("phase_margin", "gain_margin"):
        b = spec.bound(name)
        if b is not None:
            margins |= {k for k, p in enumerate(cs.plants) if b.bound(not p.nominal) is not None}
    enc = spec.bound("encoder")
    encoder = tuple(
        k
        for k, p in enumerate(cs.plants)
        if enc is not None and enc.bound(not p.nominal) is not None
    )
    mp = tuple(sorted(margins))
    labels: list[str] = []
    for k in modulus:
        labels += [f"modulus_margin@{cs.plants[k].index}:{r}" for r in range(MINIMA_ROWS)]
    labels += [f"controller_gain:{r}" for r in range(gain)]
    for k in stability:
        labels += [f"stability@{cs.plants[k].index}:{r}" for r in range(SLOW_MODES)]
    for name in ("phase_margin", "gain_margin"):
        b = spec.bound(name)
        if b is not None:
            labels += [
                f"{name}@{cs.plants[k].index}"
                for k in mp
                if b.bound(not cs.plants[k].nominal) is not None
            ]
    labels += [f"encoder@{cs.plants[k].index}" for k in encoder]
    return SmoothLayout(modulus, gain, mp, encoder, stability, tuple(labels))


def _pad(values: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` entries, the smallest repeated when there are fewer."""
    if values.size >= n:
        return values[:n]
    return np.concatenate([values, np.repeat(values[:1], n - values.size)])


def smooth_rows(
    cs: ConstraintSet, lin: ControllerLinearization, layout: SmoothLayout
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised slacks and their Jacobian at ``lin`` (rows in the order of ``layout.labels``).

    Returns
    -------
    g : ndarray, (m,)
        >= 0 where the row's bound holds (tightened by :data:`GRID_TIGHTENING` for the
        frequency-domain rows).
    J : ndarray, (m, d)
        d g / d ``lin.names`` (gain-set units).
    """
    resp = ControllerResponse(lin)
    rows_g: list[np.ndarray] = []
    rows_J: list[np.ndarray] = []
    d = len(lin.names)
    _modulus_rows(cs, resp, layout, rows_g, rows_J)
    _gain_rows(cs, resp, layout, rows_g, rows_J)
    stab = cs.cspec.bound("stability")
    for k in layout.stability_plants:
        p = cs.plants[k]
        A, _, _ = lin.closed_loop(p.plant)
        b = stab.bound(not p.nominal)  # type: ignore[union-attr]
        rates, grads = decay_rates(A, cs.dt, lin.closed_loop_derivative(p.plant), k=SLOW_MODES)
        s = stab.scale(b)  # type: ignore[union-attr,arg-type]
        rows_g.append((rates - b) / s)
        rows_J.append(grads / s)
    _margin_rows(cs, resp, layout, rows_g, rows_J)
    enc = cs.cspec.bound("encoder")
    for k in layout.encoder_plants:
        p = cs.plants[k]
        b = float(enc.bound(not p.nominal))  # type: ignore[union-attr,arg-type]
        A, _, Ce = lin.closed_loop(p.plant)
        if not decay_rates(A, cs.dt, k=1)[0][0] > 0:
            rows_g.append(np.array([-1.0]))  # unstable: no stationary noise figure
            rows_J.append(np.zeros((1, d)))
            continue
        inputs = cs._noise_inputs(lin, p.plant, True)
        V, dV = noise_variance(A, Ce, inputs, lin.closed_loop_derivative(p.plant))
        rms = math.sqrt(max(V, 1e-300))
        rows_g.append(np.array([(b - rms) / b]))
        rows_J.append((-dV / (2.0 * rms * b))[None, :])  # type: ignore[operator]
    if not rows_g:
        return np.zeros(0), np.zeros((0, d))
    return np.concatenate(rows_g), np.vstack(rows_J)


def _modulus_rows(cs, resp: ControllerResponse, layout: SmoothLayout, rows_g, rows_J) -> None:
    """Per bounded plant, (|1 + L| - m) / m at its smallest refined local minima."""
    if not layout.modulus:
        return
    K = resp.K(cs._z)
    w_all, f_all, own = cs.all_modulus_minima(
        resp, K, count=MINIMA_ROWS, plants=layout.modulus, rounds=_ROUNDS
    )
    for k in layout.modulus:
        b = _modulus_bound(cs, k) * (1.0 + GRID_TIGHTENING)  # type: ignore[operator]
        order = np.argsort(f_all[own == k])
        w = _pad(w_all[own == k][order], MINIMA_ROWS)
        z = unit_circle(w, cs.dt)
        P = cs.plants[k].resp.P(z)
        one_L = 1.0 + loop_gain(resp.K(z), P)
        dL = -np.sum(resp.dK(z) * P[None], axis=-1)  # (d, N)
        dist = np.abs(one_L)
        rows_g.append((dist - b) / b)
        rows_J.append((np.real(np.conj(one_L)[None] * dL) / dist[None]).T / b)


def _gain_rows(cs, resp: ControllerResponse, layout: SmoothLayout, rows_g, rows_J) -> None:
    """ln(K_max / |K|) at the controller gain's largest refined local maxima."""
    if not layout.gain:
        return
    cg = cs.cspec.bound("controller_gain")
    kmax = cg.nominal * (1.0 - GRID_TIGHTENING)
    w, f = cs.gain_maxima(resp, resp.K(cs._z), layout.gain, rounds=_ROUNDS)
    w = _pad(w[np.argsort(-f)], layout.gain)
    z = unit_circle(w, cs.dt)
    K0 = resp.K(z)[:, 0] / DEG_PER_RAD
    dK0 = resp.dK(z)[:, :, 0] / DEG_PER_RAD
    rows_g.append(np.log(kmax) - np.log(np.abs(K0)))
    rows_J.append((-np.real(np.conj(K0)[None] * dK0) / np.abs(K0)[None] ** 2).T)


def _margin_rows(cs, resp: ControllerResponse, layout: SmoothLayout, rows_g, rows_J) -> None:
    """Phase-margin rows, then gain-margin rows, one per plant bounded by each."""
    spec = cs.cspec
    pmb, gmb = spec.bound("phase_margin"), spec.bound("gain_margin")
    if pmb is None and gmb is None:
        return
    d = len(resp.lin.names)
    found = {}
    for k in layout.margin_plants:
        p = cs.plants[k]
        L = loop_gain(resp.K(cs._z[cs._pos[k]]), p.P)
        found[k] = first_crossings(resp, p.resp, p.omega, L, p.P, grad=True)
    for which, b in ((0, pmb), (1, gmb)):
        if b is None:
            continue
        for k in layout.margin_plants:
            bound = b.bound(not cs.plants[k].nominal)
            if bound is None:
                continue
            c = found[k][which]
            if math.isinf(c.margin):
                rows_g.append(np.array([1.0]))  # no crossing: nothing to bound
                rows_J.append(np.zeros((1, d)))
                continue
            s = b.scale(bound)
            rows_g.append(np.array([(c.margin - bound) / s]))
            rows_J.append(c.gradient[None, :] / s)
