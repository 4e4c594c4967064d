"""lct-opt: optimal control and tuning for the pointing loop of the Leighton Chajnantor Telescope.

The curated public API, loaded on first use (importing ``lct_opt`` imports nothing heavy and
changes no process setting). A script that wants the command line's bit-for-bit determinism
runs BLAS single-threaded, for example with ``threadpoolctl.threadpool_limits(1)``; the
``lct-opt`` command and its worker processes do this themselves.

Example
-------
>>> import lct_opt as lo
>>> model = lo.load_model()
>>> res = lo.simulate(lo.setup_controller("p+lqrdob", model=model),
...                   lo.load_scenario("v15-a6"), model, seeds=[100])  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("lct-opt")
except PackageNotFoundError:  # pragma: no cover - running from a bare source tree
    __version__ = "0+unknown"

_API = {
    # model
    "load_model": "lct_opt.model.params",
    "ModelData": "lct_opt.model.params",
    "PlantParams": "lct_opt.model.params",
    "WindParams": "lct_opt.model.params",
    "build_plant": "lct_opt.model.plant",
    "symbolic_plant": "lct_opt.model.plant",
    "PlantModel": "lct_opt.model.plant",
    "load_scenario": "lct_opt.model.scenario",
    "list_scenarios": "lct_opt.model.scenario",
    "Scenario": "lct_opt.model.scenario",
    "REQUIREMENT_ARCSEC": "lct_opt.model.paper",
    # controllers
    "Controller": "lct_opt.controllers.catalog",
    "CONTROLLER_NAMES": "lct_opt.controllers.catalog",
    "GainSet": "lct_opt.controllers.gains",
    "load_gains": "lct_opt.controllers.gains",
    "StateSpaceController": "lct_opt.controllers.feedback",
    "load_controller": "lct_opt.controllers.feedback",
    # synthesis
    "synthesize": "lct_opt.synth",
    "HinfResult": "lct_opt.synth.result",
    # the loop
    "Sampling": "lct_opt.loop.structure",
    "LoopStructure": "lct_opt.loop.structure",
    "ControllerSetup": "lct_opt.loop.setup",
    "setup_controller": "lct_opt.loop.setup",
    "simulate": "lct_opt.loop.runs",
    "simulate_reference": "lct_opt.loop.runs",
    "SimOptions": "lct_opt.loop.simulator",
    "SimResult": "lct_opt.loop.simulator",
    "RunScore": "lct_opt.loop.simulator",
    "Simulator": "lct_opt.loop.simulator",
    # analysis
    "stationary_rms": "lct_opt.analysis.stationary",
    "StationaryRMS": "lct_opt.analysis.stationary",
    "run_robust": "lct_opt.analysis.robust",
    "RobustResult": "lct_opt.analysis.robust",
    "load_robust_spec": "lct_opt.analysis.robust_spec",
    # tuning
    "tune": "lct_opt.tuning.run",
    "load_tuning_spec": "lct_opt.tuning.spec",
    "load_gainset": "lct_opt.tuning.sources",
    "LoadedGains": "lct_opt.tuning.sources",
    "GainSetFile": "lct_opt.tuning.gainfile",
    # studies
    "run_sweep": "lct_opt.studies.sweep.run",
    "load_sweep_spec": "lct_opt.studies.sweep.spec",
    "export_c": "lct_opt.studies.export_c",
    # errors
    "LctOptError": "lct_opt.io.errors",
    "ConfigError": "lct_opt.io.errors",
    "SimulationError": "lct_opt.io.errors",
    "SynthesisError": "lct_opt.io.errors",
}

__all__ = sorted([*_API, "__version__"])


def __getattr__(name: str) -> Any:
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'lct_opt' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
