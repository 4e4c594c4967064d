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
    windows = sorted({tuple(r.window) for r in s.rows})
    over = (
        f"over {windows[0][0]:g}-{windows[0][1]:g} s"
        if len(windows) == 1
        else "over each scenario's scoring window"
    )
    md = [
        f"Held-out RMS {over}, arcsec, mean over seeds {list(spec.heldout_seeds)} "
        f"(training seeds {list(spec.train_seeds)}); controller {spec.controller}; "
        f"spec {spec.path.name if spec.path else '(given in memory)'}. Change: tuned against "
        "the starting gain set, negative is better. " + _verdict(s),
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


def _verdict(s: TuneSummary) -> str:
    """One sentence counted on the table's own rows: how many meet 3 arcsec and how many
    improved on the starting set."""
    n = len(s.rows)
    if n == 0:
        return "No rows."
    meets = sum(r.meets for r in s.rows)
    better = sum(r.tuned_heldout < r.default_heldout for r in s.rows)
    return (
        f'Tuned: meets 3" in {meets} of {n} row{"s" if n != 1 else ""}; lower held-out RMS '
        f"than the starting set in {better} of {n}."
    )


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
