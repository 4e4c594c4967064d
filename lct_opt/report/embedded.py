"""The embedded report: RMS against rate and encoder resolution as tables; rendering only."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from lct_opt.io.atomic import atomic_write_json, atomic_write_text
from lct_opt.model.params import ModelData
from lct_opt.studies.embedded import EmbeddedCell


def write_embedded(cells: list[EmbeddedCell], out: str | Path, model: ModelData) -> list[Path]:
    """Table (Markdown, CSV, JSON) of RMS against rate and resolution."""
    out = Path(out)
    seeds = sorted({s for c in cells for s in c.seeds})
    rows = [
        {**dataclasses.asdict(c), "rms_arcsec": None if math.isnan(c.rms_arcsec) else c.rms_arcsec}
        for c in cells
    ]
    bits = sorted({c.bits for c in cells}, key=lambda b: (b != 0, -b))
    md = [
        "# RMS pointing error against controller rate and encoder resolution",
        "",
        f"Mean RMS over 10-20 s, arcsec, over held-out seeds {seeds} of each gain set; model "
        f"{model.hash[:12]}. Encoders of "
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
