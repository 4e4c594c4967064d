"""The band study: the four controllers' error by frequency band, without and with the
aerodynamic admittance, on disk.

Owns which controllers and gain sets make up ``lct-opt analyze bands`` (and the ``bands/``
part of ``lct-opt analyze report``). The numbers are lct_opt.analysis.bands; the tables
are written by lct_opt.report.bands. Must not render.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lct_opt.analysis.bands import BAND_EDGES_HZ, ErrorBands, admittance_bands
from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.model.scenario import Scenario
from lct_opt.tuning.sources import GainSource, load_gain_ref, load_gain_sources

DOB_CONTROLLERS = ("p+lqrdob", "hinf+lqrdob")
"""The controllers a TOML gain set is given for (P and H-inf keep the default gains)."""


def band_sources(
    model,
    gains: Sequence[str | Path] = (),
    hinf: str | Path | None = None,
    force: bool = False,
) -> list[GainSource]:
    """The rows of the band table: the four controllers, in the paper's order.

    P and H-inf run with the default gains. Each gain set replaces the default row of the
    controller(s) it is for: a tuned JSON set its own controller, a TOML set the two LQR-DOB
    controllers; a second set for the same controller adds a row after the first.

    Parameters
    ----------
    model : lct_opt.model.params.ModelData
    gains : sequence of path
        Tuned JSON sets or TOML gain sets (or shipped names).
    hinf : path, optional
        H-inf controller file (default: the one designed for the model).
    force : bool
        Accept tuned sets made for another model.
    """
    rows: dict[str, list[GainSource]] = {
        s.setup.name: [s] for s in load_gain_sources(model, None, None, hinf)
    }
    replaced: set[str] = set()
    for g in gains:
        lg = load_gain_ref(g, model, force)
        targets = [lg.file.controller] if lg.file is not None else list(DOB_CONTROLLERS)
        for name in targets:
            src = GainSource(f"{lg.label}:{name}", lg.setup(name, hinf, model=model))
            if name in replaced:
                rows[name].append(src)
            else:
                rows[name] = [src]
                replaced.add(name)
    return [s for name in CONTROLLER_NAMES for s in rows[name]]


def band_study(
    model,
    scenario: Scenario,
    gains: Sequence[str | Path] = (),
    hinf: str | Path | None = None,
    force: bool = False,
    edges_hz: Sequence[float] = BAND_EDGES_HZ,
) -> list[ErrorBands]:
    """Every row of :func:`band_sources`, without and then with the model's admittance."""
    sources = band_sources(model, gains, hinf, force)
    return admittance_bands([(s.label, s.setup) for s in sources], model, scenario, edges_hz)
