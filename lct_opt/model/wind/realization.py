"""Gust realisations: seeded white noise through the gust filter, Eq. 35 scaling, torque.

Owns the per-run random streams and the scaled realisations of a scenario. Must not know
the plant, the controllers or the simulator; it only produces T_d on a time grid.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.model.params import WindParams
from lct_opt.model.scenario import Scenario
from lct_opt.model.wind.filter import (
    DavenportFilter,
    DiscreteGustFilter,
    GustFilter,
    _psd_factor,
    davenport_filter,
    discretize_filter,
    gust_filter,
)
from lct_opt.model.wind.spectrum import _readonly
from lct_opt.model.wind.torque import wind_torque


def _lincomb(
    coef: np.ndarray,
    parts: Sequence[np.ndarray] | np.ndarray,
    out: np.ndarray | None = None,
    tmp: np.ndarray | None = None,
) -> np.ndarray:
    """``sum_j coef[j] parts[j]`` in a fixed order, elementwise (bitwise independent of how
    many runs are stacked, unlike a BLAS product).

    ``out`` and ``tmp`` (the parts' shape) are optional work arrays: with them the sum is
    formed in place, so the long wind records allocate nothing per term. That matters under
    allocators that return every large block to the system at once (Dask's workers set
    ``MALLOC_TRIM_THRESHOLD_``, which fixes glibc's mmap threshold at 128 KiB, so each
    temporary of a 20 000-sample record costs fresh pages). The bits are the same either way.
    """
    if out is None:
        out = np.empty_like(parts[0])
    if tmp is None:
        tmp = np.empty_like(parts[0])
    np.multiply(coef[0], parts[0], out=out)
    for j in range(1, len(parts)):
        np.multiply(coef[j], parts[j], out=tmp)
        np.add(out, tmp, out=out)
    return out


def draw_noise(rng: np.random.Generator, z0: np.ndarray, e: np.ndarray) -> None:
    """Draw one run's white noise, in the order every realisation uses.

    ``z0`` (n,) first, for the initial state, then ``e`` (n_steps - 1, n) for the process
    noise, both C-contiguous and filled in place: the same stream as
    ``standard_normal(n)`` followed by ``standard_normal((n_steps - 1, n))``.
    """
    rng.standard_normal(out=z0)
    rng.standard_normal(out=e)


def _simulate(
    disc: DiscreteGustFilter,
    n_steps: int,
    rngs: Sequence[np.random.Generator],
    rows: Sequence[np.ndarray] | None = None,
) -> list[np.ndarray]:
    """Output samples ``c x_k`` for each output row c (default ``[C]``), each
    (n_steps, len(rngs)); one generator per run.

    Each generator draws, in this order, ``standard_normal(n)`` for the initial state and
    ``standard_normal((n_steps - 1, n))`` for the process noise. Because ``A_d`` is lower
    triangular, state i obeys the scalar recursion
    ``x_i[k+1] = Ad[i,i] x_i[k] + (sum_{j<i} Ad[i,j] x_j[k] + w_i[k])``, run with
    :func:`scipy.signal.lfilter` once the states j < i are known: the same recursion as
    ``x_{k+1} = A_d x_k + w_k``, evaluated state by state. Work arrays are allocated once
    per call and reused for every state.
    """
    import scipy.signal  # heavy (~0.5 s); imported on first use, not with this module

    n, R = disc.Ad.shape[0], len(rngs)
    Lp, Lq = _psd_factor(disc.P), _psd_factor(disc.Qd)
    z0 = np.empty((n, R))
    e = np.empty((n, R, n_steps - 1))  # e[j] contiguous (runs, time)
    first = np.empty(n)
    draw = np.empty((n_steps - 1, n))
    for r, rng in enumerate(rngs):
        draw_noise(rng, first, draw)
        z0[:, r] = first
        e[:, r, :] = draw.T
    seq = np.empty((R, n_steps))  # [x_i[0], drive_i[0..N-2]]
    acc = np.empty((R, n_steps - 1))
    tmp = np.empty((R, n_steps - 1))
    states: list[np.ndarray] = []
    for i in range(n):
        drive = _lincomb(Lq[i], e, seq[:, 1:], tmp)  # (R, N-1)
        if i > 0:
            coupled = _lincomb(disc.Ad[i, :i], [s[:, :-1] for s in states], acc, tmp)
            np.add(drive, coupled, out=drive)
        seq[:, 0] = _lincomb(Lp[i], z0)
        states.append(scipy.signal.lfilter([1.0], [1.0, -disc.Ad[i, i]], seq, axis=1))
    outs = [disc.C[0]] if rows is None else [np.asarray(r).ravel() for r in rows]
    return [_lincomb(c, states, np.empty_like(seq), np.empty_like(seq)).T for c in outs]


def wind_batch(
    filt: DavenportFilter | GustFilter,
    n_steps: int,
    dt: float,
    rngs: Sequence[np.random.Generator],
    effective: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Several stationary realisations of the free-stream and the effective gust.

    Parameters
    ----------
    filt : DavenportFilter or GustFilter
        Without an admittance (a DavenportFilter) the effective gust is the free-stream one.
    n_steps : int
        Samples per run, >= 2; sample k is at t_k = k dt.
    dt : float
        Step, s.
    rngs : sequence of numpy.random.Generator
        One per run.
    effective : bool
        Also form the effective gust (else the second array is the first).

    Returns
    -------
    dv, dv_e : ndarray, (n_steps, n_runs)
        Free-stream and effective gust speed, m/s, unscaled (the filter's own intensity).
    """
    if n_steps < 2:
        raise ConfigError(
            None,
            "simulation.horizon",
            f"need at least 2 steps, got {n_steps}",
            "lengthen the horizon",
        )
    disc = discretize_filter(filt, dt)
    same = not effective or np.array_equal(disc.C, disc.C_e)
    rows = [disc.C] if same else [disc.C, disc.C_e]
    dv = np.empty((n_steps, len(rngs)))
    dv_e = dv if same else np.empty((n_steps, len(rngs)))
    chunk = 32  # runs per vectorised block (memory); results do not depend on it
    for r0 in range(0, len(rngs), chunk):
        outs = _simulate(disc, n_steps, rngs[r0 : r0 + chunk], rows)
        dv[:, r0 : r0 + chunk] = outs[0]
        if not same:
            dv_e[:, r0 : r0 + chunk] = outs[1]
    return dv, dv_e


def gust_batch(
    filt: DavenportFilter | GustFilter,
    n_steps: int,
    dt: float,
    rngs: Sequence[np.random.Generator],
) -> np.ndarray:
    """Several stationary free-stream gust realisations, one per generator.

    Column r equals ``gust_realization(filt, n_steps, dt, rngs[r])`` to the last bit.

    Returns
    -------
    ndarray, (n_steps, n_runs)
        Gust speed dv, m/s, unscaled (the filter's own intensity).
    """
    return wind_batch(filt, n_steps, dt, rngs, effective=False)[0]


def gust_realization(
    filt: DavenportFilter, n_steps: int, dt: float, rng: np.random.Generator
) -> np.ndarray:
    """One stationary gust realisation by exact discretisation of the filter.

    Parameters
    ----------
    filt : DavenportFilter
    n_steps : int
        Samples, >= 2; sample k is at t_k = k dt.
    dt : float
        Step, s.
    rng : numpy.random.Generator
        Source of the white noise (see :func:`run_rng` for the seeding convention).

    Returns
    -------
    ndarray, (n_steps,)
        Gust speed dv, m/s, with the filter's own intensity (unscaled).
    """
    return gust_batch(filt, n_steps, dt, [rng])[:, 0]


def run_rng(scenario: Scenario, run_seed: int) -> np.random.Generator:
    """The generator of one run: ``default_rng(SeedSequence([scenario.seed, run_seed]))``."""
    if isinstance(run_seed, bool) or not isinstance(run_seed, int | np.integer) or run_seed < 0:
        raise ConfigError(
            None,
            "run_seed",
            f"expected an integer >= 0, got {run_seed!r}",
            "give a non-negative integer run seed",
        )
    return np.random.default_rng(np.random.SeedSequence([scenario.seed, int(run_seed)]))


# ------------------------------------------------------------------ amplitude (Eq. 35)

EXPECTED_AMPLITUDE_SAMPLES = 256
"""Monte Carlo runs behind :func:`expected_gust_amplitude`."""

EXPECTED_AMPLITUDE_SEED = 35
"""Entropy of the Monte Carlo runs: run i uses ``SeedSequence([35, i])`` (35: seed Eq. 35)."""


@dataclass(frozen=True)
class AmplitudeEstimate:
    """Monte Carlo estimate of the expected Eq. 35 amplitude of an unscaled gust filter.

    Attributes
    ----------
    mean : float
        Estimated ``E[(max dv - min dv) / 2]`` over the horizon, m/s.
    std_error : float
        Standard error of ``mean``: sample standard deviation / sqrt(n_samples), m/s.
    n_samples : int
        Runs averaged.
    """

    mean: float
    std_error: float
    n_samples: int


def gust_amplitude(dv: np.ndarray) -> np.ndarray | np.floating:
    """Eq. 35 amplitude ``(max dv - min dv) / 2`` along axis 0, m/s (dv in m/s).

    An array of shape ``dv.shape[1:]``, or a NumPy scalar for a 1-D ``dv``.
    """
    return 0.5 * (np.max(dv, axis=0) - np.min(dv, axis=0))


@functools.lru_cache(maxsize=64)
def expected_gust_amplitude(
    mean_speed: float, L_u: float, kappa: float, n_steps: int, dt: float
) -> AmplitudeEstimate:
    """Expected Eq. 35 amplitude of the unscaled filter output over ``n_steps`` samples.

    Estimator: the mean of ``(max dv - min dv) / 2`` over :data:`EXPECTED_AMPLITUDE_SAMPLES`
    independent stationary realisations (:func:`gust_batch`, run i seeded with
    ``SeedSequence([EXPECTED_AMPLITUDE_SEED, i])``), on the same grid ``t_k = k dt``. It is
    deterministic and cached per (vbar, L_u, kappa, n_steps, dt). For the seed scenarios
    (20 s, dt = 1 ms, L_u = 1200 m, kappa = 0.005) it gives 3.12, 5.22 and 7.48 m/s at
    vbar = 10, 15 and 20 m/s, each with a relative standard error of 1.1 %.

    Parameters
    ----------
    mean_speed : float
        vbar, m/s.
    L_u : float
        Length scale, m.
    kappa : float
        Surface drag coefficient, 1.
    n_steps : int
        Samples per run.
    dt : float
        Step, s.

    Returns
    -------
    AmplitudeEstimate
    """
    filt = davenport_filter(mean_speed, L_u, kappa)
    rngs = [
        np.random.default_rng(np.random.SeedSequence([EXPECTED_AMPLITUDE_SEED, i]))
        for i in range(EXPECTED_AMPLITUDE_SAMPLES)
    ]
    amps = gust_amplitude(gust_batch(filt, n_steps, dt, rngs))
    return AmplitudeEstimate(
        mean=float(np.mean(amps)),
        std_error=float(np.std(amps, ddof=1) / math.sqrt(amps.size)),
        n_samples=int(amps.size),
    )


@dataclass(frozen=True, eq=False)
class WindRealization:
    """One realised wind on the simulation grid ``t_k = k dt``, k = 0..n_steps-1.

    The simulator holds ``T_d[k]`` over ``[t_k, t_k + dt)``.

    Attributes
    ----------
    t : ndarray, (n_steps,)
        Time, s.
    dv : ndarray, (n_steps,)
        Free-stream gust speed at the dish (scaled by Eq. 35), m/s.
    v : ndarray, (n_steps,)
        Free-stream wind speed ``vbar + dv``, m/s.
    T_d : ndarray, (n_steps,)
        Torque ``k_T v_e |v_e|``, N m, of the effective speed ``v_e``.
    v_e : ndarray, (n_steps,)
        Effective wind speed ``vbar + dv_e``, the admittance-filtered speed the dish feels
        (``v`` without an admittance), m/s.
    scale : float
        Gain applied to the unscaled filter output, 1 (0 for a zero gust amplitude).
    amplitude : float
        Eq. 35 amplitude ``(max dv - min dv) / 2`` of ``dv``, m/s.
    k_T : float
        Conversion factor used, N m s^2/m^2.
    """

    t: np.ndarray
    dv: np.ndarray
    v: np.ndarray
    T_d: np.ndarray
    scale: float
    amplitude: float
    k_T: float
    v_e: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t", "dv", "v", "T_d", "v_e"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))


def _gust_scales(scenario: Scenario, wind_params: WindParams, raw: np.ndarray) -> np.ndarray:
    """Per-run gains turning unscaled gusts (n_steps, R) into the scenario's amplitude."""
    target = scenario.gust_amplitude
    if scenario.gust_scaling == "realization":
        return target / np.asarray(gust_amplitude(raw))  # raw is 2-D: one amplitude per run
    est = expected_gust_amplitude(
        scenario.mean_speed, wind_params.L_u, wind_params.kappa, scenario.n_steps, scenario.dt
    )
    return np.full(raw.shape[1], target / est.mean)


def _scaled_gusts(
    scenario: Scenario, wind_params: WindParams, run_seeds: Sequence[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Free-stream and effective gusts of the runs, scaled by Eq. 35 on the free stream."""
    n = scenario.n_steps
    rngs = [run_rng(scenario, s) for s in run_seeds]  # validates the seeds
    if scenario.gust_amplitude == 0.0:
        zero = np.zeros((n, len(rngs)))
        return zero, zero, np.zeros(len(rngs))
    if scenario.mean_speed <= 0.0:
        raise ConfigError(
            None,
            "wind.mean_speed",
            "the Davenport spectrum needs a mean speed > 0 m/s for a gust",
            "set mean_speed > 0 or gust_amplitude = 0",
        )
    filt = gust_filter(scenario.mean_speed, wind_params)
    raw, raw_e = wind_batch(filt, n, scenario.dt, rngs)
    scales = _gust_scales(scenario, wind_params, raw)
    dv = raw * scales
    return dv, (dv if raw_e is raw else raw_e * scales), scales


@dataclass(frozen=True, eq=False)
class GustPlan:
    """The numbers behind a scenario's realisations, for a replay outside NumPy.

    A run is :func:`draw_noise` from :func:`run_rng`, then ``x_0 = L_p z_0``,
    ``x_{k+1} = A_d x_k + L_q e_k`` (state i after states j < i, as :func:`wind_batch`
    evaluates it: ``x_i[k+1] = Ad[i,i] x_i[k] + (sum_j L_q[i,j] e_j[k] + sum_{j<i} Ad[i,j]
    x_j[k])``, each sum in increasing j), the unscaled gusts ``C x_k`` and ``C_e x_k`` (sums
    in increasing j), the Eq. 35 scale and the torque ``k_T v_e |v_e|`` of
    ``v_e = vbar + scale C_e x_k``. Replayed in that order it gives :func:`realize_batch`'s
    torque bit for bit.

    Attributes
    ----------
    filter : DiscreteGustFilter
    Lp, Lq : ndarray, (n, n)
        Factors of the stationary and the process-noise covariance, 1/s^1/2 (unit of w).
    mean_speed : float
        vbar, m/s.
    amplitude : float
        The Eq. 35 target A, m/s.
    fixed_scale : float or None
        The common scale of ``gust_scaling = "expected"``, 1; None when each realisation is
        scaled to A by its own (max - min)/2.
    k_T : float
        Conversion factor, N m s^2/m^2.
    """

    filter: DiscreteGustFilter
    Lp: np.ndarray
    Lq: np.ndarray
    mean_speed: float
    amplitude: float
    fixed_scale: float | None
    k_T: float


@functools.lru_cache(maxsize=64)
def _plan_filter(
    mean_speed: float, wind_params: WindParams, dt: float
) -> tuple[DiscreteGustFilter, np.ndarray, np.ndarray]:
    """The discrete gust filter and its noise factors (read-only), cached: a sweep asks for
    the same wind many times."""
    disc = discretize_filter(gust_filter(mean_speed, wind_params), dt)
    return disc, _readonly(_psd_factor(disc.P)), _readonly(_psd_factor(disc.Qd))


def gust_plan(
    scenario: Scenario, wind_params: WindParams, k_T: float | None = None
) -> GustPlan | None:
    """The :class:`GustPlan` of a scenario's wind; None for a zero gust amplitude (its torque
    is the constant ``k_T vbar |vbar|`` and no noise is drawn).

    Raises
    ------
    ConfigError
        As :func:`realize_batch` does: a gust without a positive mean speed, or fewer than
        2 steps.
    """
    if scenario.gust_amplitude == 0.0:
        return None
    if scenario.mean_speed <= 0.0:
        raise ConfigError(
            None,
            "wind.mean_speed",
            "the Davenport spectrum needs a mean speed > 0 m/s for a gust",
            "set mean_speed > 0 or gust_amplitude = 0",
        )
    if scenario.n_steps < 2:
        raise ConfigError(
            None,
            "simulation.horizon",
            f"need at least 2 steps, got {scenario.n_steps}",
            "lengthen the horizon",
        )
    disc, Lp, Lq = _plan_filter(float(scenario.mean_speed), wind_params, float(scenario.dt))
    fixed = None
    if scenario.gust_scaling != "realization":
        est = expected_gust_amplitude(
            scenario.mean_speed, wind_params.L_u, wind_params.kappa, scenario.n_steps, scenario.dt
        )
        fixed = scenario.gust_amplitude / est.mean
    return GustPlan(
        filter=disc,
        Lp=Lp,
        Lq=Lq,
        mean_speed=float(scenario.mean_speed),
        amplitude=float(scenario.gust_amplitude),
        fixed_scale=fixed,
        k_T=wind_params.k_T if k_T is None else float(k_T),
    )


def realize(
    scenario: Scenario, wind_params: WindParams, run_seed: int, k_T: float | None = None
) -> WindRealization:
    """Realise the scenario's wind for one run (seed §4.1, Eq. 35).

    The unscaled free-stream gust is the Davenport filter's output for (vbar, L_u, kappa),
    driven by the generator :func:`run_rng` ``(scenario, run_seed)``; the effective gust is
    the same realisation through the model's aerodynamic admittance
    (:func:`lct_opt.model.wind.filter.gust_filter`). Both are scaled by ``scale``, computed on
    the free stream (Eq. 35 measures the wind, not the load):

    * ``gust_scaling = "realization"``: ``scale = A / ((max - min)/2 of the unscaled gust)``,
      so Eq. 35 gives exactly the scenario's amplitude A (to floating point);
    * ``gust_scaling = "expected"``: ``scale = A / expected amplitude``
      (:func:`expected_gust_amplitude`), the same for every run, so A holds on average.

    A zero amplitude gives a zero gust (and ``scale = 0``).

    Parameters
    ----------
    scenario : Scenario
        Wind case and grid (``n_steps``, ``dt``).
    wind_params : WindParams
        ``L_u``, ``kappa`` and the default ``k_T``.
    run_seed : int
        Run index, >= 0, combined with ``scenario.seed``.
    k_T : float, optional
        Conversion factor, N m s^2/m^2; ``wind_params.k_T`` when omitted.

    Returns
    -------
    WindRealization
    """
    dv, dv_e, scales = _scaled_gusts(scenario, wind_params, [run_seed])
    kT = wind_params.k_T if k_T is None else float(k_T)
    t = np.arange(scenario.n_steps) * scenario.dt
    v = scenario.mean_speed + dv[:, 0]
    v_e = scenario.mean_speed + dv_e[:, 0]
    return WindRealization(
        t=t,
        dv=dv[:, 0],
        v=v,
        T_d=wind_torque(v_e, kT),
        scale=float(scales[0]),
        amplitude=float(gust_amplitude(dv[:, 0])),
        k_T=kT,
        v_e=v_e,
    )


def realize_batch(
    scenario: Scenario, wind_params: WindParams, run_seeds: Sequence[int], k_T: float | None = None
) -> np.ndarray:
    """Torques of many runs; column r equals ``realize(..., run_seeds[r]).T_d`` bitwise.

    Parameters
    ----------
    scenario : Scenario
    wind_params : WindParams
    run_seeds : sequence of int
        Run indices, >= 0.
    k_T : float, optional
        Conversion factor, N m s^2/m^2; ``wind_params.k_T`` when omitted.

    Returns
    -------
    ndarray, (n_steps, n_runs)
        T_d, N m, on ``t_k = k dt``.
    """
    _, dv_e, _ = _scaled_gusts(scenario, wind_params, list(run_seeds))
    kT = wind_params.k_T if k_T is None else float(k_T)
    return wind_torque(scenario.mean_speed + dv_e, kT)
