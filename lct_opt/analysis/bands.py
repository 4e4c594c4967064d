"""Where the stationary pointing error lives in frequency: its variance band by band.

Owns the error spectrum of the discrete fine-tracking loop under the sampled wind (torque
linearised about the mean wind) and its integral over frequency bands on the unit circle.
Must not plot, simulate or change the loop; the loop is lct_opt.loop.linearize.discrete_loop
and the wind lct_opt.model.wind.sampled, exactly as lct_opt.analysis.stationary uses them.

With ``H(z) = C_e (zI - A)^-1 B_d`` the loop (arcsec per N m) and
``c(z) = C_f (zI - A_f)^-1`` the sampled effective gust, the error spectrum per sample is

    Phi(theta) = |H(e^{j theta})|^2 g_1^2 c Q_f c^H,      sigma^2 = (1/pi) int_0^pi Phi d theta,

and the band ``[f_1, f_2]`` holds ``(1/pi) int Phi d theta`` over ``theta = 2 pi f dt`` in
``[2 pi f_1 dt, 2 pi f_2 dt]``. The bands together hold the fluctuation variance
``std_arcsec^2`` of :func:`lct_opt.analysis.stationary.stationary_rms` (a Lyapunov solve);
:attr:`ErrorBands.closure` says how closely (``BANDS_RTOL``). The bias is the 0 Hz line and
no band's.

The integral is adaptive Gauss-Legendre in ``ln theta``: 10 nodes per panel, and a panel
is split until it and its halves agree to ``BANDS_RTOL`` of its own integral plus its share
(in proportion to its log-width) of ``BANDS_RTOL`` of the total variance. The first panels
are a quarter decade wide, with extra breaks around every lightly damped pole of the loop
and the wind (its angle, +-1, 2 and 4 of its decay per sample), so the 13 Hz ringing of a
loop is resolved. Below ``theta_min``, far under the slowest pole, the spectrum is flat and
is added as a rectangle.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from lct_opt.analysis.stationary import stationary_error
from lct_opt.io.errors import ConfigError
from lct_opt.model.scenario import Scenario
from lct_opt.model.wind.sampled import SampledWind, sampled_wind

BAND_EDGES_HZ = (0.0, 0.1, 1.0, 10.0, 20.0, math.inf)
"""Default band edges, Hz: 0-0.1 (the gust's bulk), 0.1-1, 1-10 (the loop's bandwidth),
10-20 (the 13 Hz reflector mode) and 20 Hz to Nyquist (``inf`` stands for 1/(2 dt))."""

BANDS_RTOL = 1e-9
"""Quadrature target: the bands' sum is within ``2 BANDS_RTOL`` of the total fluctuation
variance. The spectrum itself is accurate to about 1e-10 relative (a balanced complex
solve; checked against 40-digit arithmetic at the 13 Hz peak of H-inf+LQR-DOB), so a
tighter target would chase round-off."""

MIN_PANEL = 1e-9
"""Narrowest panel, in ln theta: one this narrow is kept as it is (round-off guard)."""

_GL_X, _GL_W = np.polynomial.legendre.leggauss(10)
_CHUNK = 2048  # frequencies per batched solve (memory); results do not depend on it
_MAX_ROUNDS = 60


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Band:
    """The error variance in one frequency band.

    Attributes
    ----------
    f_lo_hz, f_hi_hz : float
        Band edges, Hz (``f_hi_hz`` is the Nyquist frequency for the last band).
    variance_arcsec2 : float
        ``(1/pi) int Phi d theta`` over the band, arcsec^2.
    share : float
        ``variance_arcsec2`` over the total fluctuation variance, 1.
    """

    f_lo_hz: float
    f_hi_hz: float
    variance_arcsec2: float
    share: float

    @property
    def label(self) -> str:
        """``"0-0.1 Hz"``."""
        return f"{self.f_lo_hz:g}-{self.f_hi_hz:g} Hz"


@dataclass(frozen=True)
class ErrorBands:
    """The stationary error of one loop under one wind, band by band.

    Attributes
    ----------
    label : str
        The controller and its gains, e.g. ``default:p``.
    controller : str
        One of the four controllers.
    scenario : str
    admittance : str
        The wind model's admittance kind (``none``: the whole gust acts).
    stable : bool
        Spectral radius of the loop below 1 (otherwise every variance is inf).
    bands : tuple of Band
    variance_arcsec2 : float
        Fluctuation variance ``std_arcsec^2`` from the Lyapunov solve, arcsec^2.
    bias_arcsec, rms_arcsec : float
        Mean error and stationary RMS (:class:`lct_opt.analysis.stationary.StationaryRMS`).
    closure : float
        ``sum of the band variances / variance_arcsec2 - 1`` (0 for exact quadrature).
    """

    label: str
    controller: str
    scenario: str
    admittance: str
    stable: bool
    bands: tuple[Band, ...]
    variance_arcsec2: float
    bias_arcsec: float
    rms_arcsec: float
    closure: float

    @property
    def std_arcsec(self) -> float:
        """Fluctuation standard deviation, arcsec."""
        return math.sqrt(self.variance_arcsec2)

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "bands"}
        d["bands"] = [
            {
                "f_lo_hz": b.f_lo_hz,
                "f_hi_hz": b.f_hi_hz,
                "variance_arcsec2": b.variance_arcsec2,
                "share": b.share,
            }
            for b in self.bands
        ]
        return d


# ------------------------------------------------------------------------- spectrum


def _balanced(A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """``(D^-1 A D, D^-1 B, C D)`` with D from ``scipy.linalg.matrix_balance``."""
    _, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    d = np.asarray(d, dtype=float)
    return A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :]


def error_psd_function(
    A: np.ndarray, Bd: np.ndarray, Ce: np.ndarray, wind: SampledWind
) -> Callable[[np.ndarray], np.ndarray]:
    """``theta -> Phi(theta)``: the error spectrum per sample, arcsec^2 per rad/sample.

    Parameters
    ----------
    A, Bd, Ce : ndarray
        The discrete loop (:class:`lct_opt.loop.linearize.DiscreteLoop`): (n, n), (n, 1) per
        N m, (1, n) arcsec.
    wind : SampledWind
        The linear torque term ``g1 C_f x`` drives the loop.
    """
    A, Bd, Ce = _balanced(
        np.asarray(A, float),
        np.asarray(Bd, float).reshape(-1, 1),
        np.asarray(Ce, float).reshape(1, -1),
    )
    Af, Qf, Cf = np.asarray(wind.Ad), np.asarray(wind.Qd), np.asarray(wind.C)
    n, nf, g1 = A.shape[0], Af.shape[0], wind.g1

    def phi(theta: np.ndarray) -> np.ndarray:
        th = np.asarray(theta, dtype=float).ravel()
        out = np.empty(th.size)
        for k0 in range(0, th.size, _CHUNK):
            z = np.exp(1j * th[k0 : k0 + _CHUNK])
            M = z[:, None, None] * np.eye(n) - A
            H = (Ce @ np.linalg.solve(M, np.broadcast_to(Bd, (z.size, n, 1))))[:, 0, 0]
            Mf = np.swapaxes(z[:, None, None] * np.eye(nf) - Af, 1, 2)
            c = np.linalg.solve(Mf, np.broadcast_to(Cf.T, (z.size, nf, 1)))[:, :, 0]
            S = g1**2 * np.real(np.einsum("ki,ij,kj->k", c, Qf, c.conj()))
            out[k0 : k0 + z.size] = np.abs(H) ** 2 * S
        return out

    return phi


# ------------------------------------------------------------------------ quadrature


def _gl(g: Callable[[np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """10-point Gauss-Legendre integrals of g over the panels [a_i, b_i]."""
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    u = mid[:, None] + half[:, None] * _GL_X[None, :]
    return half * (g(u.ravel()).reshape(u.shape) @ _GL_W)


def _adaptive(g, breaks: np.ndarray, density: float, rtol: float) -> float:
    """``int g du`` over ``[breaks[0], breaks[-1]]``.

    A panel is kept when it and its two halves agree within ``density`` times its width plus
    ``rtol`` times its integral (the spectrum's round-off is relative, and a resonance
    concentrates much of the variance in a narrow panel), or when it is narrower than
    MIN_PANEL. The error is at most ``rtol`` of the integral plus ``density`` times the
    range's width.
    """
    a, b = breaks[:-1], breaks[1:]
    total = 0.0
    for _ in range(_MAX_ROUNDS):
        m = 0.5 * (a + b)
        whole = _gl(g, a, b)
        fine = _gl(g, a, m) + _gl(g, m, b)
        allowed = density * (b - a) + rtol * np.abs(fine)
        ok = (np.abs(whole - fine) <= allowed) | (b - a < MIN_PANEL)
        total += float(np.sum(fine[ok]))
        a, b = np.concatenate([a[~ok], m[~ok]]), np.concatenate([m[~ok], b[~ok]])
        if a.size == 0:
            return total
    raise ValueError("the band integral did not converge; is the loop stable?")


def _pole_breaks(eigs: np.ndarray) -> np.ndarray:
    """Angles, rad/sample, around which the spectrum has its features."""
    out = []
    for lam in eigs:
        r = abs(lam)
        if r <= 0.0 or r >= 1.0:
            continue
        decay = -math.log(r)
        centre = abs(float(np.angle(lam)))
        if centre == 0.0:
            out.append(decay)
        else:
            out += [centre + k * decay for k in (-4, -2, -1, 0, 1, 2, 4)]
    return np.asarray(out, dtype=float)


def band_variances(
    A: np.ndarray,
    Bd: np.ndarray,
    Ce: np.ndarray,
    wind: SampledWind,
    theta_edges: Sequence[float] | np.ndarray,
    total: float,
    rtol: float | None = None,
) -> np.ndarray:
    """``(1/pi) int Phi d theta`` over each band ``[theta_edges[i], theta_edges[i+1]]``.

    Parameters
    ----------
    A, Bd, Ce : ndarray
        The stable discrete loop.
    wind : SampledWind
    theta_edges : sequence of float
        Band edges in rad/sample, increasing from 0 to at most pi.
    total : float
        The total fluctuation variance, arcsec^2 (sets the absolute tolerance).
    rtol : float, optional
        Quadrature target relative to ``total``; :data:`BANDS_RTOL` by default.

    Returns
    -------
    ndarray, (n_bands,)
        arcsec^2.
    """
    edges = np.asarray(theta_edges, dtype=float)
    phi = error_psd_function(A, Bd, Ce, wind)
    eigs = np.concatenate([np.linalg.eigvals(A), np.linalg.eigvals(wind.Ad)])
    mags = np.abs(eigs)
    slowest = float(np.min(-np.log(mags[(mags > 0) & (mags < 1)]), initial=1.0))
    th_min = min(1e-10, 1e-4 * slowest)
    u_lo, u_hi = math.log(th_min), math.log(edges[-1])
    tol = BANDS_RTOL if rtol is None else rtol
    density = tol * max(total, 1e-300) / (u_hi - u_lo)
    feats = _pole_breaks(eigs)

    def g(u: np.ndarray) -> np.ndarray:
        th = np.exp(u)
        return th * phi(th) / math.pi

    out = np.empty(edges.size - 1)
    for i in range(edges.size - 1):
        lo = max(edges[i], th_min)
        hi = edges[i + 1]
        grid = np.geomspace(lo, hi, max(2, math.ceil(4 * math.log10(hi / lo)) + 1))
        inner = feats[(feats > lo) & (feats < hi)]
        breaks = np.log(np.unique(np.concatenate([grid, inner])))
        out[i] = _adaptive(g, breaks, density, tol)
        if edges[i] == 0.0:
            out[i] += th_min * float(phi(np.array([th_min]))[0]) / math.pi
    return out


# ------------------------------------------------------------------------ public API


def _theta_edges(edges_hz: Sequence[float], dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(edges in Hz with inf as Nyquist, edges in rad/sample); checks them."""
    nyq = 0.5 / dt
    e = np.asarray([nyq if math.isinf(v) else float(v) for v in edges_hz], dtype=float)
    ok = (
        e.size >= 2
        and e[0] == 0.0
        and bool(np.all(np.diff(e) > 0))
        and e[-1] >= nyq * (1 - 1e-12)
        and bool(np.all(np.isfinite(e)))
    )
    if not ok:
        raise ConfigError(
            None,
            "bands",
            f"band edges {list(edges_hz)} Hz do not run upwards from 0 Hz to the Nyquist "
            f"frequency {nyq:g} Hz",
            "give increasing edges starting at 0 and ending at the Nyquist frequency (or inf)",
        )
    e[-1] = nyq
    return e, 2.0 * math.pi * e * dt


def error_bands(
    setup,
    model,
    scenario: Scenario,
    edges_hz: Sequence[float] = BAND_EDGES_HZ,
    label: str | None = None,
) -> ErrorBands:
    """The stationary error of a controller on a scenario, band by band (linear torque).

    Parameters
    ----------
    setup : lct_opt.loop.setup.ControllerSetup
        Ideal sampling (as :func:`lct_opt.analysis.stationary.stationary_rms`).
    model : lct_opt.model.params.ModelData
        Nominal model and wind constants (its admittance included).
    scenario : Scenario
    edges_hz : sequence of float
        Band edges, Hz, from 0 to the Nyquist frequency (``inf`` for it).
    label : str, optional
        Default: the controller's name.

    Returns
    -------
    ErrorBands
    """
    from lct_opt.loop.linearize import discrete_loop

    e_hz, e_th = _theta_edges(edges_hz, scenario.dt)
    loop = discrete_loop(setup.structure, setup.inputs(model, scenario), scenario.dt)
    w = sampled_wind(scenario, model.wind, "linear")
    ref = stationary_error(loop.A, loop.Bd, loop.Ce, w, scenario.dt)
    total = ref.std_arcsec**2
    if not ref.stable:
        var = np.full(e_hz.size - 1, math.inf)
    elif w.n_filter == 0 or w.g1 == 0.0:
        var = np.zeros(e_hz.size - 1)
    else:
        var = band_variances(loop.A, loop.Bd, loop.Ce, w, e_th, total)
    bands = tuple(
        Band(
            float(e_hz[i]),
            float(e_hz[i + 1]),
            float(var[i]),
            float(var[i] / total) if ref.stable and total > 0 else math.nan,
        )
        for i in range(var.size)
    )
    closure = float(np.sum(var) / total - 1.0) if ref.stable and total > 0 else math.nan
    return ErrorBands(
        label=label or setup.name,
        controller=setup.name,
        scenario=scenario.name,
        admittance=model.wind.admittance,
        stable=bool(ref.stable),
        bands=bands,
        variance_arcsec2=float(total),
        bias_arcsec=float(ref.bias_arcsec),
        rms_arcsec=float(ref.rms_arcsec),
        closure=closure,
    )


def admittance_bands(
    sources: Sequence[tuple[str, object]],
    model,
    scenario: Scenario,
    edges_hz: Sequence[float] = BAND_EDGES_HZ,
) -> list[ErrorBands]:
    """Each (label, setup) without and then with the model's admittance.

    "Without" is the model with ``dataclasses.replace(model.wind, admittance="none")``: the
    whole free-stream gust acts. The controllers are the same in both (the admittance is no
    part of the plant). A model without an admittance gives one row per source.
    """
    winds = [model]
    if model.wind.admittance != "none":
        winds.insert(0, model.replace(wind=replace(model.wind, admittance="none")))
    return [
        error_bands(setup, m, scenario, edges_hz, label) for label, setup in sources for m in winds
    ]
