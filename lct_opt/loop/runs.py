"""Running a controller on a scenario: wind per run, loop inputs, the simulator.

Owns the glue from (setup, scenario, seeds) to a SimResult, on the batched path (the wind
realised in compiled code straight into the kernels' lane layout) and on the reference path
(the wind by NumPy and SciPy, one compiled call per run). Must not synthesise or plot.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from lct_opt.loop.inputs import DiscretePlant
from lct_opt.loop.lanes import LaneTorque
from lct_opt.loop.setup import ControllerSetup
from lct_opt.loop.simulator import SimOptions, SimResult, Simulator
from lct_opt.model.params import ModelData, PlantParams
from lct_opt.model.scenario import Scenario


def wind_torque_batch_reference(
    scenario: Scenario, model: ModelData, seeds: list[int], wind_file: str | Path | None = None
) -> np.ndarray:
    """Wind torque for each run, (n_runs, N) N m: seeded realisations by NumPy and SciPy
    (:func:`lct_opt.model.wind.realize_batch`) or a replayed record.

    A record's torque column is replayed as written; a speed-only record goes through the
    model's admittance and torque law (:func:`lct_opt.model.wind.replay.replay_record`).
    """
    from lct_opt.io.limits import check_run_batch
    from lct_opt.model import wind

    check_run_batch(len(seeds), scenario.n_steps, f"scenario {scenario.name}")
    if wind_file is not None:
        rec = wind.load_wind_record(wind_file)
        t = np.arange(scenario.n_steps) * scenario.dt
        T = wind.record_torque(rec, t, model.wind)
        return np.tile(T, (len(seeds), 1))
    return np.asarray(wind.realize_batch(scenario, model.wind, seeds)).T


def wind_torque_lanes(
    scenario: Scenario, model: ModelData, seeds: list[int], wind_file: str | Path | None = None
) -> LaneTorque:
    """The wind torque of each run in the kernels' lane layout, N m.

    Seeded realisations go through the compiled pre-pass
    (:func:`lct_opt.loop.windpass.torque_lanes`); a record, or a machine without a C
    compiler, through :func:`wind_torque_batch_reference`. The torque is the same to the
    last bit either way.
    """
    from lct_opt.io.limits import check_run_batch

    check_run_batch(len(seeds), scenario.n_steps, f"scenario {scenario.name}")
    if wind_file is None:
        from lct_opt.loop.windpass import torque_lanes

        lanes = torque_lanes(scenario, model.wind, seeds)
        if lanes is not None:
            return lanes
    return LaneTorque.from_rows(wind_torque_batch_reference(scenario, model, seeds, wind_file))


def wind_torque_batch(
    scenario: Scenario, model: ModelData, seeds: list[int], wind_file: str | Path | None = None
) -> np.ndarray:
    """Wind torque for each run, (n_runs, N) N m: seeded realisations or a replayed record.

    The same numbers as :func:`wind_torque_batch_reference`, realised in compiled code.
    """
    return wind_torque_lanes(scenario, model, seeds, wind_file).rows()


def _labels(scenario: Scenario, seeds: list[int], wind_file: str | Path | None) -> list[str]:
    return [
        f"{scenario.name}/seed{s}" if wind_file is None else f"{scenario.name}/record"
        for s in seeds
    ]


def _meta(setup: ControllerSetup, scenario: Scenario, model: ModelData, seeds: list[int]) -> dict:
    return {
        "controller": setup.name,
        "scenario": scenario.name,
        "seeds": seeds,
        "model_hash": model.hash,
        "scenario_hash": scenario.hash,
    }


def simulate(
    setup: ControllerSetup,
    scenario: Scenario,
    model: ModelData,
    seeds: list[int] | None = None,
    wind_file: str | Path | None = None,
    options: SimOptions | None = None,
    true_plant: PlantParams | None = None,
    plant_mats: DiscretePlant | None = None,
) -> SimResult:
    """Simulate one controller on one scenario for several seeds in one batch.

    ``true_plant`` and ``plant_mats`` set the simulated plant as in
    :meth:`ControllerSetup.inputs`; the controller keeps the nominal model. The result's
    ``wall_s`` covers the whole call (loop inputs, wind, simulation, scoring), itemised in
    ``wall_breakdown``. Without a compiler this is :func:`simulate_reference`, but with
    the whole call timed.
    """
    t0 = time.perf_counter()
    seeds = [0] if seeds is None else list(seeds)
    sim = Simulator(setup.structure, scenario.dt, scenario.n_steps, options)
    inp = setup.inputs(model, scenario, true_plant=true_plant, plant_mats=plant_mats)
    t1 = time.perf_counter()
    labels = _labels(scenario, seeds, wind_file)
    batched = sim.batched
    if batched:
        torque = wind_torque_lanes(scenario, model, seeds, wind_file)
        t2 = time.perf_counter()
        res = sim.run_lanes(inp, torque, scenario.window, labels)
        parts = dict(res.wall_breakdown)
    else:
        T_d = wind_torque_batch_reference(scenario, model, seeds, wind_file)
        t2 = time.perf_counter()
        res = sim.run_reference(inp, T_d, scenario.window, labels)
        parts = {"kernel": res.wall_s}
    wall = time.perf_counter() - t0
    if not batched:
        parts["scoring"] = wall - (t2 - t0) - parts["kernel"]
    parts = {"setup": t1 - t0, "wind": t2 - t1, **parts}
    res = replace(res, wall_s=wall, wall_breakdown=parts)
    res.meta.update(_meta(setup, scenario, model, seeds))
    return res


def simulate_reference(
    setup: ControllerSetup,
    scenario: Scenario,
    model: ModelData,
    seeds: list[int] | None = None,
    wind_file: str | Path | None = None,
    options: SimOptions | None = None,
    true_plant: PlantParams | None = None,
    plant_mats: DiscretePlant | None = None,
) -> SimResult:
    """The reference path of :func:`simulate`: the wind by NumPy and SciPy, one compiled
    horizon call per run, scores in NumPy; ``wall_s`` is the time in the compiled calls."""
    seeds = [0] if seeds is None else list(seeds)
    T_d = wind_torque_batch_reference(scenario, model, seeds, wind_file)
    sim = Simulator(setup.structure, scenario.dt, scenario.n_steps, options)
    inp = setup.inputs(model, scenario, true_plant=true_plant, plant_mats=plant_mats)
    res = sim.run_reference(inp, T_d, scenario.window, _labels(scenario, seeds, wind_file))
    res.meta.update(_meta(setup, scenario, model, seeds))
    return res
