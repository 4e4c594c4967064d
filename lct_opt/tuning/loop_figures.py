"""Robustness figures of one linear loop and their exact derivatives with respect to the gains.

Owns the numerics behind the hard constraints: the controller's and the plant's frequency
responses, the modulus margin on a grid, the first gain and phase crossovers (refined, with
their implicit-function derivatives), the closed-loop decay rates (eigenvalue derivatives) and
the quantisation-noise variance (an adjoint Lyapunov equation). Must not know specs, bounds or
optimisers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import brentq

from lct_opt.analysis.lyapunov import discrete_lyapunov
from lct_opt.loop.inputs import DiscretePlant
from lct_opt.model.plant import RAD2DEG
from lct_opt.tuning.sensitivity import ControllerLinearization

DEG_PER_RAD = RAD2DEG
"""Degrees per radian: a controller gain in V/rad times 1/DEG_PER_RAD is in V/deg."""

_EIG_COND_MAX = 1e9
"""Largest condition number of the controller's eigenvectors for the diagonal response form;
above it the responses are computed by solves."""


# ------------------------------------------------------------------------ responses


def unit_circle(omega: np.ndarray, dt: float) -> np.ndarray:
    """``exp(j omega dt)`` for frequencies in rad/s."""
    return np.exp(1j * np.asarray(omega, dtype=float) * dt)


def plant_response(plant: DiscretePlant, z: np.ndarray) -> np.ndarray:
    """``Cy (zI - Ad)^-1 Bu`` at points ``z``, (N, 3): rad, rad/s, rad per V."""
    return PlantResponse(plant).P(z)


class PlantResponse:
    """Frequency response of a discrete plant from u_c to the measurements.

    ``P(z) = Cy V diag(1/(z - mu)) V^-1 Bu`` with ``Ad = V diag(mu) V^-1`` when V is well
    conditioned (O(n) per frequency), else by solves.

    Parameters
    ----------
    plant : DiscretePlant
    """

    def __init__(self, plant: DiscretePlant) -> None:
        self.plant = plant
        mu, V = np.linalg.eig(plant.Ad)
        self.diagonal = bool(np.linalg.cond(V) < _EIG_COND_MAX)
        if self.diagonal:
            self._mu = mu
            self._Bt = (np.linalg.inv(V) @ plant.Bu)[:, 0]  # (n,)
            self._Ct = plant.Cy @ V  # (3, n)

    def P(self, z: np.ndarray) -> np.ndarray:
        """``P(z)``, (N, 3)."""
        z = np.atleast_1d(z)
        if self.diagonal:
            R = 1.0 / (z[:, None] - self._mu[None, :])  # (N, n)
            return (R * self._Bt[None, :]) @ self._Ct.T
        n = self.plant.n_states
        M = z[:, None, None] * np.eye(n) - self.plant.Ad
        X = np.linalg.solve(M, np.broadcast_to(self.plant.Bu.astype(complex), (z.size, n, 1)))
        return (self.plant.Cy @ X)[:, :, 0]

    def dP_dz(self, z: complex) -> np.ndarray:
        """d P / d z at one point, (3,)."""
        if self.diagonal:
            R = 1.0 / (z - self._mu)
            return -(self._Ct @ (R * R * self._Bt))
        M = z * np.eye(self.plant.n_states) - self.plant.Ad
        X = np.linalg.solve(M, self.plant.Bu.astype(complex))
        return -(self.plant.Cy @ np.linalg.solve(M, X))[:, 0]


def refine_extrema(
    fun, brackets: np.ndarray, rounds: int = 4, points: int = 9
) -> tuple[np.ndarray, np.ndarray]:
    """Minima of ``fun`` inside each bracket by nested grids (vectorised over brackets).

    Each round evaluates ``points`` equally spaced frequencies per bracket and shrinks the
    bracket to the two cells around the best: the spacing falls by (points - 1)/2 per round.

    Parameters
    ----------
    fun : callable
        ``fun(omega)`` for a flat array of frequencies (rad/s; bracket-major, ``points`` per
        bracket), real, same shape.
    brackets : ndarray, (k, 2)
        [low, high] per extremum, rad/s.

    Returns
    -------
    (ndarray, ndarray)
        Where (rad/s) and the minimum values, (k,) each.
    """
    lo = np.array(brackets[:, 0], dtype=float)
    hi = np.array(brackets[:, 1], dtype=float)
    k = lo.size
    best_w = 0.5 * (lo + hi)
    best_f = np.full(k, np.inf)
    if not k:
        return best_w, best_f
    t = np.linspace(0.0, 1.0, points)
    for _ in range(rounds):
        W = lo[:, None] + (hi - lo)[:, None] * t[None, :]
        F = np.asarray(fun(W.ravel()), dtype=float).reshape(k, points)
        j = np.argmin(F, axis=1)
        rows = np.arange(k)
        better = F[rows, j] < best_f
        best_f = np.where(better, F[rows, j], best_f)
        best_w = np.where(better, W[rows, j], best_w)
        jl, jh = np.maximum(j - 1, 0), np.minimum(j + 1, points - 1)
        lo, hi = W[rows, jl], W[rows, jh]
    return best_w, best_f


def grid_extrema(values: np.ndarray, count: int) -> np.ndarray:
    """Indices of the ``count`` smallest local minima of a sampled curve (ends included)."""
    v = np.asarray(values, dtype=float)
    if v.size < 3:
        return np.arange(v.size)[np.argsort(v)][:count]
    inner = np.flatnonzero((v[1:-1] <= v[:-2]) & (v[1:-1] <= v[2:])) + 1
    ends = [i for i, ok in ((0, v[0] <= v[1]), (v.size - 1, v[-1] <= v[-2])) if ok]
    cand = np.union1d(inner, ends).astype(int)
    return cand[np.argsort(v[cand])][:count]


def bracket(omega: np.ndarray, i: int, cells: int = 1) -> tuple[float, float]:
    """The frequencies ``cells`` grid points either side of index ``i`` (clipped), rad/s."""
    return float(omega[max(i - cells, 0)]), float(omega[min(i + cells, omega.size - 1)])


class ControllerResponse:
    """Frequency response of a linearised controller and its derivatives, u_c per y.

    With ``Ac = V diag(lam) V^-1`` (when V is well conditioned) every response is
    ``K(z) = Cc V diag(1/(z - lam)) V^-1 Bc + Dc``: one eigen-decomposition per controller,
    then O(n) per frequency.

    Parameters
    ----------
    lin : ControllerLinearization
    """

    def __init__(self, lin: ControllerLinearization) -> None:
        self.lin = lin
        self.diagonal = False
        if lin.order:
            lam, V = np.linalg.eig(lin.Ac)
            if np.linalg.cond(V) < _EIG_COND_MAX:
                Vi = np.linalg.inv(V)
                self.diagonal = True
                self._lam, self._V, self._Vi = lam, V, Vi
                self._Bt = Vi @ lin.Bc  # (n, 3)
                self._Ct = lin.Cc @ V  # (1, n)

    def K(self, z: np.ndarray) -> np.ndarray:
        """``K(z)``, (N, 3): V per rad, per rad/s, per rad."""
        lin = self.lin
        z = np.atleast_1d(z)
        out = np.broadcast_to(lin.Dc.astype(complex), (z.size, 1, 3))[:, 0, :].copy()
        if not lin.order:
            return out
        if self.diagonal:
            R = 1.0 / (z[:, None] - self._lam[None, :])  # (N, n)
            return out + (self._Ct[0][None, :] * R) @ self._Bt
        n = lin.order
        X = np.linalg.solve(z[:, None, None] * np.eye(n) - lin.Ac, lin.Bc.astype(complex))
        return out + (lin.Cc @ X)[:, 0, :]

    def dK(self, z: np.ndarray) -> np.ndarray:
        """d K / d names, (d, N, 3)."""
        lin = self.lin
        z = np.atleast_1d(z)
        d = len(lin.names)
        out = np.broadcast_to(lin.dDc.astype(complex), (z.size, d, 1, 3))[:, :, 0, :]
        out = np.moveaxis(out, 1, 0).copy()
        if not lin.order or not d:
            return out
        n = lin.order
        if self.diagonal:
            Vi, V = self._Vi, self._V
            R = 1.0 / (z[:, None] - self._lam[None, :])  # (N, n)
            RB = R[:, :, None] * self._Bt[None]  # (N, n, 3) = V^-1 (zI - Ac)^-1 Bc
            CR = self._Ct[0][None, :] * R  # (N, n)   = Cc (zI - Ac)^-1 V
            for k in range(d):
                dAt = Vi @ lin.dAc[k] @ V
                dBt = Vi @ lin.dBc[k]
                dCt = (lin.dCc[k] @ V)[0]
                out[k] += np.einsum("j,kjc->kc", dCt, RB)
                out[k] += np.einsum("kj,kjc->kc", CR @ dAt, RB)
                out[k] += CR @ dBt
            return out
        M = z[:, None, None] * np.eye(n) - lin.Ac
        X = np.linalg.solve(M, lin.Bc.astype(complex))  # (N, n, 3)
        Y = np.linalg.solve(np.swapaxes(M, 1, 2), lin.Cc.T.astype(complex))  # (N, n, 1)
        for k in range(d):
            out[k] += (lin.dCc[k] @ X)[:, 0, :]
            out[k] += (np.swapaxes(Y, 1, 2) @ (lin.dAc[k] @ X))[:, 0, :]
            out[k] += (np.swapaxes(Y, 1, 2) @ lin.dBc[k])[:, 0, :]
        return out

    def dK_dz(self, z: complex) -> np.ndarray:
        """d K / d z at one point, (3,)."""
        lin = self.lin
        if not lin.order:
            return np.zeros(3, dtype=complex)
        M = z * np.eye(lin.order) - lin.Ac
        X = np.linalg.solve(M, lin.Bc.astype(complex))
        return -(lin.Cc @ np.linalg.solve(M, X))[0]


def loop_gain(K: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``L = -K P`` broken at the plant input, from (N, 3) responses, (N,)."""
    return -np.sum(K * P, axis=-1)


# ------------------------------------------------------------------------ crossings


@dataclass(frozen=True)
class Crossing:
    """A refined crossing of the loop gain and the derivative of its margin.

    Attributes
    ----------
    omega : float
        Frequency, rad/s (NaN without a crossing).
    margin : float
        Phase margin (deg) at a gain crossover, or gain margin (dB) at a phase crossover
        (inf without a crossing).
    gradient : ndarray, (d,)
        d margin / d names (zeros without a crossing, or when not asked for).
    """

    omega: float
    margin: float
    gradient: np.ndarray


def _phase_margin_deg(L: complex) -> float:
    return float(np.remainder(np.degrees(np.angle(L)), 360.0) - 180.0)


def first_crossings(
    resp: ControllerResponse,
    plant: PlantResponse,
    omega: np.ndarray,
    L: np.ndarray,
    P: np.ndarray,
    grad: bool = False,
) -> tuple[Crossing, Crossing]:
    """The first gain crossover (phase margin) and the first phase crossover above it (gain
    margin), refined by Brent's method, with implicit-function derivatives when ``grad``.

    Parameters
    ----------
    resp : ControllerResponse
    plant : PlantResponse
    omega : ndarray, (N,)
        Ascending grid, rad/s.
    L, P : ndarray
        Loop gain (N,) and plant response (N, 3) on the grid.
    grad : bool
    """
    dt = resp.lin.dt
    d = len(resp.lin.names)

    def one(x: float) -> complex:
        z = np.exp(1j * x * dt)
        return complex(loop_gain(resp.K(np.array([z])), plant.P(np.array([z])))[0])

    lg = np.log(np.abs(L))
    gcs = np.flatnonzero((lg[:-1] > 0) & (lg[1:] <= 0))
    none = Crossing(math.nan, math.inf, np.zeros(d))
    pm = none
    start = 0
    if gcs.size:
        i = int(gcs[0])
        wc = brentq(lambda x: math.log(abs(one(x))), omega[i], omega[i + 1], xtol=1e-14, rtol=1e-15)
        pm = _pm_crossing(resp, plant, wc, one(wc), grad)
        start = i
    im = L.imag
    pcs = [
        int(k)
        for k in np.flatnonzero(np.sign(im[start:-1]) * np.sign(im[start + 1 :]) < 0) + start
        if L.real[k] < 0 or L.real[k + 1] < 0
    ]
    gm = none
    for k in pcs:
        wp = brentq(lambda x: one(x).imag, omega[k], omega[k + 1], xtol=1e-14, rtol=1e-15)
        Lp = one(wp)
        if Lp.real < 0 and (math.isnan(pm.omega) or wp > pm.omega):
            gm = _gm_crossing(resp, plant, wp, Lp, grad)
            break
    return pm, gm


def _log_derivatives(
    resp: ControllerResponse, plant: PlantResponse, w: float, L: complex
) -> tuple[np.ndarray, complex]:
    """``d ln L / d names`` (d,) and ``d ln L / d omega`` at one frequency."""
    dt = resp.lin.dt
    z = np.exp(1j * w * dt)
    P = plant.P(np.array([z]))[0]
    K = resp.K(np.array([z]))[0]
    dL = -np.sum(resp.dK(np.array([z]))[:, 0, :] * P[None, :], axis=1)
    Lz = -(resp.dK_dz(z) @ P + K @ plant.dP_dz(z))
    return dL / L, Lz * 1j * dt * z / L


def _pm_crossing(
    resp: ControllerResponse, plant: PlantResponse, w: float, L: complex, grad: bool
) -> Crossing:
    pm = _phase_margin_deg(L)
    g = np.zeros(len(resp.lin.names))
    if grad and g.size:
        dl, lw = _log_derivatives(resp, plant, w, L)
        dw = -dl.real / lw.real  # |L(omega_c)| = 1 held
        g = np.degrees(dl.imag + lw.imag * dw)
    return Crossing(float(w), pm, g)


def _gm_crossing(
    resp: ControllerResponse, plant: PlantResponse, w: float, L: complex, grad: bool
) -> Crossing:
    gm = -20.0 * math.log10(abs(L))
    g = np.zeros(len(resp.lin.names))
    if grad and g.size:
        dl, lw = _log_derivatives(resp, plant, w, L)
        dw = -dl.imag / lw.imag  # arg L(omega_p) = pi held
        g = -(20.0 / math.log(10.0)) * (dl.real + lw.real * dw)
    return Crossing(float(w), gm, g)


# ------------------------------------------------------------------------ modes and noise


def decay_rates(A: np.ndarray, dt: float, dA: np.ndarray | None = None, k: int = 0):
    """Decay rates ``-ln|lambda_i| / dt`` (1/s) of the closed loop, slowest first.

    Parameters
    ----------
    A : ndarray, (n, n)
    dt : float
        Step, s.
    dA : ndarray, (d, n, n), optional
        With it, the derivatives of the ``k`` slowest rates are returned too (eigenvalue
        perturbation: ``d lambda = w^H dA v / (w^H v)``).
    k : int
        How many slowest rates (0: all).

    Returns
    -------
    rates : ndarray
        (k,) or (n,), 1/s (negative for an unstable mode).
    grads : ndarray or None
        (k, d).
    """
    if dA is None:
        lam = np.linalg.eigvals(A)
        rates = np.sort(-np.log(np.maximum(np.abs(lam), 1e-300)) / dt)
        return (rates[:k] if k else rates), None
    lam, vl, vr = scipy.linalg.eig(A, left=True, right=True)
    rates = -np.log(np.maximum(np.abs(lam), 1e-300)) / dt
    order = np.argsort(rates)[: k or len(rates)]
    grads = np.zeros((order.size, dA.shape[0]))
    for r, i in enumerate(order):
        w, v = vl[:, i], vr[:, i]
        dlam = np.einsum("i,kij,j->k", w.conj(), dA, v) / (w.conj() @ v)
        grads[r] = -np.real(np.conj(lam[i]) * dlam) / (abs(lam[i]) ** 2 * dt)
    return rates[order], grads


def variance_derivatives(
    F: np.ndarray,
    P: np.ndarray,
    H: np.ndarray,
    dF: np.ndarray,
    dW: np.ndarray | None = None,
) -> np.ndarray:
    """Derivatives of ``V = H P H^T``, ``P = F P F^T + W``, along each ``dF[k]`` (and ``dW[k]``).

    Forward sensitivities, one Lyapunov solve each (:func:`discrete_lyapunov`):
    ``dP = F dP F^T + dF P F^T + F P dF^T + dW``, ``dV = H dP H^T``. With eigenvalues within
    1e-6 of the unit circle (the H-inf loop's near-integrator, the gust filter) the equivalent
    adjoint formula ``2 tr(Lam dF P F^T)`` loses about five digits to cancellation; the
    forward form keeps the accuracy of the variance itself.

    Parameters
    ----------
    F, P : ndarray, (n, n)
        Stable transition matrix and the stationary covariance.
    H : ndarray, (1, n)
    dF : ndarray, (d, n, n)
    dW : ndarray, (d, n, n), optional

    Returns
    -------
    ndarray, (d,)
    """
    out = np.zeros(dF.shape[0])
    for k in range(dF.shape[0]):
        Q = dF[k] @ P @ F.T
        Q = Q + Q.T
        if dW is not None:
            Q = Q + dW[k]
        if not np.any(Q):
            continue
        out[k] = float((H @ discrete_lyapunov(F, Q) @ H.T).item())
    return out


def noise_variance(
    A: np.ndarray,
    Ce: np.ndarray,
    inputs: list[tuple[float, np.ndarray, np.ndarray | None]],
    dA: np.ndarray | None = None,
) -> tuple[float, np.ndarray | None]:
    """Stationary variance of ``Ce x`` driven by white noises, and its derivative.

    ``x+ = A x + sum_j b_j n_j`` with ``Var n_j = s_j``: ``V = Ce P Ce^T``,
    ``P = A P A^T + sum_j s_j b_j b_j^T``; the derivative by :func:`variance_derivatives`
    with ``dW = sum_j s_j (db_j b_j^T + b_j db_j^T)``.

    Parameters
    ----------
    A : ndarray, (n, n)
        Stable closed loop.
    Ce : ndarray, (1, n)
    inputs : list of (s_j, b_j (n,), db_j (d, n) or None)
    dA : ndarray, (d, n, n), optional

    Returns
    -------
    (float, ndarray or None)
        V (unit of Ce squared) and dV (d,).
    """
    W = np.zeros_like(A)
    for s, b, _ in inputs:
        W += s * np.outer(b, b)
    P = discrete_lyapunov(A, W)
    V = max(float((Ce @ P @ Ce.T).item()), 0.0)
    if dA is None:
        return V, None
    dW = np.zeros_like(dA)
    for s, b, db in inputs:
        if db is not None:
            outer = np.einsum("ki,j->kij", db, b)
            dW += s * (outer + np.swapaxes(outer, 1, 2))
    return V, variance_derivatives(A, P, Ce, dA, dW)
