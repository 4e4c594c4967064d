"""RMS against controller rate and encoder resolution for gain sets: the embedded report.

Owns the rate x resolution grid and its table. Each cell is a sampled-data simulation
(lct_opt.loop.structure.Sampling) of a gain set on its scenario; an unstable or diverging cell
is reported as such, never as a number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.simulator import SimOptions
from lct_opt.loop.structure import Sampling
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import load_scenario
from lct_opt.tuning.gainfile import load_gainset

RATES_HZ = (1000.0, 500.0, 250.0, 200.0)
"""Controller rates, Hz (divisors of the 1 kHz plant step)."""
BITS = (0, 24, 22, 20, 18)
"""Encoder resolutions, bits per revolution, antenna and motor alike (0: ideal)."""


@dataclass(frozen=True)
class EmbeddedCell:
    """One gain set at one rate and resolution.

    Attributes
    ----------
    gain_set, scenario, controller : str
    rate_hz : float
    bits : int
        Encoder bits per revolution (0: ideal).
    diff_velocity : bool
    rms_arcsec : float
        Mean RMS over the seeds, arcsec (NaN when unstable or diverged).
    status : str
        ``"ok"`` or why not.
    seeds : tuple of int
        The wind seeds: held-out seeds of the gain set, never its training seeds.
    """

    gain_set: str
    scenario: str
    controller: str
    rate_hz: float
    bits: int
    diff_velocity: bool
    rms_arcsec: float
    status: str
    seeds: tuple[int, ...] = ()


def embedded_grid(
    gainset_paths: list[Path],
    model: ModelData,
    n_seeds: int,
    rates: tuple[float, ...] = RATES_HZ,
    bits: tuple[int, ...] = BITS,
    diff_velocity: bool = True,
) -> list[EmbeddedCell]:
    """Simulate every gain set at every rate and resolution, on its first ``n_seeds``
    held-out seeds."""
    out = []
    for path in gainset_paths:
        gs = load_gainset(path, model)
        sc = load_scenario(gs.scenarios[0])
        seeds = list(gs.heldout_seeds[:n_seeds])
        for rate in rates:
            for b in bits:
                diff = diff_velocity and b > 0
                smp = Sampling.at_rate(rate, sc.dt, 0, b, b, diff)
                setup = setup_controller(gs.controller, gs.gains, gs.hinf, smp, model=model)
                res = simulate(setup, sc, model, seeds, options=SimOptions(keep_traces=False))
                if any(s.diverged for s in res.scores):
                    first = next(s for s in res.scores if s.diverged)
                    rms, status = math.nan, f"unstable: {first.reason}"
                else:
                    rms, status = float(np.mean([s.rms_arcsec for s in res.scores])), "ok"
                out.append(
                    EmbeddedCell(
                        Path(path).stem,
                        sc.name,
                        gs.controller,
                        rate,
                        b,
                        diff,
                        rms,
                        status,
                        tuple(seeds),
                    )
                )
    return out
