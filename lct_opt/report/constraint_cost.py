"""The constraint-cost table: per scenario, what the hard constraints cost in RMS and buy in
robustness (Markdown, CSV, JSON).

Owns rendering a :class:`lct_opt.studies.constraint_cost.ConstraintCostStudy`. Must not compute:
every number comes from the study.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from pathlib import Path
from typing import Any

from lct_opt.io.atomic import atomic_write_json, atomic_write_text, finite_or_none
from lct_opt.studies.constraint_cost import ConstraintCostStudy, CostRow, SetFigures


def _f(v: float, nd: int = 4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if isinstance(v, float) and math.isinf(v):
        return "diverged"
    return f"{v:.{nd}g}"


def _pct(v: float) -> str:
    return "—" if math.isnan(v) else f"{v:+.1f} %"


def _weights(s: SetFigures, K_p: float) -> str:
    w = s.cotuned.get("weights") or {}
    g = s.cotuned.get("hinf_gain_V_per_deg") or {}
    if not w:
        return "paper's"
    ws = ", ".join(f"{k.replace('_crossover', ' 0 dB')} {v:.3g}" for k, v in w.items())
    if g:
        lo, one = g.get("at_0.1_rad_s", math.nan), g.get("at_1_rad_s", math.nan)
        ws += f"; H-inf |K| {lo:.3g} / {one:.3g} V/deg at 0.1 / 1 rad/s (K_p {K_p:g})"
    return ws


def table_markdown(study: ConstraintCostStudy) -> str:
    """The table with its reading note."""
    head = (
        '| scenario | held-out RMS free ["] | constrained ["] | cost | stationary free ["] | '
        'constrained ["] | cost | modulus margin free / constrained | stable on MC free / '
        'constrained | meets 3" on MC free / constrained | active | weights (constrained) |'
    )
    lines = [
        f"Constrained against unconstrained gain sets. Held-out: simulated RMS over 10-20 s, mean "
        f"over seeds {list(study.seeds)}; stationary: exact stationary RMS. Monte Carlo: "
        f"{study.samples} plants of {study.robust_spec!r} (seed {study.robust_seed}, not the "
        f"tuning ensembles'), each scored on the set's own wind; 3\" pass rate on the "
        f"{study.metric} RMS. Cost: constrained over free; positive means the constraints cost "
        "RMS.",
        "",
        head,
        "|" + "---|" * 12,
    ]
    for r in study.rows:
        c, u = r.constrained, r.unconstrained
        lines.append(
            f"| {r.scenario} | {_f(u.heldout_rms)} | {_f(c.heldout_rms)} | {_pct(r.cost_pct)} | "
            f"{_f(u.stationary_rms)} | {_f(c.stationary_rms)} | {_pct(r.stationary_cost_pct)} | "
            f"{u.modulus_margin:.3f} / {c.modulus_margin:.3f} | {u.stable_fraction:.1%} / "
            f"{c.stable_fraction:.1%} | {u.pass_rate:.1%} / {c.pass_rate:.1%} | "
            f"{', '.join(c.active) or 'none'} | {_weights(c, study.K_p)} |"
        )
    return "\n".join(lines)


def _csv_row(r: CostRow) -> dict[str, Any]:
    out: dict[str, Any] = {
        "scenario": r.scenario,
        "cost_pct": r.cost_pct,
        "stationary_cost_pct": r.stationary_cost_pct,
    }
    for tag, s in (("free", r.unconstrained), ("constrained", r.constrained)):
        for k in (
            "heldout_rms",
            "stationary_rms",
            "modulus_margin",
            "stable_fraction",
            "pass_rate",
            "pass_rate_stationary",
            "median_rms",
        ):
            out[f"{k}_{tag}"] = getattr(s, k)
    w = r.constrained.cotuned.get("weights") or {}
    g = r.constrained.cotuned.get("hinf_gain_V_per_deg") or {}
    out["W1_crossover"] = w.get("W1_crossover", "")
    out["W3_crossover"] = w.get("W3_crossover", "")
    out["hinf_gain_1_rad_s"] = g.get("at_1_rad_s", "")
    out["active"] = " ".join(r.constrained.active)
    return out


def to_dict(study: ConstraintCostStudy) -> dict[str, Any]:
    def clean(x: Any) -> Any:
        if isinstance(x, float):
            return finite_or_none(x)
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        return x

    d = dataclasses.asdict(study)
    for row, r in zip(d["rows"], study.rows, strict=True):
        row["cost_pct"], row["stationary_cost_pct"] = r.cost_pct, r.stationary_cost_pct
    return clean(d)


def write_constraint_cost(study: ConstraintCostStudy, out: str | Path) -> list[Path]:
    """``constraint_cost.md``, ``.csv`` and ``.json`` in ``out``."""
    out = Path(out)
    rows = [_csv_row(r) for r in study.rows]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else ["scenario"], lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return [
        atomic_write_text(out / "constraint_cost.md", table_markdown(study) + "\n"),
        atomic_write_text(out / "constraint_cost.csv", buf.getvalue()),
        atomic_write_json(out / "constraint_cost.json", to_dict(study)),
    ]
