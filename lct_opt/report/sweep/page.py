"""The sweep report page: one function per section, from a saved ``results.json``.

Owns assembling the self-contained HTML page and its Markdown twin, written atomically.
Must not simulate or resolve anything.
"""

from __future__ import annotations

import hashlib
import html
import json
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from lct_opt.io.atomic import atomic_write_text
from lct_opt.report.html import (
    Fragment,
    bullets,
    code_list,
    definitions,
    figure,
    heading,
    html_document,
    join,
    markdown_document,
    note,
    plain,
    raw,
    table,
    table_html,
    table_md,
    write_csv,
)
from lct_opt.report.sweep.figures import (
    _param_cells,
    fig_heatmaps,
    fig_param_sweep,
    fig_reduction,
    fig_tolerance,
)
from lct_opt.report.sweep.grids import (
    LEVELS_ARCSEC,
    PAPER_CLAIM_REDUCTION_PCT,
    _fmt_env,
    _Grid,
    _grids,
    _name,
    _pct,
    _plural,
    _reference,
    _span,
    envelope,
)
from lct_opt.report.sweep.headline import ControllerSummary, headline
from lct_opt.report.sweep.tables import (
    GAIN_KEYS,
    _cells_csv_rows,
    _gain_rows,
    _num,
    _provenance_rows,
    _reduction_csv_rows,
    _rms_text,
    paper_point_rows,
    tolerance_rows,
)
from lct_opt.studies.sweep.results import SweepDocument, SweepStats


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    html : Path
        The self-contained page.
    markdown : Path
    csv : tuple of Path
    figures : tuple of Path
        The PNG files (also embedded in the page).
    headline : tuple of str
        The headline sentences (plain text).
    """

    html: Path
    markdown: Path
    csv: tuple[Path, ...]
    figures: tuple[Path, ...]
    headline: tuple[str, ...]


def write_report(out_dir: str | Path, pareto: str | Path | None = None) -> ReportFiles:
    """Render the report of a finished sweep from its saved results; computes nothing new.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder (holding ``results.json``; ``run.json`` is optional).
    pareto : str or Path, optional
        The Pareto fronts of ``lct-opt tune --pareto`` (its ``pareto.json``, or the folder
        holding it) to show in a section of their own; a ``pareto.json`` in ``out_dir`` is
        shown without it.

    Returns
    -------
    ReportFiles
        ``report.html`` (self-contained), ``report.md``, CSV tables and PNG figures, all in
        ``out_dir``.

    Raises
    ------
    ConfigError
        No ``results.json`` in ``out_dir``, or one of another schema or malformed.
    """
    s = _read_sweep(Path(out_dir))
    csvs = _write_csvs(s)
    body = _page_head(s)
    number = 1
    for section in (_rms_section, _tolerance_section, _reduction_section, _param_section):
        piece = section(s, number)
        if piece:
            body, number = body + piece, number + 1
    front = _pareto_front(s.out, pareto)
    if front is not None:
        from lct_opt.report.sweep.pareto import pareto_section

        body, number = body + pareto_section(front, s.out, number), number + 1
    body += _gain_section(s, number)
    files = [p.name for p in body.figures] + [p.name for p in csvs]
    body += _provenance_section(s, number + 1, files)
    page = atomic_write_text(s.out / "report.html", html_document(s.title, body.html))
    md = atomic_write_text(s.out / "report.md", markdown_document(body.markdown))
    return ReportFiles(page, md, tuple(csvs), body.figures, tuple(s.sentences))


# ------------------------------------------------------------------------ the inputs


@dataclass(frozen=True)
class _Sweep:
    """What every section reads: the document, its grids and headline, the last run."""

    out: Path
    doc: SweepDocument
    results_sha: str
    run: SweepStats | None
    V: np.ndarray
    A: np.ndarray
    grids: list[_Grid]
    sentences: list[str]
    summary: list[ControllerSummary]

    @property
    def n_seeds(self) -> int:
        return len(self.doc.axes.seeds)

    @property
    def title(self) -> str:
        return f"Wind sweep “{self.doc.name}”: pointing error of the LCT azimuth loop"


def _read_sweep(out: Path) -> _Sweep:
    doc = SweepDocument.load(out)
    results_sha = hashlib.sha256((out / "results.json").read_bytes()).hexdigest()
    V, A, grids = _grids(doc)
    sentences, summary = headline(doc)
    return _Sweep(out, doc, results_sha, _last_run(out), V, A, grids, sentences, summary)


def _pareto_front(out: Path, pareto: str | Path | None):
    """The Pareto fronts to show: the given ones, else a ``pareto.json`` beside the results."""
    from lct_opt.tuning.pareto import PARETO_FILE, load_front

    if pareto is not None:
        return load_front(pareto)
    return load_front(out) if (out / PARETO_FILE).is_file() else None


def _last_run(out: Path) -> SweepStats | None:
    """The statistics of the run that wrote the results (``run.json``), if it is there."""
    p = out / "run.json"
    if not p.exists():
        return None
    stats = json.loads(p.read_text(encoding="utf-8"))["stats"]
    return SweepStats(**{f.name: stats[f.name] for f in fields(SweepStats) if f.name in stats})


def _write_csvs(s: _Sweep) -> list[Path]:
    csvs = [
        write_csv(s.out / "cells.csv", _cells_csv_rows(s.doc)),
        write_csv(s.out / "tolerance.csv", tolerance_rows(s.doc)),
    ]
    red_rows = _reduction_csv_rows(s.doc)
    if red_rows:
        csvs.append(write_csv(s.out / "reduction_vs_p.csv", red_rows))
    return csvs


# -------------------------------------------------------------------------- sections


def _page_head(s: _Sweep) -> Fragment:
    """Title, what the numbers are, the headline sentences and the summary table."""
    b = s.doc.provenance.base_scenario
    V, A = s.V, s.A
    sub = (
        f"RMS of r − θ_A over {b.window_s[0]:g}–{b.window_s[1]:g} s in arcsec, mean over "
        f"{_plural(s.n_seeds, 'seed')}; {_plural(len(V), 'mean speed')} ({_span(V)} m/s) × "
        f"{_plural(len(A), 'gust amplitude')} ({_span(A)} m/s); requirement 3 arcsec RMS."
        if s.grids
        else "Parameter sweeps only."
    )
    ul, items = bullets(s.sentences)
    head = raw(
        f"<h1>{html.escape(s.title)}</h1><p class='sub'>{html.escape(sub)}</p>",
        [f"# {s.title}", "", sub, ""],
    )
    return join(
        [
            head,
            raw("<div class='headline'>" + ul, [*items, ""]),
            _summary_table(s),
            raw(
                "<p class='note'>“Largest v̄”: every grid point up to that mean speed meets the "
                "level; ≥ means the whole row does (the limit lies beyond the grid). Diverged "
                "cells are hatched and never counted as meeting anything.</p></div>"
            ),
        ]
    )


def _summary_table(s: _Sweep) -> Fragment:
    if not s.summary:
        return Fragment()
    gusts = " / ".join(f"{a:g}" for a, _ in s.summary[0].up_to_3)
    head = [
        "controller",
        "gains",
        'grid points meeting 3"',
        'meeting 10"',
        "diverged",
        'paper cases meeting 3"',
        f'largest v̄ meeting 3" [m/s] at {gusts} m/s gusts',
        "median reduction vs P",
    ]
    rows = []
    for r in s.summary:
        n = r.n
        red = r.median_reduction
        rows.append(
            [
                (r.label, ""),
                (r.gains, ""),
                (f"{r.meets_3}/{n} ({_pct(r.meets_3, n)})", "ok" if r.meets_3 else ""),
                (f"{r.meets_10}/{n} ({_pct(r.meets_10, n)})", ""),
                (f"{r.diverged}/{n}", "div" if r.diverged else ""),
                (f"{r.paper_3}/{r.paper_n}" if r.paper_n else "—", ""),
                (" / ".join(t for _, t in r.up_to_3), ""),
                ("—" if red is None else f"{red:.0f} %", ""),
            ]
        )
    return table(head, rows, left=2)


def _rms_section(s: _Sweep, number: int) -> Fragment:
    """The RMS heat maps, then the table at the paper's cases."""
    if not s.grids:
        return Fragment()
    fig = fig_heatmaps(s.doc, s.out / "fig_rms_heatmaps.png")
    return join(
        [
            heading(2, f"{number}. RMS over the wind grid"),
            figure(fig, "RMS pointing error over the wind grid", "RMS heat maps"),
            note(
                "Colour: RMS on a log scale, white at the 3 arcsec requirement, blue below "
                "(meets), red above. Solid contour: 3 arcsec; dashed: 10 arcsec. Circles: the "
                "paper's nine cases (10/15/20 m/s × 2/6/10 m/s). Grey cross-hatched: diverged."
            ),
            _paper_points(s),
        ]
    )


def _paper_points(s: _Sweep) -> Fragment:
    """RMS (and reduction against P) at the grid points nearest the paper's nine cases."""
    labels = [g.display for g in s.grids]
    ref = _reference(s.grids)
    others = [g for g in s.grids if g is not ref] if ref is not None else []
    head = [
        "case",
        "grid point (v̄, gust) m/s",
        *labels,
        *[f"{g.display} reduction vs P" for g in others],
    ]
    rows = []
    for row in paper_point_rows(s.doc):
        cells = [(row.case, ""), (f"{row.grid_point[0]:g}, {row.grid_point[1]:g}", "")]
        for lab in labels:
            c = row.cells[lab]
            cells.append((c.text, "div" if c.diverged else ("ok" if c.meets else "")))
        for g in others:
            red = row.cells[g.display].reduction
            cells.append(("—" if red is None else f"{red:.1f} %", ""))
        rows.append(cells)
    spread = "mean ± sample std over" if s.n_seeds > 1 else "over"
    return join(
        [
            heading(3, "At the paper's nine wind cases"),
            table(head, rows, left=2),
            note(
                f"RMS in arcsec, {spread} {_plural(s.n_seeds, 'seed')}, at the grid point "
                "nearest each case. Green: meets 3 arcsec."
            ),
        ]
    )


def _tolerance_section(s: _Sweep, number: int) -> Fragment:
    """The largest wind meeting 3 and 10 arcsec: figure and the two envelope tables."""
    if not s.grids:
        return Fragment()
    fig = fig_tolerance(s.doc, s.out / "fig_tolerance.png")
    pieces = [
        heading(2, f"{number}. The largest wind each controller tolerates"),
        figure(fig, "Largest wind meeting 3 and 10 arcsec", "tolerance"),
    ]
    for given, axis_vals, other in (("gust", s.A, "mean speed"), ("speed", s.V, "gust amplitude")):
        rows = []
        for g in s.grids:
            for level in LEVELS_ARCSEC:
                ok = g.meets(level)
                env = envelope(ok, s.V) if given == "gust" else envelope(ok.T, s.A)
                rows.append(
                    [(g.display, ""), (f'{level:g}"', "")]
                    + [(_fmt_env(v, e), "" if v is None else "ok") for v, e in env]
                )
        per = "per gust amplitude [m/s]" if given == "gust" else "per mean speed [m/s]"
        head = ["controller", "level"] + [f"{x:g}" for x in axis_vals]
        pieces += [
            heading(3, f"Largest {other} [m/s] meeting each level, {per}"),
            table(head, rows, left=2),
        ]
    pieces.append(
        note(
            "“none”: even the lowest value fails; “≥”: the whole row meets the level (the "
            "limit lies beyond the grid). Full list in <code>tolerance.csv</code>."
        )
    )
    return join(pieces)


def _reduction_section(s: _Sweep, number: int) -> Fragment:
    """The reduction of the RMS against P (absent without P and another controller)."""
    fig = fig_reduction(s.doc, s.out / "fig_reduction_vs_p.png") if s.grids else None
    if fig is None:
        return Fragment()
    return join(
        [
            heading(2, f"{number}. Reduction against P"),
            figure(fig, "RMS reduction against P", "reduction"),
            note(
                "100 (1 − RMS / RMS<sub>P</sub>) at each grid point; blue: better than P; "
                f"dotted contour: the paper's {PAPER_CLAIM_REDUCTION_PCT:g} % claim. Values per "
                "point in <code>reduction_vs_p.csv</code>."
            ),
        ]
    )


def _param_section(s: _Sweep, number: int) -> Fragment:
    """One figure and one table of values per parameter sweep."""
    if not s.doc.param_sweeps:
        return Fragment()
    pieces = [heading(2, f"{number}. Parameter sweeps")]
    for i in range(len(s.doc.param_sweeps)):
        fig = fig_param_sweep(s.doc, i, s.out / f"fig_param_sweep_{i + 1}.png")
        pieces += [figure(fig, "Parameter sweep", f"parameter sweep {i + 1}"), _param_table(s, i)]
    pieces.append(
        note(
            "Band: mean ± one sample standard deviation over the seeds. Red ×: a value at "
            "which a seed diverged. Dotted: the gain set's own value."
        )
    )
    return join(pieces)


def _param_table(s: _Sweep, i: int) -> Fragment:
    """The values behind the curves of parameter sweep ``i`` (folded in the HTML)."""
    head = ["parameter", "value", "RMS [arcsec]", "diverged seeds"]
    rows = []
    for axis in s.doc.param_sweeps[i].axes:
        unit = f" {axis.unit}" if axis.unit else ""
        for c in _param_cells(s.doc, i, axis.name):
            m = c.mean_rms_arcsec
            txt = _rms_text(
                float("nan") if m is None else m,
                c.std_rms_arcsec or 0.0,
                c.n_diverged > 0,
                len(c.seeds),
            )
            cls = "div" if c.n_diverged else ("ok" if m is not None and m < 3 else "")
            rows.append(
                [
                    (axis.name, ""),
                    (f"{c.value:.4g}{unit}", ""),
                    (txt, cls),
                    (f"{c.n_diverged}/{len(c.seeds)}", ""),
                ]
            )
    folded = (
        "<details><summary class='note'>values of the curves</summary>"
        + table_html(head, rows, left=1)
        + "</details>"
    )
    return raw(folded, [table_md(head, [[t for t, _ in r] for r in rows]), ""])


def _gain_section(s: _Sweep, number: int) -> Fragment:
    """Every gain set the sweep used, one column each."""
    title = heading(2, f"{number}. Gain sets used")
    gr = _gain_rows(s.doc)
    if not gr:
        return title
    units = gr[0].units
    head = ["", *[f"gain set {k + 1}" for k in range(len(gr))]]
    rows: list[list[str]] = [
        ["used by", *[r.used_by for r in gr]],
        ["source", *[r.source for r in gr]],
        ["file", *[r.file for r in gr]],
        ["file sha256", *[r.file_sha256 for r in gr]],
    ]
    for k in GAIN_KEYS:
        name = f"{k} [{units[k]}]" if units[k] else k
        rows.append([name, *[_num(r.params[k]) for r in gr]])
    rows.append(["H-inf block", *[r.hinf for r in gr]])
    rows.append(["content hash", *[r.content_hash for r in gr]])
    tbl = table(head, [plain(r) for r in rows], left=1)
    pieces = [
        title,
        Fragment(html=tbl.html),
        note(
            "Parameter sweeps vary one of these values at a time; tuned sources take, at each "
            "grid point, the gain set of the nearest paper case (→). The content hash covers "
            "the values and the H-inf matrices."
        ),
    ]
    retuned = [_name(c.label) for c in s.doc.controllers if c.retune]
    if retuned:
        text = (
            f"{', '.join(retuned)}: retuned at every grid point from the set above; the "
            "retuned values of each point are in results.json (cells[].retuned)."
        )
        pieces.append(note(html.escape(text), text))
    return join([*pieces, Fragment(markdown=tbl.markdown)])


def _provenance_section(s: _Sweep, number: int, files: list[str]) -> Fragment:
    """Where every number came from, and the files beside the page."""
    dl, items = definitions(_provenance_rows(s.doc, s.run, s.results_sha))
    return join(
        [
            raw(
                f"<h2>{number}. Provenance</h2><dl class='prov'>", [f"## {number}. Provenance", ""]
            ),
            Fragment((*dl, "</dl>"), tuple(items)),
            raw(
                "<p class='note'>Every number on this page is read from <code>results.json</code>"
                "; re-render with <code>lct-opt report DIR</code>. Files beside this page: "
                + code_list(["report.md", *files])
                + ".</p>",
                ["", "Files: " + ", ".join(["report.html", *files]), ""],
            ),
        ]
    )
