"""Solver-independent checks of a synthesized loop (LFT, H-inf norm, margins); no backend.

Owns the numerics that verify a controller. Must not call a synthesis backend (no slycot,
no cvxpy): every number here is computed from the matrices alone, with numpy and scipy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import brentq, minimize_scalar


@dataclass(frozen=True)
class StateSpaceData:
    """Plain continuous-time matrices (A, B, C, D), shapes (n,n), (n,m), (p,n), (p,m)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def lft(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    Ak: np.ndarray,
    Bk: np.ndarray,
    Ck: np.ndarray,
    Dk: np.ndarray,
    nu: int,
    ny: int,
) -> StateSpaceData:
    """Lower LFT of a generalized plant with a controller u = K y (D22 must be zero).

    Parameters
    ----------
    A, B, C, D : ndarray
        Generalized plant with inputs [w; u] and outputs [z; y]; the last ``nu`` inputs are u,
        the last ``ny`` outputs are y.
    Ak, Bk, Ck, Dk : ndarray
        Controller from y to u.
    nu, ny : int
        Numbers of controls and measurements.

    Returns
    -------
    StateSpaceData
        Closed loop from w to z, states [x; x_K].
    """
    B1, B2 = B[:, :-nu], B[:, -nu:]
    C1, C2 = C[:-ny], C[-ny:]
    D11, D12, D21 = D[:-ny, :-nu], D[:-ny, -nu:], D[-ny:, :-nu]
    Acl = np.block([[A + B2 @ Dk @ C2, B2 @ Ck], [Bk @ C2, Ak]])
    Bcl = np.vstack([B1 + B2 @ Dk @ D21, Bk @ D21])
    Ccl = np.hstack([C1 + D12 @ Dk @ C2, D12 @ Ck])
    Dcl = D11 + D12 @ Dk @ D21
    return StateSpaceData(Acl, Bcl, Ccl, Dcl)


def series(
    A1: np.ndarray,
    B1: np.ndarray,
    C1: np.ndarray,
    D1: np.ndarray,
    A2: np.ndarray,
    B2: np.ndarray,
    C2: np.ndarray,
    D2: np.ndarray,
) -> StateSpaceData:
    """Series connection G2 * G1 (G1 first), states [x1; x2]."""
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]])
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return StateSpaceData(A, B, C, D2 @ D1)


def _balanced(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, ...]:
    if A.shape[0] == 0:
        return A, B, C
    _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A * sc[None, :] / sc[:, None], B / sc[:, None], C * sc[None, :]


class _FreqEval:
    """Frequency response through a Hessenberg form (one O(n^2) solve per frequency)."""

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> None:
        A, B, C = _balanced(A, B, C)
        H, Q = scipy.linalg.hessenberg(A, calc_q=True)
        self.H = H
        self.Bq = Q.T @ B
        self.Cq = C @ Q
        self.D = D
        self.n = A.shape[0]

    def __call__(self, w: float) -> np.ndarray:
        if self.n == 0:
            return self.D.astype(complex)
        M = 1j * w * np.eye(self.n) - self.H
        return self.Cq @ np.linalg.solve(M, self.Bq) + self.D

    def sigma(self, w: float) -> float:
        return float(np.linalg.svd(self(w), compute_uv=False)[0])


@dataclass(frozen=True)
class NormResult:
    """An H-inf norm with the frequency of its peak.

    Attributes
    ----------
    value : float
        ||G||_inf, in the units of the system (inf when unstable).
    peak_frequency : float
        Frequency of the peak, rad/s (0 for DC, inf for the feedthrough).
    iterations : int
        Hamiltonian checks done.
    """

    value: float
    peak_frequency: float
    iterations: int


def _sweep_grid(ev: np.ndarray) -> np.ndarray:
    """Positive frequencies of the first sweep of :func:`hinf_norm`, rad/s.

    400 log-spaced points from 1e-3 x the smallest to 1e3 x the largest pole magnitude, with
    the poles' imaginary parts and magnitudes added.
    """
    mags = np.abs(ev)
    lo = max(mags.min() * 1e-3, 1e-12)
    hi = mags.max() * 1e3
    grid = np.unique(
        np.concatenate(
            [
                np.logspace(math.log10(lo), math.log10(hi), 400),
                np.abs(ev.imag),
                mags,
            ]
        )
    )
    return grid[grid > 0]


def _local_peaks(grid: np.ndarray, sv: np.ndarray, count: int = 8) -> np.ndarray:
    """The ``count`` highest local maxima of sv over the grid (ends included), rad/s."""
    idx = [
        i
        for i in range(len(grid))
        if (i == 0 or sv[i] >= sv[i - 1]) and (i == len(grid) - 1 or sv[i] >= sv[i + 1])
    ]
    idx = sorted(idx, key=lambda i: -sv[i])[:count]
    return grid[idx]


def _refine(f: _FreqEval, candidates: np.ndarray, best: float, wbest: float) -> tuple[float, float]:
    """Raise (best, wbest) by bounded maximisation of sigma_max within ±5 % of each candidate."""
    for w0 in candidates:
        if w0 <= 0:
            continue
        lw = math.log(w0)
        r = minimize_scalar(
            lambda x: -f.sigma(math.exp(x)),
            bounds=(lw - 0.05, lw + 0.05),
            method="bounded",
            options={"xatol": 1e-10},
        )
        val = -float(r.fun)
        if val > best:
            best, wbest = val, math.exp(float(r.x))
        if f.sigma(w0) > best:
            best, wbest = f.sigma(w0), w0
    return best, wbest


def _imaginary_axis_frequencies(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, g: float
) -> np.ndarray:
    """Sorted frequencies w > 0 where H(g) of :func:`hinf_norm` has an eigenvalue j w, rad/s.

    Empty when g exceeds every singular value of the (balanced) system.
    """
    p, m = D.shape
    R = g * g * np.eye(m) - D.T @ D
    Ri = np.linalg.inv(R)
    Ah = A + B @ Ri @ D.T @ C
    Hm = np.block([[Ah, B @ Ri @ B.T], [-C.T @ (np.eye(p) + D @ Ri @ D.T) @ C, -Ah.T]])
    lam = np.linalg.eigvals(Hm)
    scale = np.maximum(1.0, np.abs(lam))
    on_axis = lam[(np.abs(lam.real) <= 1e-9 * scale) & (lam.imag > 0)]
    return np.sort(on_axis.imag)


def _certify(
    f: _FreqEval,
    system: tuple[np.ndarray, ...],
    best: float,
    wbest: float,
    rtol: float,
    max_iter: int,
) -> NormResult:
    """Hamiltonian test at best (1 + rtol); refine where it fails, until it passes or stalls."""
    A, B, C, D = system
    Ab, Bb, Cb = _balanced(A, B, C)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007
        g = best * (1.0 + rtol) if best > 0 else rtol
        ws = _imaginary_axis_frequencies(Ab, Bb, Cb, D, g)
        if ws.size == 0:
            break
        before = best
        cand = np.concatenate([ws, np.sqrt(ws[:-1] * ws[1:])]) if ws.size > 1 else ws
        best, wbest = _refine(f, cand, best, wbest)
        if best <= before * (1.0 + 0.1 * rtol):
            break
    return NormResult(best, wbest, it)


def hinf_norm(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    rtol: float = 1e-7,
    max_iter: int = 30,
) -> NormResult:
    r"""H-inf norm of a stable continuous system, by sweep, refinement and Hamiltonian test.

    A lower bound from a log sweep (and DC, the feedthrough, the pole frequencies) is refined by
    bounded scalar maximisation near each local peak. It is certified by the Hamiltonian test of
    Boyd-Balakrishnan-Bruinsma-Steinbuch: :math:`\gamma` exceeds every singular value iff

    .. math::

        H(\gamma) = \begin{bmatrix} A + B R^{-1} D^T C & B R^{-1} B^T \\
        -C^T (I + D R^{-1} D^T) C & -(A + B R^{-1} D^T C)^T \end{bmatrix},
        \quad R = \gamma^2 I - D^T D

    has no imaginary eigenvalue; when it has some, the sweep restarts there.

    Parameters
    ----------
    A, B, C, D : ndarray
        The system; shapes (n,n), (n,m), (p,n), (p,m).
    rtol : float
        Relative accuracy of the certified value.
    max_iter : int
        Maximum Hamiltonian checks.

    Returns
    -------
    NormResult
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    sigD = float(np.linalg.svd(D, compute_uv=False)[0]) if D.size else 0.0
    if n == 0:
        return NormResult(sigD, math.inf, 0)
    ev = np.linalg.eigvals(A)
    if np.any(ev.real >= 0):
        return NormResult(math.inf, float(np.abs(ev[np.argmax(ev.real)].imag)), 0)
    f = _FreqEval(A, B, C, D)
    grid = _sweep_grid(ev)
    sv = np.array([f.sigma(w) for w in grid])
    best, wbest = sigD, math.inf
    dc = f.sigma(0.0)
    if dc > best:
        best, wbest = dc, 0.0
    best, wbest = _refine(f, _local_peaks(grid, sv), best, wbest)
    return _certify(f, (A, B, C, D), best, wbest, rtol, max_iter)


def is_stable(A: np.ndarray, margin: float = 0.0) -> bool:
    """True when every eigenvalue has real part < -margin (rad/s)."""
    return A.shape[0] == 0 or bool(np.all(np.linalg.eigvals(A).real < -margin))


@dataclass(frozen=True)
class Margins:
    """Classical margins of a SISO loop L (negative feedback).

    Attributes
    ----------
    gain_margin : float
        The gain margin closest to 1 in dB among the phase crossovers, 1 (inf if none).
    phase_margin_deg : float
        Smallest phase margin among the gain crossovers, deg (inf if none).
    crossover : float
        Gain crossover of that phase margin, |L(j w)| = 1, rad/s (nan if none).
    phase_crossover : float
        Phase crossover of that gain margin, rad/s (nan if none).
    gain_crossovers : tuple of float
        Every gain crossover found, rad/s.
    """

    gain_margin: float
    phase_margin_deg: float
    crossover: float
    phase_crossover: float
    gain_crossovers: tuple[float, ...]


def loop_margins(
    L: StateSpaceData, w_range: tuple[float, float] = (1e-6, 1e6), points: int = 6000
) -> Margins:
    """Gain and phase margins of a SISO loop from a dense sweep refined by root finding.

    Parameters
    ----------
    L : StateSpaceData
        The loop transfer function (may contain integrators).
    w_range : (float, float)
        Sweep range, rad/s.
    points : int
        Sweep points (log spaced).

    Returns
    -------
    Margins
    """
    f = _FreqEval(L.A, L.B, L.C, L.D)
    w = np.logspace(math.log10(w_range[0]), math.log10(w_range[1]), points)
    val = np.array([f(x)[0, 0] for x in w])
    mag = np.abs(val)
    gcs: list[tuple[float, float]] = []
    for i in np.nonzero(np.diff(np.sign(mag - 1.0)))[0]:
        x = brentq(lambda lw: abs(f(math.exp(lw))[0, 0]) - 1.0, math.log(w[i]), math.log(w[i + 1]))
        wc = math.exp(x)
        pm = (360.0 + math.degrees(float(np.angle(f(wc)[0, 0])))) % 360.0 - 180.0
        gcs.append((wc, pm))
    pcs: list[tuple[float, float]] = []
    for i in np.nonzero(np.diff(np.sign(val.imag)))[0]:
        if val[i].real >= 0 and val[i + 1].real >= 0:
            continue
        x = brentq(lambda lw: f(math.exp(lw))[0, 0].imag, math.log(w[i]), math.log(w[i + 1]))
        wp = math.exp(x)
        v = f(wp)[0, 0]
        if v.real < 0:
            pcs.append((wp, 1.0 / abs(v)))
    if gcs:
        wc, pm = min(gcs, key=lambda t: t[1])
    else:
        wc, pm = math.nan, math.inf
    if pcs:
        wp, gm = min(pcs, key=lambda t: abs(math.log(t[1])))
    else:
        wp, gm = math.nan, math.inf
    return Margins(gm, pm, wc, wp, tuple(g[0] for g in gcs))
