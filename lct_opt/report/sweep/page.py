"""The sweep report page: one section at a time, from a saved ``results.json``.

Owns assembling the self-contained HTML page and its Markdown twin, written atomically.
Must not simulate or resolve anything.
"""

from __future__ import annotations

import hashlib
import html
import json
from dataclasses import dataclass
from pathlib import Path

from lct_opt.io.atomic import atomic_write_text
from lct_opt.report.html import _CSS, _img, _table_html, _table_md, _write_csv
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
    _grids,
    _name,
    _pct,
    _reference,
    envelope,
)
from lct_opt.report.sweep.headline import headline
from lct_opt.report.sweep.tables import (
    _cells_csv_rows,
    _gain_rows,
    _num,
    _provenance_rows,
    _reduction_csv_rows,
    _rms_text,
    paper_point_rows,
    tolerance_rows,
)
from lct_opt.studies.sweep.results import load_results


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


def write_report(out_dir: str | Path) -> ReportFiles:
    """Render the report of a finished sweep from its saved results; computes nothing new.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder (holding ``results.json``; ``run.json`` is optional).

    Returns
    -------
    ReportFiles
        ``report.html`` (self-contained), ``report.md``, CSV tables and PNG figures, all in
        ``out_dir``.

    Raises
    ------
    ConfigError
        No ``results.json`` in ``out_dir``, or one of another schema.
    """
    out = Path(out_dir)
    doc = load_results(out)
    results_sha = hashlib.sha256((out / "results.json").read_bytes()).hexdigest()
    run_path = out / "run.json"
    run = json.loads(run_path.read_text(encoding="utf-8")) if run_path.exists() else None
    V, A, grids = _grids(doc)
    sentences, summary = headline(doc)
    n_seeds = len(doc["axes"]["seeds"])
    prov = doc["provenance"]
    b = prov["base_scenario"]

    figs: list[tuple[str, Path, str]] = []  # (section, file, caption)
    if grids:
        figs.append(
            (
                "rms",
                fig_heatmaps(doc, out / "fig_rms_heatmaps.png"),
                "RMS pointing error over the wind grid",
            )
        )
        figs.append(
            (
                "tol",
                fig_tolerance(doc, out / "fig_tolerance.png"),
                "Largest wind meeting 3 and 10 arcsec",
            )
        )
        red = fig_reduction(doc, out / "fig_reduction_vs_p.png")
        if red is not None:
            figs.append(("red", red, "RMS reduction against P"))
    for i in range(len(doc["param_sweeps"])):
        figs.append(
            (
                f"ps{i}",
                fig_param_sweep(doc, i, out / f"fig_param_sweep_{i + 1}.png"),
                "Parameter sweep",
            )
        )
    fig_of = {s: (p, c) for s, p, c in figs}

    csvs = [
        _write_csv(out / "cells.csv", _cells_csv_rows(doc)),
        _write_csv(out / "tolerance.csv", tolerance_rows(doc)),
    ]
    red_rows = _reduction_csv_rows(doc)
    if red_rows:
        csvs.append(_write_csv(out / "reduction_vs_p.csv", red_rows))

    title = f"Wind sweep “{doc['name']}”: pointing error of the LCT azimuth loop"
    sub = (
        f"RMS of r − θ_A over {b['window_s'][0]:g}–{b['window_s'][1]:g} s in arcsec, mean over "
        f"{n_seeds} seeds; {len(V)} mean speeds ({V[0]:g}–{V[-1]:g} m/s) × {len(A)} gust "
        f"amplitudes ({A[0]:g}–{A[-1]:g} m/s); requirement 3 arcsec RMS."
        if grids
        else "Parameter sweeps only."
    )
    H: list[str] = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p class='sub'>{html.escape(sub)}</p>",
        "<div class='headline'><ul>"
        + "".join(f"<li>{html.escape(s)}</li>" for s in sentences)
        + "</ul>",
    ]
    M: list[str] = [f"# {title}", "", sub, ""] + [f"- {s}" for s in sentences] + [""]

    if summary:
        gusts = " / ".join(f"{a:g}" for a, _ in summary[0]["up_to_3"])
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
        rows_h, rows_m = [], []
        for r in summary:
            n = r["n"]
            cells = [
                (r["label"], ""),
                (r["gains"], ""),
                (f"{r['meets_3']}/{n} ({_pct(r['meets_3'], n)})", "ok" if r["meets_3"] else ""),
                (f"{r['meets_10']}/{n} ({_pct(r['meets_10'], n)})", ""),
                (f"{r['diverged']}/{n}", "div" if r["diverged"] else ""),
                (f"{r['paper_3']}/{r['paper_n']}" if r["paper_n"] else "—", ""),
                (" / ".join(t for _, t in r["up_to_3"]), ""),
                ("—" if r["median_reduction"] is None else f"{r['median_reduction']:.0f} %", ""),
            ]
            rows_h.append(cells)
            rows_m.append([c for c, _ in cells])
        H.append(_table_html(head, rows_h, left=2))
        M += [_table_md(head, rows_m), ""]
    H.append(
        "<p class='note'>“Largest v̄”: every grid point up to that mean speed meets the level; "
        "≥ means the whole row does (the limit lies beyond the grid). Diverged cells are "
        "hatched and never counted as meeting anything.</p></div>"
    )

    if "rms" in fig_of:
        H.append("<h2>1. RMS over the wind grid</h2>")
        H.append(_img(fig_of["rms"][0], fig_of["rms"][1]))
        H.append(
            "<p class='note'>Colour: RMS on a log scale, white at the 3 arcsec requirement, "
            "blue below (meets), red above. Solid contour: 3 arcsec; dashed: 10 arcsec. "
            "Circles: the paper's nine cases (10/15/20 m/s × 2/6/10 m/s). Grey cross-hatched: "
            "diverged.</p>"
        )
        M += ["## 1. RMS over the wind grid", "", f"![RMS heat maps]({fig_of['rms'][0].name})", ""]
        # the paper's nine cases
        pr = paper_point_rows(doc)
        labels = [g.display for g in grids]
        head = ["case", "grid point (v̄, gust) m/s", *labels]
        ref = _reference(grids)
        if ref is not None:
            head += [f"{g.display} reduction vs P" for g in grids if g is not ref]
        rows_h, rows_m = [], []
        for row in pr:
            cells = [(row["case"], ""), (f"{row['grid_point'][0]:g}, {row['grid_point'][1]:g}", "")]
            for lab in labels:
                c = row["cells"][lab]
                cells.append((c["text"], "div" if c["diverged"] else ("ok" if c["meets"] else "")))
            if ref is not None:
                for g in grids:
                    if g is ref:
                        continue
                    red = row["cells"][g.display]["reduction"]
                    cells.append(("—" if red is None else f"{red:.1f} %", ""))
            rows_h.append(cells)
            rows_m.append([c for c, _ in cells])
        H.append("<h3>At the paper's nine wind cases</h3>")
        H.append(_table_html(head, rows_h, left=2))
        H.append(
            f"<p class='note'>RMS in arcsec, mean ± sample std over {n_seeds} seeds, at the grid "
            "point nearest each case. Green: meets 3 arcsec.</p>"
        )
        M += ["### At the paper's nine wind cases", "", _table_md(head, rows_m), ""]

    if "tol" in fig_of:
        H.append("<h2>2. The largest wind each controller tolerates</h2>")
        H.append(_img(fig_of["tol"][0], fig_of["tol"][1]))
        M += [
            "## 2. The largest wind each controller tolerates",
            "",
            f"![tolerance]({fig_of['tol'][0].name})",
            "",
        ]
        for given, axis_vals, other in (("gust", A, "mean speed"), ("speed", V, "gust amplitude")):
            head = ["controller", "level"] + [f"{x:g}" for x in axis_vals]
            rows_h, rows_m = [], []
            for g in grids:
                for level in LEVELS_ARCSEC:
                    ok = g.meets(level)
                    env = envelope(ok, V) if given == "gust" else envelope(ok.T, A)
                    cells = [(g.display, ""), (f'{level:g}"', "")]
                    cells += [(_fmt_env(v, e), "" if v is None else "ok") for v, e in env]
                    rows_h.append(cells)
                    rows_m.append([c for c, _ in cells])
            cap = f"Largest {other} [m/s] meeting each level, " + (
                "per gust amplitude [m/s]" if given == "gust" else "per mean speed [m/s]"
            )
            H.append(f"<h3>{html.escape(cap)}</h3>")
            H.append(_table_html(head, rows_h, left=2))
            M += [f"### {cap}", "", _table_md(head, rows_m), ""]
        H.append(
            "<p class='note'>“none”: even the lowest value fails; “≥”: the whole row meets "
            "the level (the limit lies beyond the grid). Full list in "
            "<code>tolerance.csv</code>.</p>"
        )

    if "red" in fig_of:
        H.append("<h2>3. Reduction against P</h2>")
        H.append(_img(fig_of["red"][0], fig_of["red"][1]))
        H.append(
            "<p class='note'>100 (1 − RMS / RMS<sub>P</sub>) at each grid point; blue: better "
            f"than P; dotted contour: the paper's {PAPER_CLAIM_REDUCTION_PCT:g} % claim. Values "
            "per point in <code>reduction_vs_p.csv</code>.</p>"
        )
        M += ["## 3. Reduction against P", "", f"![reduction]({fig_of['red'][0].name})", ""]

    if doc["param_sweeps"]:
        H.append("<h2>4. Parameter sweeps</h2>")
        M += ["## 4. Parameter sweeps", ""]
        for i, ps in enumerate(doc["param_sweeps"]):
            p, cap = fig_of[f"ps{i}"]
            H.append(_img(p, cap))
            M += [f"![parameter sweep {i + 1}]({p.name})", ""]
            head = ["parameter", "value", "RMS [arcsec]", "diverged seeds"]
            rows_h, rows_m = [], []
            for axis in ps["axes"]:
                for c in _param_cells(doc, i, axis["name"]):
                    m = c["mean_rms_arcsec"]
                    txt = _rms_text(
                        float("nan") if m is None else m,
                        c["std_rms_arcsec"] or 0.0,
                        c["n_diverged"] > 0,
                        len(c["seeds"]),
                    )
                    unit = f" {axis['unit']}" if axis["unit"] else ""
                    cls = "div" if c["n_diverged"] else ("ok" if m is not None and m < 3 else "")
                    cells = [
                        (axis["name"], ""),
                        (f"{c['value']:.4g}{unit}", ""),
                        (txt, cls),
                        (f"{c['n_diverged']}/{len(c['seeds'])}", ""),
                    ]
                    rows_h.append(cells)
                    rows_m.append([t for t, _ in cells])
            H.append(
                "<details><summary class='note'>values of the curves</summary>"
                + _table_html(head, rows_h, left=1)
                + "</details>"
            )
            M += [_table_md(head, rows_m), ""]
        H.append(
            "<p class='note'>Band: mean ± one sample standard deviation over the seeds. Red ×: "
            "a value at which a seed diverged. Dotted: the gain set's own value.</p>"
        )

    H.append("<h2>5. Gain sets used</h2>")
    M += ["## 5. Gain sets used", ""]
    gr = _gain_rows(doc)
    pkeys = ["K_p", "L2", "lam", "Q", "R", "k_b", "k_f", "delta_h", "hysteresis"]
    if gr:
        units = gr[0]["units"]
        head = ["", *[f"gain set {k + 1}" for k in range(len(gr))]]
        table: list[list[str]] = [
            ["used by", *[r["used_by"] for r in gr]],
            ["source", *[r["source"] for r in gr]],
            ["file", *[r["file"] for r in gr]],
            ["file sha256", *[r["file_sha256"] for r in gr]],
        ]
        for k in pkeys:
            name = f"{k} [{units[k]}]" if units[k] else k
            table.append([name, *[_num(r["params"][k]) for r in gr]])
        table.append(["H-inf block", *[r["hinf"] for r in gr]])
        table.append(["content hash", *[r["content_hash"] for r in gr]])
        rows_h = [[(c, "") for c in row] for row in table]
        H.append(_table_html(head, rows_h, left=1))
        H.append(
            "<p class='note'>Parameter sweeps vary one of these values at a time; tuned sources "
            "take, at each grid point, the gain set of the nearest paper case (→). The content "
            "hash covers the values and the H-inf matrices.</p>"
        )
        retuned = [_name(c["label"]) for c in doc["controllers"] if c.get("retune")]
        if retuned:
            note = (
                f"{', '.join(retuned)}: retuned at every grid point from the set above; the "
                "retuned values of each point are in results.json (cells[].retuned)."
            )
            H.append(f"<p class='note'>{html.escape(note)}</p>")
            M += [note, ""]
        M += [_table_md(head, table), ""]

    H.append("<h2>6. Provenance</h2><dl class='prov'>")
    M += ["## 6. Provenance", ""]
    for k, v in _provenance_rows(doc, run, results_sha):
        H.append(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>")
        M.append(f"- **{k}**: {v}")
    H.append("</dl>")
    files = [p.name for _, p, _ in figs] + [p.name for p in csvs]
    H.append(
        "<p class='note'>Every number on this page is read from <code>results.json</code>; "
        "re-render with <code>lct-opt report DIR</code>. Files beside this page: "
        + ", ".join(f"<code>{html.escape(f)}</code>" for f in ["report.md", *files])
        + ".</p></body></html>"
    )
    M += ["", "Files: " + ", ".join(["report.html", *files]), ""]
    page = atomic_write_text(out / "report.html", "\n".join(H) + "\n")
    md = atomic_write_text(out / "report.md", "\n".join(M) + "\n")
    return ReportFiles(page, md, tuple(csvs), tuple(p for _, p, _ in figs), tuple(sentences))
