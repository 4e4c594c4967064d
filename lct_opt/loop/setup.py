"""Named controllers ready to simulate: the four of the paper's Table 2 with their gains.

Owns :class:`ControllerSetup`. Must not synthesise (it loads a controller or asks
lct_opt.synth for one), simulate or plot.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from lct_opt.controllers.catalog import CONTROLLER_NAMES, Controller
from lct_opt.controllers.feedback import StateSpaceController, load_controller
from lct_opt.controllers.gains import GainSet
from lct_opt.io import resources
from lct_opt.io.errors import ConfigError
from lct_opt.loop.inputs import DiscretePlant, LoopInputs, loop_inputs
from lct_opt.loop.structure import N_PLANT, LoopStructure, Sampling
from lct_opt.model.params import ModelData, PlantParams
from lct_opt.model.scenario import Scenario

DEFAULT_HINF_FILE = resources.data_file("controller", "hinf_riccati")
"""The shipped H-inf controller: the Riccati route on the shipped plant and the paper's
weights (``lct-opt synth --method riccati``)."""

log = logging.getLogger("lct_opt")


@lru_cache(maxsize=16)
def _read(path: str, mtime_ns: int) -> StateSpaceController:
    return load_controller(path)


def _load(path: Path) -> StateSpaceController:
    return _read(str(path.resolve()), path.stat().st_mtime_ns)


def check_designed_for(K: StateSpaceController, plant: PlantParams, path: str | Path) -> None:
    """Refuse a controller file designed for another plant.

    Raises
    ------
    ConfigError
        When the file's ``designed_for.plant_hash`` differs from ``plant``'s.
    """
    want = K.designed_for.get("plant_hash")
    if want is not None and want != plant.hash:
        raise ConfigError(
            path,
            "designed_for.plant_hash",
            f"the controller was designed for the plant {str(want)[:12]} of "
            f"{K.designed_for.get('model_file')}, the loaded model's plant is {plant.hash[:12]}",
            "synthesise one for this model (`lct-opt synth --model M --out F`), or leave out "
            "--hinf so that one is synthesised for it and cached (a tuned gain set carries the "
            "controller it was tuned with: re-tune it on this model)",
        )


def hinf_cache_file(plant: PlantParams) -> Path:
    """Where the H-inf controller synthesised for ``plant`` is cached (user cache folder)."""
    from lct_opt.io.private import private_dir

    folder = private_dir(private_dir(resources.cache_dir()) / "controllers")
    return folder / f"hinf_riccati_{plant.hash[:20]}.json"


def default_hinf(model: ModelData | None = None) -> StateSpaceController:
    """The H-inf controller for ``model``'s plant (the shipped model's by default).

    The shipped controller when it was designed for this plant; else one synthesised by the
    Riccati route with the paper's weights, cached by the plant's hash under the user cache
    (logged once when it is made).
    """
    from lct_opt.model.params import load_model

    plant = (model if model is not None else load_model()).plant
    shipped = _load(DEFAULT_HINF_FILE)
    if shipped.designed_for.get("plant_hash") == plant.hash:
        return shipped
    cached = hinf_cache_file(plant)
    if cached.is_file():
        from lct_opt.io.private import check_private_file

        check_private_file(cached)
        return _load(cached)
    from lct_opt.synth import synthesize

    log.warning(
        "the shipped H-inf controller was designed for another plant: synthesising one for "
        "this model's plant (%s, Riccati route, the paper's weights); cached at %s",
        plant.hash[:12],
        cached,
    )
    synthesize("riccati", model=model).save(cached)
    cached.chmod(0o600)  # the cache is private to this user
    return _load(cached)


def load_hinf(
    path: str | Path | None = None, model: ModelData | None = None
) -> StateSpaceController:
    """The H-inf controller: from ``path`` (checked against ``model``'s plant), else
    :func:`default_hinf` for ``model``.

    Raises
    ------
    ConfigError
        When the file is malformed or was designed for another plant.
    """
    if path is None:
        return default_hinf(model)
    p = Path(path)
    K = _load(p) if resources.kind_of(p) == "file" else load_controller(p)
    if model is not None:
        check_designed_for(K, model.plant, p)
    return K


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
    hinf : StateSpaceController or None
    """

    name: str
    gains: GainSet
    structure: LoopStructure
    hinf: StateSpaceController | None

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
    hinf: StateSpaceController | str | Path | None = None,
    sampling: Sampling | None = None,
    n_plant: int = N_PLANT,
    model: ModelData | None = None,
) -> ControllerSetup:
    """Prepare one of the four controllers of the paper's Table 2.

    Parameters
    ----------
    name : str
        One of :data:`lct_opt.controllers.catalog.CONTROLLER_NAMES`.
    gains : GainSet, optional
        The shipped defaults when omitted.
    hinf : StateSpaceController or path, optional
        The H-inf controller of ``hinf`` controllers; by default the one designed for
        ``model``'s plant (see :func:`default_hinf`). With ``model`` given, a controller (or
        file) designed for another plant is refused (:func:`check_designed_for`).
    sampling : Sampling, optional
        Controller rate and sensors; ideal (controller at the plant step) by default.
    n_plant : int
        States of the simulated plant (7: the modelled plant; more for a true plant with
        unmodelled dynamics, whose matrices go to :meth:`ControllerSetup.inputs`).
    model : ModelData, optional
        The nominal model the H-inf controller must be designed for (the shipped one when
        omitted; a given controller object is then not checked).

    Raises
    ------
    ConfigError
        A controller designed for another plant than ``model``'s, naming
        ``designed_for.plant_hash``.
    """
    gains = gains or GainSet()
    needs_hinf = Controller(name).uses_hinf if name in CONTROLLER_NAMES else False
    K = None
    if needs_hinf:
        if isinstance(hinf, StateSpaceController):
            K = hinf
            if model is not None:
                check_designed_for(K, model.plant, K.source or "<H-inf controller>")
        else:
            K = load_hinf(hinf, model)
    structure = LoopStructure.for_controller(
        name, nk=K.A.shape[0] if K is not None else 1, sampling=sampling, n_plant=n_plant
    )
    return ControllerSetup(name, gains, structure, K)
