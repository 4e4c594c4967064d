"""The sweep report's tables: tolerance, paper points, gain sets, provenance, CSV rows.

Owns the rows. Every number comes from the saved results; must not simulate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.report.sweep.grids import (
    LEVELS_ARCSEC,
    _grids,
    _name,
    _nearest_index,
    _reduction,
    _reference,
    envelope,
)
from lct_opt.studies.sweep.keys import PAPER_POINTS
from lct_opt.studies.sweep.results import GainSetRecord, SweepDocument, SweepStats

GAIN_KEYS = ("K_p", "L2", "lam", "Q", "R", "k_b", "k_f", "delta_h", "hysteresis")
"""The gain-set parameters the report lists, in this order."""

# --------------------------------------------------------------------------- tables


def _rms_text(mean: float, std: float, diverged: bool, n_seeds: int) -> str:
    if diverged:
        return "diverged"
    if not math.isfinite(mean):
        return "—"
    return f"{mean:.2f}" if n_seeds < 2 else f"{mean:.2f} ± {std:.2f}"


def tolerance_rows(doc: SweepDocument) -> list[dict]:
    """Largest wind meeting each level: per gust amplitude and per mean speed."""
    V, A, grids = _grids(doc)
    rows = []
    for g in grids:
        for level in LEVELS_ARCSEC:
            ok = g.meets(level)
            for given, at, largest, env in (
                ("gust_amplitude", A, "mean_speed", envelope(ok, V)),
                ("mean_speed", V, "gust_amplitude", envelope(ok.T, A)),
            ):
                rows += [
                    {
                        "label": g.display,
                        "level_arcsec": level,
                        "given": given,
                        "at_mps": float(at[i]),
                        "largest": largest,
                        "value_mps": v,
                        "beyond_grid": edge,
                    }
                    for i, (v, edge) in enumerate(env)
                ]
    return rows


@dataclass(frozen=True)
class PaperCell:
    """One controller at one paper case: RMS text (arcsec), pass, divergence, reduction (%)."""

    text: str
    meets: bool
    diverged: bool
    reduction: float | None


@dataclass(frozen=True)
class PaperPointRow:
    """One of the paper's cases: its name, the nearest grid point (m/s) and a cell per
    controller (by display name)."""

    case: str
    grid_point: tuple[float, float]
    cells: dict[str, PaperCell]


def paper_point_rows(doc: SweepDocument) -> list[PaperPointRow]:
    """RMS at the grid points nearest the paper's nine cases, per controller."""
    V, A, grids = _grids(doc)
    ref = _reference(grids)
    n_seeds = len(doc.axes.seeds)
    rows = []
    for v, a in PAPER_POINTS:
        j, i = _nearest_index(V, v), _nearest_index(A, a)
        cells = {}
        for g in grids:
            red = None
            if ref is not None and g is not ref:
                r = _reduction(g, ref)[i, j]
                red = float(r) if math.isfinite(r) else None
            cells[g.display] = PaperCell(
                _rms_text(g.mean[i, j], g.std[i, j], bool(g.diverged[i, j]), n_seeds),
                bool(g.meets(REQUIREMENT_ARCSEC)[i, j]),
                bool(g.diverged[i, j]),
                red,
            )
        rows.append(PaperPointRow(f"v{v:g}-a{a:g}", (float(V[j]), float(A[i])), cells))
    return rows


def _used_by(tag: str) -> str:
    """``"hinf+lqrdob (grid)"`` -> ``"H-inf+LQR-DOB (grid)"``."""
    label, _, kind = tag.rpartition(" (")
    return f"{_name(label)} ({kind}" if label else tag


@dataclass(frozen=True)
class GainColumn:
    """One gain set as a column of the gain table (texts, and values in their units)."""

    used_by: str
    source: str
    file: str
    file_sha256: str
    content_hash: str
    params: dict[str, object]
    units: dict[str, str]
    hinf: str


def _gain_column(h: str, gs: GainSetRecord) -> GainColumn:
    params: dict[str, object] = {}
    for k in GAIN_KEYS:
        v = gs.params[k].value
        params[k] = gs.K_p_model if k == "K_p" and v is None else v
    hinf = gs.hinf
    return GainColumn(
        used_by=", ".join(_used_by(u) for u in gs.used_by),
        source=gs.source + (f" → {gs.scenario}" if gs.scenario else ""),
        file=gs.file,
        file_sha256=gs.file_sha256[:12],
        content_hash=h[:12],
        params=params,
        units={k: gs.params[k].unit for k in GAIN_KEYS},
        hinf="—" if hinf is None else f"order {hinf.order}, {hinf.sha256[:12]} ({hinf.source})",
    )


def _gain_rows(doc: SweepDocument) -> list[GainColumn]:
    return [_gain_column(h, gs) for h, gs in doc.gain_sets.items()]


def _num(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int | float):
        return f"{v:.4g}"
    return str(v)


def _provenance_rows(
    doc: SweepDocument, run: SweepStats | None, results_sha: str
) -> list[tuple[str, str]]:
    p = doc.provenance
    b = p.base_scenario
    rows = [
        ("results file", f"results.json, sha256 {results_sha}"),
        ("spec", f"{doc.spec.file} (sha256 {p.spec_hash})"),
        (
            "model",
            f"{p.model_file} (model hash {p.model_hash})"
            + (f", calibration {p.calibration_file}" if p.calibration_file else ""),
        ),
        ("package", f"lct-opt {p.package_version}"),
        ("numerics source hash", f"{p.numerics_hash} over {', '.join(p.numerics_files)}"),
        ("libraries", ", ".join(f"{k} {v}" for k, v in p.libraries.items())),
        (
            "base scenario",
            f"{b.name} (hash {b.hash[:16]}): dt {b.dt_s * 1e3:g} ms, horizon "
            f"{b.horizon_s:g} s, window {b.window_s[0]:g}–{b.window_s[1]:g} s, step "
            f"{b.step_deg:g} deg, gust scaling {b.gust_scaling}",
        ),
        ("seeds", f"{list(p.seeds)} on the grid; {p.seeding} with gust_seed {b.gust_seed}"),
        (
            "divergence",
            f"|e| > {p.sim_options.divergence_bound_deg:g} deg, a non-finite "
            "state, or a linearly unstable tracking loop (spectral radius >= 1)",
        ),
        ("cells", f"{len(doc.cells)} (cache schema {p.cache_schema})"),
    ]
    if run is not None:
        # what the last run computed, cached and took varies from run to run: run.json has
        # it, so that re-running the sweep leaves the report byte-identical
        rows.append(
            (
                "last run",
                "run.json beside this report (cells computed and cached, "
                "runs, wall time, executor)",
            )
        )
    return rows


def _cells_csv_rows(doc: SweepDocument) -> list[dict]:
    return [
        {
            "kind": c.kind,
            "label": c.label,
            "controller": c.controller,
            "mean_speed_mps": c.mean_speed,
            "gust_amplitude_mps": c.gust_amplitude,
            "param": c.param,
            "value": c.value,
            "n_seeds": len(c.seeds),
            "mean_rms_arcsec": c.mean_rms_arcsec,
            "std_rms_arcsec": c.std_rms_arcsec,
            "n_diverged": c.n_diverged,
            "diverged": c.n_diverged > 0,
            "reason": c.reason,
            "spectral_radius": c.spectral_radius,
            "gain_set": c.gain_set[:12],
            "key": c.key,
        }
        for c in doc.cells
    ]


def _reduction_csv_rows(doc: SweepDocument) -> list[dict]:
    V, A, grids = _grids(doc)
    ref = _reference(grids)
    rows: list[dict] = []
    if ref is None:
        return rows
    for g in grids:
        if g is ref:
            continue
        R = _reduction(g, ref)
        for i, a in enumerate(A):
            for j, v in enumerate(V):
                rows.append(
                    {
                        "label": g.display,
                        "mean_speed_mps": float(v),
                        "gust_amplitude_mps": float(a),
                        "reduction_pct": float(R[i, j]) if math.isfinite(R[i, j]) else None,
                        "diverged": bool(g.diverged[i, j] or ref.diverged[i, j]),
                    }
                )
    return rows
