"""The exact stationary RMS held against long simulations, cell by cell.

Owns the Monte Carlo estimate, its z-score and the comparison grid. Must not format.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from lct_opt.analysis.stationary import StationaryRMS, stationary_rms
from lct_opt.model.scenario import Scenario

if TYPE_CHECKING:
    from lct_opt.loop.setup import ControllerSetup
    from lct_opt.model.params import ModelData

# ------------------------------------------------------------------- against simulation


@dataclass(frozen=True)
class SimulatedMeanSquare:
    """Monte Carlo estimate of the mean square error over a window, with its standard error.

    The runs are independent (one seed each), so the standard error of the mean square uses
    the spread across runs of the per-run window mean squares: it accounts for the time
    correlation inside a run without modelling it.

    Attributes
    ----------
    mean_square : float
        Mean over runs of the window mean square, arcsec^2 (NaN if any run diverged).
    std_error : float
        Sample standard deviation of the per-run mean squares / sqrt(n_runs), arcsec^2.
    rms_arcsec : float
        ``sqrt(mean_square)``, arcsec.
    rms_std_error : float
        Delta-method standard error of ``rms_arcsec``, ``std_error / (2 rms)``, arcsec.
    mean_rms_arcsec : float
        Mean over runs of the per-run RMS (the paper's statistic), arcsec.
    n_runs : int
    n_diverged : int
    window : tuple of float
        Scoring window, s.
    """

    mean_square: float
    std_error: float
    rms_arcsec: float
    rms_std_error: float
    mean_rms_arcsec: float
    n_runs: int
    n_diverged: int
    window: tuple[float, float]

    def z_score(self, exact: StationaryRMS) -> float:
        """``(simulated - exact mean square) / std_error``, 1."""
        if self.std_error == 0.0:
            return 0.0 if self.mean_square == exact.mean_square else float("inf")
        return (self.mean_square - exact.mean_square) / self.std_error


def simulated_mean_square(
    rms_per_run: Sequence[float], window: tuple[float, float], diverged: Sequence[bool]
) -> SimulatedMeanSquare:
    """Summarise per-run window RMS values (arcsec) as a mean-square estimate."""
    rms = np.asarray(rms_per_run, dtype=float)
    n_div = int(np.sum(np.asarray(diverged, dtype=bool)))
    n = int(rms.size)
    if n_div or n == 0:
        nan = float("nan")
        return SimulatedMeanSquare(nan, nan, nan, nan, nan, n, n_div, window)
    ms = rms**2
    mean = float(np.mean(ms))
    se = float(np.std(ms, ddof=1) / math.sqrt(n)) if n > 1 else float("nan")
    r = math.sqrt(mean)
    return SimulatedMeanSquare(
        mean,
        se,
        r,
        se / (2.0 * r) if r > 0 else float("nan"),
        float(np.mean(rms)),
        n,
        0,
        window,
    )


def compare_with_simulation(
    setup,
    model,
    scenario: Scenario,
    seeds: Sequence[int],
    *,
    torque: str = "linear",
) -> tuple[StationaryRMS, SimulatedMeanSquare]:
    """Exact stationary RMS and the simulator's estimate on the same scenario.

    The scenario is simulated with ``gust_scaling = "expected"`` (the stationary scaling);
    every other field is kept. The simulation includes the step transient, saturation and the
    torque ``k_T v|v|``; agreement needs a window that starts several
    :attr:`StationaryRMS.slowest_time_constant_s` after the switch to fine tracking.

    Parameters
    ----------
    setup : lct_opt.loop.setup.ControllerSetup
    model : lct_opt.model.params.ModelData
    scenario : Scenario
    seeds : sequence of int
        Run seeds.
    torque : {"linear", "quadratic"}
        Torque model of the exact figure.

    Returns
    -------
    (StationaryRMS, SimulatedMeanSquare)
    """
    from lct_opt.loop.runs import simulate
    from lct_opt.loop.simulator import SimOptions

    sc = replace(scenario, gust_scaling="expected")
    exact = stationary_rms(setup, model, sc, torque=torque)
    res = simulate(setup, sc, model, list(seeds), options=SimOptions(keep_traces=False))
    est = simulated_mean_square(
        [s.rms_arcsec for s in res.scores], sc.window, [s.diverged for s in res.scores]
    )
    return exact, est


# ------------------------------------------------------------ the controller x wind grid


@dataclass(frozen=True)
class ComparisonCell:
    """Exact stationary RMS against the simulator for one controller on one scenario.

    Attributes
    ----------
    scenario, controller : str
    label : str
        Gain-set label.
    exact : StationaryRMS
        Linear torque model.
    exact_quadratic : StationaryRMS
        Quadratic torque model (exact for v > 0).
    sim : SimulatedMeanSquare
        With ``gust_scaling = "expected"``, over a window where the run has settled: the
        scenario's own, or a later one of the same length on a longer run
        (:func:`settled_scenario`).
    t_linear_s : float
        Median time fine tracking starts (0 for P, which has no switch), s.
    settled : bool
        The scored window starts at least :data:`SETTLE_TAUS` ringing time constants
        (:attr:`StationaryRMS.ringing_time_constant_s`) after the last run's switch to fine
        tracking, so the oscillation the switch excites has decayed below 1 % in it, and the
        runs stay in fine tracking over it (:data:`FINE_FRACTION`): the exact figure is that
        of the linear fine-tracking loop, which a run that falls back to P is not.
    horizon_s : float
        Length of the runs scored in ``sim``, s.
    scenario_window : SimulatedMeanSquare or None
        The estimate over the scenario's own window, when ``sim`` is over a later one.
    fine_fraction : float
        Mean fraction of the scored window the runs spent in fine tracking, 1.
    """

    scenario: str
    controller: str
    label: str
    exact: StationaryRMS
    exact_quadratic: StationaryRMS
    sim: SimulatedMeanSquare
    t_linear_s: float
    settled: bool
    horizon_s: float = math.nan
    scenario_window: SimulatedMeanSquare | None = None
    fine_fraction: float = 1.0

    def row(self) -> dict[str, float | str | bool | int]:
        """Flat, JSON- and CSV-ready numbers."""
        s = self.sim
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "label": self.label,
            "exact_rms_arcsec": self.exact.rms_arcsec,
            "exact_bias_arcsec": self.exact.bias_arcsec,
            "exact_std_arcsec": self.exact.std_arcsec,
            "exact_quadratic_rms_arcsec": self.exact_quadratic.rms_arcsec,
            "exact_quadratic_bias_arcsec": self.exact_quadratic.bias_arcsec,
            "exact_quadratic_std_arcsec": self.exact_quadratic.std_arcsec,
            "sim_rms_arcsec": s.rms_arcsec,
            "sim_rms_std_error_arcsec": s.rms_std_error,
            "sim_mean_rms_arcsec": s.mean_rms_arcsec,
            "sim_mean_square": s.mean_square,
            "sim_mean_square_std_error": s.std_error,
            "n_runs": s.n_runs,
            "n_diverged": s.n_diverged,
            "z_linear": s.z_score(self.exact),
            "z_quadratic": s.z_score(self.exact_quadratic),
            "reverse_probability": self.exact.reverse_probability,
            "slowest_time_constant_s": self.exact.slowest_time_constant_s,
            "ringing_time_constant_s": self.exact.ringing_time_constant_s,
            "ringing_frequency_hz": self.exact.ringing_frequency_hz,
            "t_linear_s": self.t_linear_s,
            "settled": self.settled,
            "fine_fraction": self.fine_fraction,
            "stable": self.exact.stable,
            "window_start_s": s.window[0],
            "window_end_s": s.window[1],
            "horizon_s": self.horizon_s,
            "scenario_window_sim_rms_arcsec": (
                math.nan if self.scenario_window is None else self.scenario_window.rms_arcsec
            ),
            "scenario_window_sim_rms_std_error_arcsec": (
                math.nan if self.scenario_window is None else self.scenario_window.rms_std_error
            ),
        }


@dataclass(frozen=True)
class _GridTask:
    setups: tuple[ControllerSetup, ...]
    labels: tuple[str, ...]
    model: ModelData
    scenario: Scenario
    seeds: tuple[int, ...]


SETTLE_TAUS = 5.0
"""Ringing time constants between the last switch to fine tracking and the scored window
(the ringing has decayed to exp(-5), below 1 %)."""

FINE_FRACTION = 0.99
"""Least mean fraction of the scored window in fine tracking for a cell to count as settled
(the switch falls back to P where |e| > delta_h, and the exact figure is the fine-tracking
loop's)."""

WINDOW_STEP_S = 10.0
"""A moved window starts on a multiple of this, s, so that few run lengths (each a compiled
simulator of its own) serve the whole grid."""


def settled_scenario(scenario: Scenario, wind, t_switch_s: float, tau_ring_s: float):
    """The scenario run long enough for its window to start after the switch has rung out.

    The window (same length) is moved to the first multiple of :data:`WINDOW_STEP_S` at least
    :data:`SETTLE_TAUS` ringing time constants after ``t_switch_s``; the run ends with it. The
    gust amplitude is rescaled by the ratio of the expected Eq. 35 amplitudes over the two
    run lengths, so the ``"expected"`` gust scale, hence the gust standard deviation and the
    exact stationary figure, are those of the original scenario.

    Parameters
    ----------
    scenario : Scenario
        With ``gust_scaling = "expected"``.
    wind : lct_opt.model.params.WindParams
        ``L_u`` and ``kappa``.
    t_switch_s : float
        Latest switch to fine tracking among the runs, s.
    tau_ring_s : float
        Ringing time constant of the closed loop, s (finite).

    Returns
    -------
    Scenario or None
        None when the scenario's own window already starts late enough.
    """
    from lct_opt.model.wind import expected_gust_amplitude

    need = t_switch_s + SETTLE_TAUS * tau_ring_s
    w0, w1 = scenario.window
    if w0 >= need:
        return None
    start = WINDOW_STEP_S * math.ceil(need / WINDOW_STEP_S)
    longer = replace(scenario, horizon=start + (w1 - w0), window=(start, start + (w1 - w0)))
    amp = scenario.gust_amplitude
    if amp > 0.0:
        ratio = (
            expected_gust_amplitude(
                scenario.mean_speed, wind.L_u, wind.kappa, longer.n_steps, scenario.dt
            ).mean
            / expected_gust_amplitude(
                scenario.mean_speed, wind.L_u, wind.kappa, scenario.n_steps, scenario.dt
            ).mean
        )
        longer = replace(longer, gust_amplitude=amp * ratio)
    return longer


def _estimate(setup, task: _GridTask, sc: Scenario, W: np.ndarray):
    """Simulated window mean square of one setup on ``sc`` with wind ``W``, the switch
    times (s) of its runs, and the mean fraction of the window they spent in fine tracking
    (1 for P, which has no switch)."""
    from lct_opt.loop.simulator import SimOptions, Simulator

    sim = Simulator(setup.structure, sc.dt, sc.n_steps, SimOptions(keep_traces=True))
    res = sim.run(setup.inputs(task.model, sc), W, sc.window)
    est = simulated_mean_square(
        [s.rms_arcsec for s in res.scores], sc.window, [s.diverged for s in res.scores]
    )
    w = (res.t >= sc.window[0]) & (res.t < sc.window[1])
    fine = float(np.mean(res.fine[:, w])) if res.fine.size and w.any() else 1.0
    return est, [s.t_switch for s in res.scores if s.t_switch is not None], fine


def _grid_task(task: _GridTask) -> list[ComparisonCell]:
    from lct_opt.loop.runs import wind_torque_batch

    sc = replace(task.scenario, gust_scaling="expected")
    winds = {sc.n_steps: wind_torque_batch(sc, task.model, list(task.seeds))}
    cells = []
    for setup, label in zip(task.setups, task.labels, strict=True):
        ex = stationary_rms(setup, task.model, sc, torque="linear")
        exq = stationary_rms(setup, task.model, sc, torque="quadratic")
        est, ts, fine = _estimate(setup, task, sc, winds[sc.n_steps])
        t_lin = float(np.median(ts)) if ts else 0.0
        t_last = float(np.max(ts)) if ts else 0.0
        longer = (
            settled_scenario(sc, task.model.wind, t_last, ex.ringing_time_constant_s)
            if ex.stable and math.isfinite(ex.ringing_time_constant_s)
            else None
        )
        short, used = None, sc
        if longer is not None:
            if longer.n_steps not in winds:
                winds[longer.n_steps] = wind_torque_batch(longer, task.model, list(task.seeds))
            short, used = est, longer
            est, ts, fine = _estimate(setup, task, longer, winds[longer.n_steps])
            t_last = float(np.max(ts)) if ts else 0.0
        settled = bool(
            ex.stable
            and used.window[0] - t_last >= SETTLE_TAUS * ex.ringing_time_constant_s
            and fine >= FINE_FRACTION
        )
        cells.append(
            ComparisonCell(
                sc.name,
                setup.name,
                label,
                ex,
                exq,
                est,
                t_lin,
                settled,
                used.horizon,
                short,
                fine,
            )
        )
    return cells


def compare_grid(
    setups: Sequence,
    model,
    scenarios: Sequence[Scenario],
    seeds: Sequence[int],
    *,
    labels: Sequence[str] | None = None,
    executor=None,
    progress: Callable[[int, int], None] | None = None,
) -> list[ComparisonCell]:
    """Exact stationary RMS against the simulator on a controller x scenario grid.

    Each scenario is one executor task (its wind is realised once for every controller).

    Parameters
    ----------
    setups : sequence of lct_opt.loop.setup.ControllerSetup
    model : lct_opt.model.params.ModelData
    scenarios : sequence of Scenario
        Simulated with ``gust_scaling = "expected"``.
    seeds : sequence of int
        Run seeds per cell.
    labels : sequence of str, optional
        One per setup; the controller names by default.
    executor : lct_opt.parallel.executors.ExecutorOptions or Executor, optional
        Serial by default.
    progress : callable, optional
        ``progress(done, total)`` at the start and after each scenario.

    Returns
    -------
    list of ComparisonCell
        Scenario-major, in the order given.
    """
    from lct_opt.parallel.executors import Executor, ExecutorOptions, make_executor

    labs = tuple(labels) if labels is not None else tuple(s.name for s in setups)
    tasks = [_GridTask(tuple(setups), labs, model, sc, tuple(seeds)) for sc in scenarios]
    own = not isinstance(executor, Executor)
    ex = make_executor(executor or ExecutorOptions(kind="serial")) if own else executor
    parts: list[list[ComparisonCell]] = []
    if progress is not None:
        progress(0, len(tasks))
    try:
        for part in ex.imap(_grid_task, tasks):
            parts.append(part)
            if progress is not None:
                progress(len(parts), len(tasks))
    finally:
        if own:
            ex.close()
    return [c for part in parts for c in part]
