"""Tables of the error variance by frequency band (Markdown and CSV), without and with the
aerodynamic admittance.

Owns formatting :class:`lct_opt.analysis.bands.ErrorBands` rows and writing them. Must not
compute: every number comes from the rows.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

from lct_opt.analysis.bands import ErrorBands


def _share(x: float) -> str:
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "unstable"
    return f"{100.0 * x:.3g} %"


def _num(x: float, nd: int = 4) -> str:
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "unstable"
    return f"{x:.{nd}g}"


def bands_csv(rows: Sequence[ErrorBands]) -> str:
    """One CSV row per (controller, admittance): the shares and variances of every band."""
    if not rows:
        return ""
    buf = io.StringIO()
    labels = [b.label.replace(" ", "") for b in rows[0].bands]
    head = ["label", "controller", "scenario", "admittance", "stable", "std_arcsec"]
    head += ["bias_arcsec", "rms_arcsec", "variance_arcsec2", "closure"]
    head += [f"share_{lb}" for lb in labels] + [f"variance_arcsec2_{lb}" for lb in labels]
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(head)
    for r in rows:
        wr.writerow(
            [r.label, r.controller, r.scenario, r.admittance, r.stable, repr(r.std_arcsec)]
            + [repr(r.bias_arcsec), repr(r.rms_arcsec), repr(r.variance_arcsec2)]
            + [repr(r.closure)]
            + [repr(b.share) for b in r.bands]
            + [repr(b.variance_arcsec2) for b in r.bands]
        )
    return buf.getvalue()


def bands_markdown(rows: Sequence[ErrorBands]) -> str:
    """The share of the fluctuation variance per band, one row per (controller, admittance)."""
    if not rows:
        return ""
    head = ["controller", "admittance", 'std ["]', 'RMS ["]']
    head += [b.label for b in rows[0].bands] + ["sum - 1"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r in rows:
        cells = [r.label, r.admittance, _num(r.std_arcsec), _num(r.rms_arcsec)]
        cells += [_share(b.share) for b in r.bands] + [_num(r.closure, 2)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def bands_intro(rows: Sequence[ErrorBands], dt: float) -> str:
    """What the table shows and how it was computed."""
    scen = ", ".join(sorted({r.scenario for r in rows}))
    return (
        f"# Where the pointing error lives: variance by frequency band ({scen})\n\n"
        "Share of the stationary fluctuation variance of the pointing error in each band, "
        "from the error spectrum of the discrete fine-tracking loop under the sampled wind "
        f"(torque linearised about the mean wind, dt = {dt:g} s), integrated on the unit "
        "circle (lct_opt.analysis.bands). *admittance none*: the whole free-stream gust acts "
        "on the dish; *davenport*: the model's square-plate admittance filters it first. The "
        "controllers and gains are the same in both. *std*: sqrt of the fluctuation variance "
        "(the Lyapunov solve of lct_opt.analysis.stationary); *RMS* adds the bias, which sits "
        "at 0 Hz and in no band. *sum - 1*: the bands' sum against the Lyapunov variance.\n\n"
    )


def write_bands_report(rows: Sequence[ErrorBands], out_dir: str | Path, dt: float) -> list[Path]:
    """``bands.md``, ``bands.csv`` and ``bands.json`` under ``out_dir``."""
    from lct_opt.io.atomic import atomic_write_json, atomic_write_text

    out = Path(out_dir)
    return [
        atomic_write_text(out / "bands.md", bands_intro(rows, dt) + bands_markdown(rows)),
        atomic_write_text(out / "bands.csv", bands_csv(rows)),
        atomic_write_json(out / "bands.json", [r.as_dict() for r in rows]),
    ]
