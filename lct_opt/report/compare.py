"""Tables, figures and claim verdicts of the four-controller comparison, written atomically.

Owns the formatting of a ComparisonResult and the paper-like figures (Figs. 5, 12-14).
Runs only the few traced simulations the figures draw; the table comes from saved numbers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lct_opt.controllers.catalog import CONTROLLER_NAMES, Controller
from lct_opt.io.atomic import atomic_write_json, atomic_write_text
from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.report.figures import plt, save_figure
from lct_opt.report.styles import CONTROLLER_COLORS
from lct_opt.studies.claims import ClaimVerdict
from lct_opt.studies.compare import ComparisonResult, ErrorTraces, StepTraces

LABELS = {c.value: c.label for c in Controller}
COLORS = CONTROLLER_COLORS
"""Colour per controller (:mod:`lct_opt.report.styles`)."""


def _cell(v: float, s: float, n: int) -> str:
    if math.isnan(v):
        return "diverged"
    return f"{v:.3f}" if n < 2 else f"{v:.3f} ± {s:.3f}"


def table_rows(cmp: ComparisonResult) -> list[dict]:
    """One row per scenario: mean and spread per controller, reductions and verdicts."""
    rows = []
    for s in cmp.scenarios:
        row: dict = {"scenario": s}
        for c in cmp.controllers:
            cell = cmp.cells[(s, c)]
            row[f"{c}_mean"] = cell.mean
            row[f"{c}_spread"] = cell.spread
            row[f"{c}_pass3"] = bool(cell.mean < REQUIREMENT_ARCSEC)
            if c != "p" and "p" in cmp.controllers:
                row[f"{c}_reduction_pct"] = cmp.reduction_vs_p(s, c)
        rows.append(row)
    return rows


def table_csv(cmp: ComparisonResult) -> str:
    rows = table_rows(cmp)
    keys = list(rows[0].keys())
    lines = [",".join(keys)]
    for r in rows:
        lines.append(
            ",".join((f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k])) for k in keys)
        )
    return "\n".join(lines) + "\n"


def table_markdown(cmp: ComparisonResult) -> str:
    n = len(cmp.seeds)
    head = ["scenario"] + [LABELS.get(c, c) for c in cmp.controllers]
    head += [f"{LABELS.get(c, c)}: change against P" for c in cmp.controllers if c != "p"]
    head += ['3" met by']
    lines = [
        f"RMS pointing error over 10-20 s, arcsec ({'mean ± std over ' if n > 1 else ''}"
        f"{n} seed{'s' if n > 1 else ''}; seeds {cmp.seeds[0]}..{cmp.seeds[-1]})",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for s in cmp.scenarios:
        cells = [s]
        for c in cmp.controllers:
            cl = cmp.cells[(s, c)]
            txt = _cell(cl.mean, cl.spread, n)
            cells.append(f"**{txt}**" if cl.mean < REQUIREMENT_ARCSEC else txt)
        for c in cmp.controllers:
            if c != "p":
                r = cmp.reduction_vs_p(s, c)
                cells.append("—" if math.isnan(r) else f"{-r:+.1f} %")
        met = [LABELS.get(c, c) for c in cmp.controllers if cmp.mean(s, c) < REQUIREMENT_ARCSEC]
        cells.append(", ".join(met) or "none")
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        "Bold: meets the 3 arcsec requirement. Change against P: (RMS / RMS of P - 1) x 100 "
        'on the mean RMS; negative is better (-90 % is the paper\'s "reduced by 90 %").'
    )
    return "\n".join(lines) + "\n"


def claims_markdown(claims: list[ClaimVerdict]) -> str:
    lines = ["# The paper's claims on this model", ""]
    for c in claims:
        lines.append(f"## {'HOLDS' if c.holds else 'DOES NOT HOLD'}: {c.claim}")
        lines.append("")
        lines.append("```")
        lines.append(c.evidence)
        lines.append("```")
        if c.why:
            lines.append("")
            lines.append(f"Why: {c.why}")
        lines.append("")
    return "\n".join(lines)


def claims_text(claims: list[ClaimVerdict]) -> str:
    out = []
    for c in claims:
        out.append(f"[{'holds' if c.holds else 'DOES NOT HOLD'}] {c.claim}")
        out.append("    " + c.evidence.replace("\n", "\n    "))
        if c.why:
            out.append(f"    why: {c.why}")
    return "\n".join(out)


def error_trace_figures(traces: ErrorTraces, out: Path) -> list[Path]:
    """Figs. 12-14: error traces of the four controllers, one figure per gust amplitude."""
    paths = []
    for amp in (2, 6, 10):
        fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
        for ax, v in zip(axes, (10, 15, 20), strict=True):
            name = f"v{v}-a{amp}"
            peak = 0.0
            for ctrl in CONTROLLER_NAMES:
                res = traces.runs[(name, ctrl)]
                sc0 = res.scores[0]
                m = res.t >= 8.0
                lab = f"{LABELS[ctrl]} ({'diverged' if sc0.diverged else f'{sc0.rms_arcsec:.2f}'})"
                ax.plot(res.t[m], res.e_arcsec[0][m], lw=0.7, color=COLORS[ctrl], label=lab)
                w = (res.t >= res.window[0]) & (res.t < res.window[1])
                if not sc0.diverged:
                    peak = max(peak, float(np.abs(res.e_arcsec[0][w]).max()))
            lim = 1.15 * max(peak, REQUIREMENT_ARCSEC)
            ax.axhspan(-REQUIREMENT_ARCSEC, REQUIREMENT_ARCSEC, color="tab:green", alpha=0.12, lw=0)
            ax.axvline(traces.window[0], color="k", lw=0.5, ls=":")
            ax.set_ylim(-lim, lim)
            ax.set_ylabel("e [arcsec]")
            ax.set_title(
                f"mean {v} m/s, gust amplitude {amp} m/s, seed {traces.seed} (RMS over "
                "10-20 s in legend)",
                fontsize=9,
            )
            ax.legend(fontsize=7, loc="upper right", ncol=2)
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("time [s]  (green band: ±3 arcsec)")
        paths.append(save_figure(fig, out / f"error_traces_a{amp}.png"))
    return paths


def step_response_figure(traces: StepTraces, out: Path) -> Path:
    """Fig. 5: step responses without and with wind, each controller with and without CSP."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for col, case in enumerate(traces.cases):
        for ctrl in CONTROLLER_NAMES:
            for with_csp in (False, True):
                res = traces.runs.get((case, ctrl, with_csp))
                if res is None:
                    continue
                ls, tag = ("-", " with CSP") if with_csp else ("--", " without CSP")
                if ctrl == "p":
                    ls, tag = "-", ""
                lab = LABELS[ctrl] + tag + (" (diverged)" if res.scores[0].diverged else "")
                axes[0, col].plot(
                    res.t, res.theta_A_deg[0], ls, lw=0.9, color=COLORS[ctrl], label=lab
                )
                axes[1, col].plot(res.t, res.e_arcsec[0] / 3600, ls, lw=0.9, color=COLORS[ctrl])
        axes[0, col].set_title("(a) no wind" if col == 0 else f"(b) {case}, seed {traces.seed}")
        axes[1, col].set_ylim(-0.3, 0.6)
        axes[1, col].set_xlabel("time [s]")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("theta_A [deg]")
    axes[1, 0].set_ylabel("error [deg]")
    axes[0, 1].legend(fontsize=7, loc="lower right")
    return save_figure(fig, out / "step_responses.png")


def write_comparison(
    cmp: ComparisonResult, claims: list[ClaimVerdict], out: str | Path
) -> list[Path]:
    """Write grid.json, table.csv, table.md and claims.md under ``out``."""
    out = Path(out)
    d = cmp.to_dict()
    d["claims"] = [
        {"claim": c.claim, "holds": c.holds, "evidence": c.evidence, "why": c.why} for c in claims
    ]
    return [
        atomic_write_json(out / "grid.json", d),
        atomic_write_text(out / "table.csv", table_csv(cmp)),
        atomic_write_text(out / "table.md", table_markdown(cmp)),
        atomic_write_text(out / "claims.md", claims_markdown(claims)),
    ]
