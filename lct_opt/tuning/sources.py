"""Where gains come from, answered once: the shipped defaults, a TOML gain set or a tuned JSON set.

Owns the resolution of a gain reference (``None``, a shipped name, a ``.toml`` or a ``.json``
file, a folder of tuned sets) into typed gains for every command and study. Must not
simulate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.controllers.feedback import StateSpaceController
from lct_opt.controllers.gains import GainSet, load_gains
from lct_opt.io import resources
from lct_opt.io.errors import ConfigError
from lct_opt.loop.setup import ControllerSetup, setup_controller
from lct_opt.loop.structure import Sampling
from lct_opt.model.params import ModelData
from lct_opt.tuning.gainfile import GainSetFile
from lct_opt.tuning.gainfile import load_gainset as load_tuned_set


@dataclass(frozen=True)
class LoadedGains:
    """Gains from one source.

    Attributes
    ----------
    gains : GainSet
    label : str
        ``default``, or the file's stem.
    path : Path or None
        The file (None for the shipped defaults).
    file : GainSetFile or None
        The tuned gain set, when the source is one; it names its controller, H-inf
        controller, sampling, scenarios and seeds.
    """

    gains: GainSet
    label: str
    path: Path | None = None
    file: GainSetFile | None = None

    @property
    def controller(self) -> str | None:
        """The controller a tuned set was tuned for (None for a TOML gain set)."""
        return None if self.file is None else self.file.controller

    @property
    def hinf(self) -> StateSpaceController | None:
        """The H-inf controller a tuned set carries."""
        return None if self.file is None else self.file.feedback

    @property
    def sampling(self) -> Sampling | None:
        """The sampling a tuned set was tuned with."""
        return None if self.file is None else self.file.sampling

    @property
    def scenarios(self) -> tuple[str, ...]:
        """The scenarios a tuned set was tuned on (empty for a TOML gain set)."""
        return () if self.file is None else self.file.scenarios

    def setup(
        self,
        controller: str | None = None,
        hinf: StateSpaceController | str | Path | None = None,
        sampling: Sampling | None = None,
        model: ModelData | None = None,
    ) -> ControllerSetup:
        """The controller ready to simulate: the set's own controller, H-inf and sampling
        unless given."""
        name = controller or self.controller or "p"
        return setup_controller(
            name, self.gains, self.hinf or hinf, sampling or self.sampling, model=model
        )


def load_gain_ref(ref: str | Path | None, model: ModelData, force: bool = False) -> LoadedGains:
    """Resolve one gain reference.

    Parameters
    ----------
    ref : str or Path or None
        None for the shipped defaults; a shipped name; a ``.toml`` gain set; a ``.json``
        gain set written by ``lct-opt tune`` (checked against ``model``).
    model : ModelData
    force : bool
        Accept a JSON set tuned on another model.

    Raises
    ------
    ConfigError
        For a folder, a missing file or another suffix, naming the fix.
    """
    if ref is None:
        return LoadedGains(load_gains(), "default")
    p = Path(ref)
    if resources.kind_of(p) == "dir":
        raise ConfigError(
            p, "<file>", "is a folder, not a gain set", "give one .json or .toml file in it"
        )
    if p.suffix == ".json":
        gs = load_tuned_set(p, model, force=force)
        return LoadedGains(gs.gains, p.stem, p, gs)
    if p.suffix in (".toml", "") or resources.is_name(ref):
        path = resources.resolve(ref, "tuning", "gain set")
        return LoadedGains(load_gains(path), "default" if ref is None else p.stem, path)
    raise ConfigError(
        p, "<file>", f"unknown gain-set kind {p.suffix!r}", "give a .json (tuned) or .toml file"
    )


def tuned_sets(dirs: Sequence[str | Path], model: ModelData) -> dict[tuple[str, str], LoadedGains]:
    """The single-scenario tuned sets in ``dirs``, by (scenario, controller).

    Sets that span several scenarios (the robust set) are left out.
    """
    out: dict[tuple[str, str], LoadedGains] = {}
    for d in dirs:
        folder = Path(d)
        if not folder.is_dir():
            raise ConfigError(folder, "<folder>", "no such folder", "give a folder of tuned sets")
        for f in sorted(folder.glob("*.json")):
            if f.name.startswith("run"):
                continue  # run files sit beside the gain sets
            lg = load_gain_ref(f, model)
            if len(lg.scenarios) == 1:
                out[(lg.scenarios[0], lg.controller or "")] = lg
    return out


@dataclass(frozen=True)
class GainSource:
    """One controller with its gains, ready to analyse.

    Attributes
    ----------
    label : str
        ``<file stem>:<controller>`` (or ``default:<controller>``).
    setup : ControllerSetup
    """

    label: str
    setup: ControllerSetup


def load_gain_sources(
    model: ModelData,
    gains: str | Path | None = None,
    controllers: Sequence[str] | None = None,
    hinf: str | Path | None = None,
    force: bool = False,
) -> list[GainSource]:
    """Controllers to analyse from one gain reference.

    Parameters
    ----------
    model : ModelData
    gains : path, optional
        As for :func:`load_gain_ref`.
    controllers : sequence of str, optional
        For a TOML gain set: which controllers (all four by default). For a tuned set:
        overrides its controller.
    hinf : path, optional
        Saved H-inf controller for ``hinf`` controllers of a TOML gain set.
    force : bool
        Load a JSON gain set tuned on another model.
    """
    lg = load_gain_ref(gains, model, force)
    if lg.file is not None:
        names = list(controllers) if controllers else [lg.file.controller]
    else:
        names = list(controllers) if controllers else list(CONTROLLER_NAMES)
    return [GainSource(f"{lg.label}:{n}", lg.setup(n, hinf, model=model)) for n in names]


def load_gainset(
    ref: str | Path | None = None, model: ModelData | None = None, force: bool = False
) -> LoadedGains:
    """A gain set from any source: a tuned JSON set, a TOML set, a shipped name, or the
    shipped defaults (``None``); the public face of :func:`load_gain_ref`.

    Parameters
    ----------
    ref : str or Path, optional
    model : ModelData, optional
        The model a tuned set must belong to (the shipped one when omitted).
    force : bool
        Accept a tuned set made for another model.
    """
    from lct_opt.model.params import load_model

    return load_gain_ref(ref, load_model() if model is None else model, force)
