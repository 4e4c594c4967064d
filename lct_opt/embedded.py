"""RMS against controller rate and encoder resolution for gain sets: the embedded report.

Owns the rate x resolution grid and its table. Each cell is a sampled-data simulation
(lct_opt.closed_loop.Sampling) of a gain set on its scenario; an unstable or diverging cell
is reported as such, never as a number.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lct_opt.atomic import atomic_write_json, atomic_write_text
from lct_opt.closed_loop import Sampling
from lct_opt.experiment import setup_controller, simulate
from lct_opt.gainset import load_gainset
from lct_opt.params import ModelData
from lct_opt.scenario import load_scenario
from lct_opt.simulate import SimOptions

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
    """

    gain_set: str
    scenario: str
    controller: str
    rate_hz: float
    bits: int
    diff_velocity: bool
    rms_arcsec: float
    status: str


def embedded_grid(
    gainset_paths: list[Path],
    model: ModelData,
    seeds: list[int],
    rates: tuple[float, ...] = RATES_HZ,
    bits: tuple[int, ...] = BITS,
    diff_velocity: bool = True,
) -> list[EmbeddedCell]:
    """Simulate every gain set at every rate and resolution."""
    out = []
    for path in gainset_paths:
        gs = load_gainset(path, model)
        sc = load_scenario(gs.doc["scenarios"][0])
        for rate in rates:
            for b in bits:
                diff = diff_velocity and b > 0
                smp = Sampling.at_rate(rate, sc.dt, 0, b, b, diff)
                setup = setup_controller(gs.controller, gs.gains, gs.hinf, smp)
                res = simulate(setup, sc, model, seeds, options=SimOptions(keep_traces=False))
                if any(s.diverged for s in res.scores):
                    first = next(s for s in res.scores if s.diverged)
                    rms, status = math.nan, f"unstable: {first.reason}"
                else:
                    rms, status = float(np.mean([s.rms_arcsec for s in res.scores])), "ok"
                out.append(
                    EmbeddedCell(
                        Path(path).stem, sc.name, gs.controller, rate, b, diff, rms, status
                    )
                )
    return out


def write_embedded(
    cells: list[EmbeddedCell], out: str | Path, seeds: list[int], model: ModelData
) -> list[Path]:
    """Table (Markdown, CSV, JSON) of RMS against rate and resolution."""
    out = Path(out)
    rows = [
        {**dataclasses.asdict(c), "rms_arcsec": None if math.isnan(c.rms_arcsec) else c.rms_arcsec}
        for c in cells
    ]
    bits = sorted({c.bits for c in cells}, key=lambda b: (b != 0, -b))
    md = [
        "# RMS pointing error against controller rate and encoder resolution",
        "",
        f"Mean RMS over 10-20 s, arcsec, seeds {seeds}; model {model.hash[:12]}. Encoders of "
        "the antenna and the motor share the resolution (bits per revolution); with an "
        "encoder the antenna rate is differenced from it. 'unstable' marks a loop that is "
        "unstable at that rate (the gain sets were tuned at 1 kHz).",
        "",
    ]
    for gs in dict.fromkeys(c.gain_set for c in cells):
        sub = [c for c in cells if c.gain_set == gs]
        md.append(f"## {gs} ({sub[0].controller} on {sub[0].scenario})")
        md.append("")
        md.append("| rate | " + " | ".join("ideal" if b == 0 else f"{b} bit" for b in bits) + " |")
        md.append("|---|" + "---|" * len(bits))
        for rate in dict.fromkeys(c.rate_hz for c in sub):
            cellv = []
            for b in bits:
                c = next(x for x in sub if x.rate_hz == rate and x.bits == b)
                cellv.append("unstable" if c.status != "ok" else f"{c.rms_arcsec:.3f}")
            md.append(f"| {rate:g} Hz | " + " | ".join(cellv) + " |")
        md.append("")
    keys = list(rows[0]) if rows else []
    csv = [",".join(keys)] + [",".join(str(r[k]) for k in keys) for r in rows]
    return [
        atomic_write_text(out / "rate_resolution.md", "\n".join(md) + "\n"),
        atomic_write_text(out / "rate_resolution.csv", "\n".join(csv) + "\n"),
        atomic_write_json(
            out / "rate_resolution.json", {"seeds": seeds, "model_hash": model.hash, "cells": rows}
        ),
    ]
