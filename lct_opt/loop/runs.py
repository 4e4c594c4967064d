"""Running a controller on a scenario: wind per run, loop inputs, the simulator.

Owns the glue from (setup, scenario, seeds) to a SimResult. Must not synthesise or plot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lct_opt.loop.inputs import DiscretePlant
from lct_opt.loop.setup import ControllerSetup
from lct_opt.loop.simulator import SimOptions, SimResult, Simulator
from lct_opt.model.params import ModelData, PlantParams
from lct_opt.model.scenario import Scenario


def wind_torque_batch(
    scenario: Scenario, model: ModelData, seeds: list[int], wind_file: str | Path | None = None
) -> np.ndarray:
    """Wind torque for each run, (n_runs, N) N m: seeded realisations or a replayed record.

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
    :meth:`ControllerSetup.inputs`; the controller keeps the nominal model.
    """
    seeds = [0] if seeds is None else list(seeds)
    T_d = wind_torque_batch(scenario, model, seeds, wind_file)
    sim = Simulator(setup.structure, scenario.dt, scenario.n_steps, options)
    inp = setup.inputs(model, scenario, true_plant=true_plant, plant_mats=plant_mats)
    labels = [
        f"{scenario.name}/seed{s}" if wind_file is None else f"{scenario.name}/record"
        for s in seeds
    ]
    res = sim.run(inp, T_d, scenario.window, labels)
    res.meta.update(
        {
            "controller": setup.name,
            "scenario": scenario.name,
            "seeds": seeds,
            "model_hash": model.hash,
            "scenario_hash": scenario.hash,
        }
    )
    return res
