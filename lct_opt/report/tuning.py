"""The tuning summary: held-out RMS of each tuned gain set against its start, as Markdown and CSV.

Owns the rendering of a :class:`~lct_opt.tuning.run.TuneSummary`. Must not compute: every
number comes from the summary.
"""

from __future__ import annotations

from pathlib import Path

from lct_opt.io.atomic import atomic_write_text
from lct_opt.tuning.run import TuneRow, TuneSummary

CSV_COLUMNS = (
    "gain_set",
    "scenario",
    "default_heldout",
    "tuned_heldout",
    "change_pct",
    "meets_3",
    "train_objective",
)
"""Columns of ``summary.csv``; RMS in arcsec, change in % (negative is better)."""


def summary_markdown(s: TuneSummary) -> str:
    """The summary table; change is tuned against the starting set, negative is better."""
    spec = s.spec
    md = [
        f"Held-out RMS over 10-20 s, arcsec, mean over seeds {list(spec.heldout_seeds)} "
        f"(training seeds {list(spec.train_seeds)}); controller {spec.controller}; "
        f"spec {spec.path.name if spec.path else ''}. Change: tuned against default, "
        "negative is better.",
        "",
        '| gain set | scenario | default (held-out) | tuned (held-out) | change | 3" |',
        "|---|---|---|---|---|---|",
    ]
    for r in s.rows:
        md.append(
            f"| {r.gain_set} | {r.scenario} | {r.default_heldout:.3f} | {r.tuned_heldout:.3f} "
            f"| {r.change_pct:+.1f} % | {'meets' if r.meets else 'misses'} |"
        )
    return "\n".join(md)


def _csv_row(r: TuneRow) -> str:
    vals = [
        r.gain_set,
        r.scenario,
        r.default_heldout,
        r.tuned_heldout,
        r.change_pct,
        r.meets,
        r.train_objective,
    ]
    return ",".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in vals)


def write_summary(s: TuneSummary, out: str | Path) -> list[Path]:
    """Write ``summary.md`` and ``summary.csv`` (``summary_robust.*`` for a robust job)."""
    stem = "summary_robust" if s.robust else "summary"
    out = Path(out)
    csv = [",".join(CSV_COLUMNS), *(_csv_row(r) for r in s.rows)]
    return [
        atomic_write_text(out / f"{stem}.md", summary_markdown(s) + "\n"),
        atomic_write_text(out / f"{stem}.csv", "\n".join(csv) + "\n"),
    ]
