"""lct-opt: optimal control and tuning for the LCT azimuth pointing loop.

The curated public API; submodules hold the rest (see the README's layout).
"""

import os
from importlib.metadata import PackageNotFoundError, version

# The toolbox works on many small matrices, where BLAS threads cost more than they give
# and fight the process pool of sweeps; a user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.controllers.gains import GainSet, load_gains
from lct_opt.io.errors import ConfigError, LctOptError, SimulationError, SynthesisError
from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import ControllerSetup, load_hinf, setup_controller
from lct_opt.loop.simulator import RunScore, SimOptions, SimResult, Simulator
from lct_opt.loop.structure import LoopStructure, Sampling
from lct_opt.model.params import ModelData, PlantParams, WindParams, load_model
from lct_opt.model.plant import PlantModel, build_plant, symbolic_plant
from lct_opt.model.scenario import Scenario, list_scenarios, load_scenario

try:
    __version__ = version("lct-opt")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "CONTROLLER_NAMES",
    "ConfigError",
    "ControllerSetup",
    "GainSet",
    "LctOptError",
    "LoopStructure",
    "ModelData",
    "PlantModel",
    "PlantParams",
    "RunScore",
    "Sampling",
    "Scenario",
    "SimOptions",
    "SimResult",
    "SimulationError",
    "Simulator",
    "SynthesisError",
    "WindParams",
    "__version__",
    "build_plant",
    "list_scenarios",
    "load_gains",
    "load_hinf",
    "load_model",
    "load_scenario",
    "setup_controller",
    "simulate",
    "symbolic_plant",
]
