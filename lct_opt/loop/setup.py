"""Named controllers ready to simulate: the four of the paper's Table 2 with their gains.

Owns :class:`ControllerSetup`. Must not synthesise (it loads a controller or asks
lct_opt.synth for one), simulate or plot.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from lct_opt.controllers.catalog import CONTROLLER_NAMES, Controller
from lct_opt.controllers.gains import GainSet
from lct_opt.io import resources
from lct_opt.loop.inputs import DiscreteController, DiscretePlant, LoopInputs, loop_inputs
from lct_opt.loop.structure import N_PLANT, LoopStructure, Sampling
from lct_opt.model.params import ModelData, PlantParams
from lct_opt.model.scenario import Scenario

DEFAULT_HINF_FILE = resources.data_file("controller", "hinf_riccati")
"""The shipped H-inf controller: the Riccati route on the shipped plant and the paper's
weights (``lct-opt synth --method riccati``)."""


@dataclass(frozen=True)
class ContinuousController:
    """A continuous linear controller, input e in deg, output u in V.

    Attributes
    ----------
    A, B, C, D : ndarray
    source : str
        Where it came from (file or synthesis).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    source: str

    def discretize(self, dt: float, method: str = "tustin") -> DiscreteController:
        """Discrete controller at step ``dt`` (s); see DiscreteController.from_continuous."""
        return DiscreteController.from_continuous(self.A, self.B, self.C, self.D, dt, method)


@lru_cache(maxsize=8)
def _load_hinf_cached(path: str, mtime: float) -> ContinuousController:
    from lct_opt.synth import load_controller

    ss = load_controller(path)
    return ContinuousController(
        np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C), np.asarray(ss.D), source=path
    )


@lru_cache(maxsize=2)
def _synthesize_default() -> ContinuousController:
    from lct_opt.synth import synthesize

    res = synthesize("riccati")
    K = res.controller
    return ContinuousController(
        np.asarray(K.A),
        np.asarray(K.B),
        np.asarray(K.C),
        np.asarray(K.D),
        source="synthesized (riccati, paper weights)",
    )


def load_hinf(path: str | Path | None = None) -> ContinuousController:
    """The H-inf controller: from ``path``, else the saved default, else a fresh synthesis."""
    p = Path(path) if path is not None else DEFAULT_HINF_FILE
    if path is None and not p.exists():
        return _synthesize_default()
    return _load_hinf_cached(str(p.resolve()), p.stat().st_mtime)


@dataclass(frozen=True)
class ControllerSetup:
    """A named controller ready to simulate.

    Attributes
    ----------
    name : str
        One of ``p``, ``hinf``, ``p+lqrdob``, ``hinf+lqrdob``.
    gains : GainSet
    structure : LoopStructure
        Its ``n_plant`` is the simulated plant's state count (7 unless built for a true
        plant with unmodelled dynamics, see :meth:`with_plant_states`).
    hinf : ContinuousController or None
    """

    name: str
    gains: GainSet
    structure: LoopStructure
    hinf: ContinuousController | None

    def with_plant_states(self, n_plant: int) -> ControllerSetup:
        """The same controller around a true plant with ``n_plant`` states."""
        from dataclasses import replace

        return replace(self, structure=self.structure.with_plant_states(n_plant))

    def inputs(
        self,
        model: ModelData,
        scenario: Scenario,
        smooth_eps: float = 0.0,
        true_plant: PlantParams | None = None,
        plant_mats: DiscretePlant | None = None,
    ) -> LoopInputs:
        """The loop's numbers on ``scenario`` (see :func:`lct_opt.loop.inputs.loop_inputs`).

        Parameters
        ----------
        model : ModelData
            Nominal model: the controller's constants.
        scenario : Scenario
            Step ``dt`` (s) and reference.
        smooth_eps : float
            CSP sigmoid width for gradients, deg.
        true_plant : PlantParams, optional
            The simulated plant's parameters (its ``U_COM`` and, without ``plant_mats``, its
            dynamics).
        plant_mats : DiscretePlant, optional
            The simulated plant's matrices at ``scenario.dt``, ``structure.n_plant`` states;
            required when ``structure.n_plant != 7``.
        """
        dt_c = scenario.dt * self.structure.sampling.every
        fb = self.hinf.discretize(dt_c) if self.hinf is not None else None
        return loop_inputs(
            self.structure,
            model,
            self.gains,
            scenario.dt,
            scenario.step_deg,
            fb,
            true_plant=true_plant,
            smooth_eps=smooth_eps,
            plant_mats=plant_mats,
        )


def setup_controller(
    name: str,
    gains: GainSet | None = None,
    hinf: ContinuousController | str | Path | None = None,
    sampling: Sampling | None = None,
    n_plant: int = N_PLANT,
) -> ControllerSetup:
    """Prepare one of the four controllers of the paper's Table 2.

    Parameters
    ----------
    sampling : Sampling, optional
        Controller rate and sensors; ideal (controller at the plant step) by default.
    n_plant : int
        States of the simulated plant (7: the modelled plant; more for a true plant with
        unmodelled dynamics, whose matrices go to :meth:`ControllerSetup.inputs`).
    """
    gains = gains or GainSet()
    needs_hinf = Controller(name).uses_hinf if name in CONTROLLER_NAMES else False
    K = None
    if needs_hinf:
        K = hinf if isinstance(hinf, ContinuousController) else load_hinf(hinf)
    structure = LoopStructure.for_controller(
        name, nk=K.A.shape[0] if K is not None else 1, sampling=sampling, n_plant=n_plant
    )
    return ControllerSetup(name, gains, structure, K)
