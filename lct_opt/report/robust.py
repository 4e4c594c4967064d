"""The robustness report: summary and per-plant tables (Markdown, CSV) and box plots.

Owns rendering :class:`lct_opt.analysis.robust_result.RobustResult`. Must not evaluate plants
or compute anything beyond formatting the results' own statistics.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lct_opt.analysis.robust_result import RobustResult
from lct_opt.io.atomic import atomic_write_text
from lct_opt.model.paper import REQUIREMENT_ARCSEC

# --------------------------------------------------------------------------- report


def _f(v: object, nd: int = 4) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "unstable"
        return f"{v:.{nd}g}"
    return str(v)


def _summary_rows(results: Sequence[RobustResult]) -> list[dict]:
    rows = []
    for r in results:
        metrics = ["stationary"] + (["simulated"] if r.simulated else [])
        for m in metrics:
            s = r.stats(m)
            rows.append(
                {
                    "label": r.label,
                    "controller": r.controller,
                    "metric": m,
                    "n_plants": s.n,
                    "linear_stable_fraction": r.linear_stable_fraction,
                    "linear_stable_fraction_7_state": r.linear_stable_fraction_7,
                    "ok_fraction": s.stable_fraction,
                    "nominal_arcsec": s.nominal,
                    "median_arcsec": s.median,
                    "p90_arcsec": s.p90,
                    "worst_arcsec": s.worst,
                    "pass_rate": s.pass_rate,
                }
            )
    return rows


def plot_robust(results: Sequence[RobustResult], path, metric: str = "simulated"):
    """Box plot of the per-plant RMS for each gain set, failed plants counted in the label."""
    from lct_opt.report.figures import plt, save_figure

    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(results) + 2), 4.8))
    data, labels = [], []
    for r in results:
        vals = np.array([s.metric(metric) for s in r.samples], dtype=float)
        fin = vals[np.isfinite(vals)]
        data.append(fin if fin.size else np.array([np.nan]))
        n_fail = int(vals.size - fin.size)
        labels.append(f"{r.label}\n({n_fail} failed)" if n_fail else r.label)
    ax.boxplot(data, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    for i, r in enumerate(results, start=1):
        nom = r.nominal.metric(metric)
        if math.isfinite(nom):
            ax.plot(
                [i],
                [nom],
                marker="D",
                color="tab:red",
                ms=5,
                label="nominal plant" if i == 1 else None,
            )
    ax.axhline(REQUIREMENT_ARCSEC, color="tab:orange", ls="--", lw=1, label='3" requirement')
    ax.set_yscale("log")
    ax.set_ylabel(f"{metric} RMS per plant [arcsec]")
    ax.grid(alpha=0.3, which="both", axis="y")
    ax.legend(fontsize=8)
    ax.set_title(f"Plant Monte Carlo ({metric}; whiskers 5-95 %)")
    return save_figure(fig, path)


def _summary_csv(rows: list[dict]) -> str:
    """The summary rows as CSV text (one row per gain set and metric)."""
    cols = list(rows[0]) if rows else []
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    wr.writeheader()
    wr.writerows(rows)
    return buf.getvalue()


def _samples_csv(results: Sequence[RobustResult]) -> str:
    """Every sampled plant of every gain set as CSV text: parameters, stability, RMS."""
    names = sorted({k for r in results for s in r.samples for k in s.values})
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(
        [
            "label",
            "controller",
            "index",
            *names,
            "stable_7",
            "stable",
            "stationary_rms_7_arcsec",
            "stationary_rms_arcsec",
            "sim_mean_rms_arcsec",
            "sim_diverged",
        ]
    )
    for r in results:
        for s in r.samples:
            wr.writerow(
                [
                    r.label,
                    r.controller,
                    s.index,
                    *[s.values.get(n, "") for n in names],
                    s.stable_7,
                    s.stable,
                    s.stationary_rms_7,
                    s.stationary_rms,
                    s.sim_mean,
                    any(s.sim_diverged),
                ]
            )
    return buf.getvalue()


def _intro(r0: RobustResult) -> list[str]:
    """The Markdown paragraph saying what was sampled and what the two metrics mean."""
    return [
        f"Spec `{r0.spec_name}` (hash {r0.spec_hash[:12]}), {len(r0.samples)} sampled "
        f"plants, scenarios {', '.join(r0.scenarios)}, wind seeds "
        f"{', '.join(map(str, r0.seeds))}; requirement {r0.requirement_arcsec:g} arcsec.",
        "",
        "The controllers keep the nominal model. *stationary*: exact stationary RMS of the "
        "linear fine-tracking loop on the true plant"
        + (" including the unmodelled 20-30 Hz mode" if r0.extra_mode else "")
        + "; *simulated*: mean window RMS of the compiled simulator (switching, saturation)"
        + (
            " on the same true plant, the unmodelled mode included (9 states)"
            if r0.extra_mode
            else ""
        )
        + ". The stationary figure scales the gust by the expected amplitude (gust_scaling "
        '"expected") and is the long-run limit; the simulated one uses the scenario\'s own '
        "scaling over its window, so the two differ even on the nominal plant. A failed "
        "plant (unstable loop, diverged run) counts as an infinite RMS.",
        "",
    ]


SUMMARY_HEADERS = (
    "gain set",
    "controller",
    "metric",
    "linear stable (true / 7-state)",
    "ok",
    "nominal",
    "median",
    "p90",
    "worst",
    "pass rate",
)
"""Column headers of the Markdown summary table."""


def _summary_markdown(rows: list[dict]) -> list[str]:
    """The summary rows as Markdown table lines."""
    lines = ["| " + " | ".join(SUMMARY_HEADERS) + " |"]
    lines.append("|" + "|".join("---" for _ in SUMMARY_HEADERS) + "|")
    for row in rows:
        cells = [
            row["label"],
            row["controller"],
            row["metric"],
            f"{row['linear_stable_fraction']:.1%} / {row['linear_stable_fraction_7_state']:.1%}",
            f"{row['ok_fraction']:.1%}",
            _f(row["nominal_arcsec"]),
            _f(row["median_arcsec"]),
            _f(row["p90_arcsec"]),
            _f(row["worst_arcsec"]),
            f"{row['pass_rate']:.1%}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def write_robust_report(results: Sequence[RobustResult], out_dir, stem: str = "robust") -> list:
    """Write ``<stem>.md``, ``<stem>_summary.csv``, ``<stem>_samples.csv`` and box plots.

    Parameters
    ----------
    results : sequence of RobustResult
    out_dir : str or Path
    stem : str
        File-name stem.

    Returns
    -------
    list of Path
        The Markdown file first, then the CSV files and the figures.
    """
    out = Path(out_dir)
    rows = _summary_rows(results)
    files = [
        atomic_write_text(out / f"{stem}_summary.csv", _summary_csv(rows)),
        atomic_write_text(out / f"{stem}_samples.csv", _samples_csv(results)),
    ]
    lines = ["# Robustness against plant uncertainty", ""]
    if results:
        lines += _intro(results[0])
    lines += _summary_markdown(rows)
    lines.append("")
    if results and results[0].simulated:
        files.append(plot_robust(results, out / f"{stem}_box_simulated.png", "simulated"))
        lines.append(f"![simulated]({stem}_box_simulated.png)")
    files.append(plot_robust(results, out / f"{stem}_box_stationary.png", "stationary"))
    lines.append(f"![stationary]({stem}_box_stationary.png)")
    files.insert(0, atomic_write_text(out / f"{stem}.md", "\n".join(lines) + "\n"))
    return files
