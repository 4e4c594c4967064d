"""Where gains come from: a gain-set file (JSON or TOML) or the defaults, resolved once.

Owns the resolution of gain sources for every command. Must not simulate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from lct_opt.controllers.catalog import CONTROLLER_NAMES

# ------------------------------------------------------------------------- gain sources


@dataclass(frozen=True)
class GainSource:
    """One controller with its gains, ready to analyse.

    Attributes
    ----------
    label : str
        ``<file stem>:<controller>`` (or ``default:<controller>``).
    setup : lct_opt.loop.setup.ControllerSetup
    """

    label: str
    setup: object


def load_gain_sources(
    model,
    gains: str | Path | None = None,
    controllers: Sequence[str] | None = None,
    hinf: str | Path | None = None,
    force: bool = False,
) -> list[GainSource]:
    """Controllers to analyse from a gain-set file.

    Parameters
    ----------
    model : lct_opt.model.params.ModelData
    gains : path, optional
        A TOML gain set (``tuning/default_gains.toml`` when omitted) or a JSON gain set
        written by ``lct-opt tune`` (which names its controller and carries its H-inf).
    controllers : sequence of str, optional
        For a TOML gain set: which controllers (all four by default). For a JSON gain set:
        overrides its controller.
    hinf : path, optional
        Saved H-inf controller for ``hinf`` controllers of a TOML gain set.
    force : bool
        Load a JSON gain set tuned on another model.

    Returns
    -------
    list of GainSource
    """
    from lct_opt.controllers.gains import load_gains
    from lct_opt.loop.setup import setup_controller
    from lct_opt.tuning.gainfile import load_gainset

    if gains is not None and str(gains).endswith(".json"):
        gs = load_gainset(gains, model, force=force)
        names = list(controllers) if controllers else [gs.controller]
        stem = Path(gains).stem
        return [
            GainSource(f"{stem}:{n}", setup_controller(n, gs.gains, gs.hinf or hinf)) for n in names
        ]
    g = load_gains(gains)
    stem = "default" if gains is None else Path(gains).stem
    names = list(controllers) if controllers else list(CONTROLLER_NAMES)
    return [GainSource(f"{stem}:{n}", setup_controller(n, g, hinf)) for n in names]
