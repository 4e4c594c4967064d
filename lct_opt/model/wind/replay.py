"""A wind record on the simulation grid: the torque the simulator applies.

Owns replaying a record: a torque column as written, a speed column (measured free-stream
wind) through the model's aerodynamic admittance and the quasi-steady law. Must not read
files (:mod:`lct_opt.model.wind.record` does), generate wind or know the plant.

A speed-only record is the free-stream wind at the dish, as an anemometer measures it, so the
dish feels it through the admittance like the model's own gusts (Davenport's square plate,
:mod:`lct_opt.model.wind.admittance`):

    v_e = vbar_rec + chi * (v - vbar_rec),    T_d = k_T v_e |v_e|,

with ``vbar_rec`` the record's mean over the simulated span (the mean of its samples on the
simulation grid), ``chi`` the model's admittance filter for that mean speed, discretised
exactly at the simulation step with the speed held over each step (zero-order hold, as the
simulator holds the torque), and started in steady state (its state is the one a constant
speed ``v[0]`` would have left, so ``v_e[0] = v[0]`` and a constant record gives a constant
torque). A model with ``[wind.admittance] kind = "none"`` gives ``v_e = v``.

A record that ``lct-opt wind`` wrote has both columns, and its torque is replayed: the run
equals the seeded run to the last bit. With its torque column removed it is a speed record
like any measured one, and its torque differs from the seeded run's (the admittance starts in
steady state rather than in the realisation's stationary state, and is scaled by the record's
mean rather than the scenario's vbar).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.model.params import WindParams
from lct_opt.model.wind.admittance import AdmittanceFilter, admittance_filter
from lct_opt.model.wind.record import WindRecord, resample_record, resample_values
from lct_opt.model.wind.torque import wind_torque


@dataclass(frozen=True, eq=False)
class ReplayedWind:
    """A record on the simulation grid ``t_k``, as the simulator applies it.

    Attributes
    ----------
    t : ndarray, (n,)
        Grid times, s.
    T_d : ndarray, (n,)
        Torque, N m, held over ``[t_k, t_k + dt)``.
    v : ndarray or None, (n,)
        Free-stream speed on the grid, m/s (None for a torque-only record).
    v_e : ndarray or None, (n,)
        Effective speed that gave ``T_d``, m/s (None when a torque column is replayed).
    mean_speed : float
        ``vbar_rec``: mean of ``v`` on the grid, m/s (NaN without a speed column).
    source : str
        ``"torque"``: the torque column replayed; ``"speed"``: the speed through the
        admittance and the torque law.
    admittance : str
        The admittance kind applied (``none`` for a replayed torque).
    """

    t: np.ndarray
    T_d: np.ndarray
    v: np.ndarray | None
    v_e: np.ndarray | None
    mean_speed: float
    source: str
    admittance: str


def replay_record(record: WindRecord, t_grid: np.ndarray, wind: WindParams) -> ReplayedWind:
    """What the simulator applies on ``t_grid`` for a record, under a model's wind constants.

    A torque column is interpolated (exactly at grid times it has) and used as is. A
    speed-only record gets the admittance and the torque law of the module docstring.

    Parameters
    ----------
    record : WindRecord
    t_grid : ndarray, (n,)
        Grid times ``t_k = t_0 + k dt``, s, uniform (the admittance is discretised at dt).
    wind : WindParams
        ``k_T`` and the admittance (kind, area, corners).

    Raises
    ------
    ConfigError
        The record does not cover the grid, or (with a Davenport admittance) its mean speed
        over the grid is not positive; naming the file, the column and the fix.
    """
    if record.kind == "torque":
        v = None if record.speed is None else resample_values(record, t_grid, record.speed)
        mean = math.nan if v is None else float(np.mean(v))
        T = resample_record(record, t_grid)
        return ReplayedWind(np.asarray(t_grid, float), T, v, None, mean, "torque", "none")
    v = resample_record(record, t_grid)
    mean = float(np.mean(v))
    filt = _record_admittance(record, wind, mean, t_grid)
    if filt is None:
        v_e = v
    else:
        tg = np.asarray(t_grid, dtype=float)
        v_e = mean + admittance_response(filt, v - mean, (tg[-1] - tg[0]) / (tg.size - 1))
    T = wind_torque(v_e, wind.k_T)
    return ReplayedWind(np.asarray(t_grid, float), T, v, v_e, mean, "speed", wind.admittance)


def record_torque(record: WindRecord, t_grid: np.ndarray, wind: WindParams) -> np.ndarray:
    """Torque on the grid from a record (:func:`replay_record`), N m, shape (n,)."""
    return replay_record(record, t_grid, wind).T_d


def _record_admittance(
    record: WindRecord, wind: WindParams, mean: float, t_grid: np.ndarray
) -> AdmittanceFilter | None:
    """The model's admittance filter at the record's mean speed (None for ``none``)."""
    if wind.admittance == "none":
        return None
    if wind.admittance == "davenport" and not mean > 0.0:
        tg = np.asarray(t_grid, dtype=float)
        raise ConfigError(
            record.path,
            record.value_column,
            f"the record's mean speed over t = {tg[0]:g}..{tg[-1]:g} s is {mean:g} m/s; the "
            "Davenport admittance is scaled by a positive mean speed",
            "supply a record with a positive mean wind speed, add a torque column (replayed "
            'as is), or use a model with [wind.admittance] kind = "none"',
        )
    if not _is_uniform(np.asarray(t_grid, dtype=float)):
        raise ValueError("t_grid must be uniform to apply the admittance (its step is dt)")
    return admittance_filter(
        wind.admittance,
        mean,
        wind.admittance_area,
        wind.admittance_poles_hz,
        wind.admittance_zeros_hz,
    )


def _is_uniform(tg: np.ndarray) -> bool:
    if tg.size < 2:
        return False
    d = np.diff(tg)
    return bool(np.all(np.abs(d - d.mean()) <= 1e-9 * max(abs(d.mean()), 1e-300)))


def admittance_response(filt: AdmittanceFilter, u: np.ndarray, dt: float) -> np.ndarray:
    """Output of the admittance filter for the input ``u`` held over each step, started in
    steady state.

    Exact zero-order-hold discretisation ``x_{k+1} = A_d x_k + B_d u_k``, ``y_k = C x_k``,
    with ``x_0 = (I - A_d)^-1 B_d u_0`` (so ``y_0 = u_0``, the filter's DC gain being 1).
    ``A_d`` is lower triangular like ``A``; state i obeys the scalar recursion
    ``x_i[k+1] = A_d[i,i] x_i[k] + (sum_{j<i} A_d[i,j] x_j[k] + B_d[i] u_k)``.

    Parameters
    ----------
    filt : AdmittanceFilter
    u : ndarray, (n,)
        Input gust, m/s.
    dt : float
        Step, s, > 0.

    Returns
    -------
    ndarray, (n,)
        Filtered gust, m/s.
    """
    import scipy.linalg
    import scipy.signal

    u = np.asarray(u, dtype=float)
    m = filt.order
    M = np.zeros((m + 1, m + 1))
    M[:m, :m] = filt.A * dt
    M[:m, m:] = filt.B * dt
    E = scipy.linalg.expm(M)
    Ad, Bd = np.tril(E[:m, :m]), E[:m, m]
    x0 = np.linalg.solve(np.eye(m) - Ad, Bd * u[0])
    states: list[np.ndarray] = []
    for i in range(m):
        drive = Bd[i] * u[:-1]
        for j in range(i):
            drive = drive + Ad[i, j] * states[j][:-1]
        seq = np.concatenate([[x0[i]], drive])
        states.append(scipy.signal.lfilter([1.0], [1.0, -Ad[i, i]], seq))
    y = filt.C[0, 0] * states[0]
    for j in range(1, m):
        y = y + filt.C[0, j] * states[j]
    return y
