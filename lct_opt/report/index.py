"""The results folder's entry page: ``index.html``, every saved result summarised and linked.

Owns reading what the commands saved (compare, tuned gains, sweeps, analysis, robustness,
embedded, H-inf synthesis, model) into one self-contained page: inline CSS, figures as
relative links to files that exist. A part that is missing is said to be missing. Must not
simulate: every number is read from a saved file, or counted from saved numbers.
"""

from __future__ import annotations

import html
import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lct_opt.io.atomic import atomic_write_text
from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.report.html import Cell, Fragment, html_document, join, raw, table

LABELS = {"p": "P", "hinf": "H-inf", "p+lqrdob": "P+LQR-DOB", "hinf+lqrdob": "H-inf+LQR-DOB"}
"""Display names of the controllers (as lct_opt.controllers.catalog labels them)."""

EXTRA_CSS = (
    "<style>.thumbs{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-start}"
    ".thumbs a{display:block;width:420px;border:1px solid #d5d5dc;padding:4px;"
    "text-decoration:none;color:#333;font-size:0.8em}.thumbs a.wide{width:860px}"
    ".thumbs img{width:100%;margin:0 0 3px}nav a{margin-right:12px}"
    ".missing{color:#8a5a00}</style>"
)
"""The index page's own styles (thumbnails, navigation), beside the shared style sheet."""


@dataclass(frozen=True)
class IndexFiles:
    """What :func:`write_index` wrote and said.

    Attributes
    ----------
    html : Path
        The page.
    headline : tuple of str
        Its headline sentences.
    sections : tuple of str
        The sections it found results for.
    images : tuple of Path
        The figure files it links (each exists).
    """

    html: Path
    headline: tuple[str, ...]
    sections: tuple[str, ...]
    images: tuple[Path, ...]


@dataclass(frozen=True)
class _Section:
    anchor: str
    title: str
    body: Fragment
    headline: tuple[str, ...] = ()


class _Page:
    """Paths of the results folder as the page links them (relative to the page's folder)."""

    def __init__(self, root: Path, out: Path) -> None:
        self.root, self.out = root, out
        self.images: list[Path] = []

    def rel(self, p: Path) -> str:
        return Path(os.path.relpath(p, self.out)).as_posix()

    def link(self, p: Path, text: str | None = None) -> str:
        if not p.exists():
            return f"<span class='missing'>{html.escape(text or p.name)} (missing)</span>"
        return f'<a href="{html.escape(self.rel(p))}">{html.escape(text or p.name)}</a>'

    def links(self, paths: Sequence[Path]) -> Fragment:
        found = [self.link(p) for p in paths if p.exists()]
        return raw(f"<p class='note'>Files: {', '.join(found)}</p>") if found else Fragment()

    def thumbs(self, items: Sequence[tuple[Path, str]]) -> Fragment:
        cells = []
        for p, caption in items:
            if not p.exists():
                continue
            self.images.append(p)
            src = html.escape(self.rel(p))
            wide = " class='wide'" if _aspect(p) > 2.2 else ""
            cells.append(
                f'<a href="{src}"{wide}><img src="{src}" alt="{html.escape(caption)}">'
                f"{html.escape(caption)}</a>"
            )
        return raw(f"<div class='thumbs'>{''.join(cells)}</div>") if cells else Fragment()


def _aspect(p: Path) -> float:
    """Width over height of a PNG, from its header (1 when it is not a readable PNG)."""
    head = p.read_bytes()[:24]
    if head[:8] != b"\x89PNG\r\n\x1a\n" or len(head) < 24:
        return 1.0
    w, h = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    return w / h if h else 1.0


def _load(p: Path) -> Any:
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return None


def _num(v: Any, fmt: str = ".3g") -> str:
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)):
        return "-" if v is None else str(v)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf"
    return format(v, fmt)


def _name(c: str) -> str:
    return LABELS.get(c, c)


def _of(k: int, n: int, what: str) -> str:
    return f"{k} of {n} {what}{'s' if n != 1 else ''}"


# ------------------------------------------------------------------------ compare


def _compare(page: _Page, folder: str, title: str, anchor: str) -> _Section | None:
    d = _load(page.root / folder / "grid.json")
    if not isinstance(d, dict) or "cells" not in d:
        return None
    scen, ctrls = list(d["scenarios"]), list(d["controllers"])
    mean = {(c["scenario"], c["controller"]): c.get("mean") for c in d["cells"]}
    head = ["scenario"] + [f'{_name(c)} ["]' for c in ctrls]
    rows: list[list[Cell]] = []
    for s in scen:
        row: list[Cell] = [(s, "")]
        for c in ctrls:
            v = mean.get((s, c))
            ok = isinstance(v, (int, float)) and math.isfinite(v) and v < REQUIREMENT_ARCSEC
            bad = v is None or (isinstance(v, float) and not math.isfinite(v))
            row.append(("diverged" if bad else f"{v:.3f}", "ok" if ok else ("div" if bad else "")))
        rows.append(row)
    met = {
        c: sum(
            1
            for s in scen
            if isinstance(mean.get((s, c)), (int, float))
            and math.isfinite(mean[(s, c)])
            and mean[(s, c)] < REQUIREMENT_ARCSEC
        )
        for c in ctrls
    }
    n = len(scen)
    seeds = d.get("seeds", [])
    sentence = f"{title}: " + "; ".join(
        f'{_name(c)} meets 3" in {_of(met[c], n, "wind")}' for c in ctrls
    )
    sentence += f" (mean over {len(seeds)} seed{'s' if len(seeds) != 1 else ''})."
    claims = d.get("claims") or []
    held = sum(bool(c.get("holds")) for c in claims)
    body = [
        raw(f"<p>{html.escape(sentence)}</p>"),
        table(head, rows),
        raw(
            "<p class='note'>Mean RMS pointing error over the scoring window; green: meets "
            f'the {REQUIREMENT_ARCSEC:g}" requirement.</p>'
        ),
    ]
    lines = [sentence]
    if claims:
        items = "".join(
            f"<li><b>{'holds' if c.get('holds') else 'does not hold'}</b>: "
            f"{html.escape(str(c.get('claim', '')))}</li>"
            for c in claims
        )
        body.append(raw(f"<p>The paper's claims on this model: {held} of {len(claims)} hold.</p>"))
        body.append(raw(f"<ul>{items}</ul>"))
        lines.append(f"{title}: {held} of {len(claims)} of the paper's claims hold on this model.")
    base = page.root / folder
    traces = sorted(
        base.glob("error_traces_a*.png"),
        key=lambda p: (len(p.stem), p.stem),  # a2, a6, a10: by gust amplitude
    )
    figs = [*traces, base / "step_responses.png"]
    body.append(page.thumbs([(p, p.stem.replace("_", " ")) for p in figs]))
    body.append(page.links([base / "table.md", base / "claims.md", base / "table.csv"]))
    return _Section(anchor, title, join(body), tuple(lines))


# -------------------------------------------------------------------------- gains


def _summary_rows(p: Path) -> list[dict[str, str]]:
    import csv

    try:
        with p.open(newline="") as fh:
            return list(csv.DictReader(fh))
    except OSError:
        return []


def _gains(page: _Page) -> _Section | None:
    parts = []
    lines = []
    for folder, stem, what in (
        ("gains", "summary", "H-inf+LQR-DOB tuned per wind"),
        ("gains_p", "summary", "P+LQR-DOB tuned per wind"),
        ("gains", "summary_robust", "one robust H-inf+LQR-DOB set for all winds"),
        ("gains_robust", "summary", "H-inf+LQR-DOB tuned per wind under hard constraints"),
    ):
        rows = _summary_rows(page.root / folder / f"{stem}.csv")
        if not rows:
            continue
        meets = sum(r.get("meets_3") == "True" for r in rows)
        better = sum(float(r["tuned_heldout"]) < float(r["default_heldout"]) for r in rows)
        line = (
            f'{what[0].upper()}{what[1:]}: meets 3" in {_of(meets, len(rows), "wind")} on '
            f"held-out seeds, lower RMS than its start in {better} of {len(rows)}."
        )
        lines.append(line)
        head = ["gain set", "scenario", 'start ["]', 'tuned ["]', "change [%]"]
        cells = [
            [
                (r["gain_set"], ""),
                (r["scenario"], ""),
                (_num(float(r["default_heldout"]), ".3f"), ""),
                (
                    _num(float(r["tuned_heldout"]), ".3f"),
                    "ok" if r.get("meets_3") == "True" else "",
                ),
                (f"{float(r['change_pct']):+.1f}", ""),
            ]
            for r in rows
        ]
        base = page.root / folder
        parts += [
            raw(f"<h3>{html.escape(what)}</h3><p>{html.escape(line)}</p>"),
            table(head, cells, left=2),
            page.links([base / f"{stem}.md", base / f"{stem}.csv"]),
        ]
    if not parts:
        return None
    note = raw(
        "<p class='note'>Held-out seeds never seen by the optimiser; change is tuned against "
        "the starting (default) gains, negative is better. Each gain set is a JSON file in "
        "the folder, with its scores and provenance.</p>"
    )
    return _Section("gains", "Tuned gain sets", join([note, *parts]), tuple(lines))


# ------------------------------------------------------------------------- sweeps


def _sweeps(page: _Page) -> _Section | None:
    from lct_opt.report.sweep.headline import headline
    from lct_opt.studies.sweep.results import SweepDocument

    folders = sorted(p.parent for p in (page.root / "sweeps").glob("*/results.json"))
    if not folders:
        return None
    parts, lines = [], []
    for f in folders:
        try:
            sentences, _ = headline(SweepDocument.load(f))
        except Exception as exc:  # a damaged sweep folder is reported, not fatal
            sentences = [f"(results.json could not be read: {type(exc).__name__})"]
        items = "".join(f"<li>{html.escape(s)}</li>" for s in sentences)
        parts.append(raw(f"<h3>Sweep {html.escape(f.name)}: {page.link(f / 'report.html')}</h3>"))
        parts.append(raw(f"<ul class='headline'>{items}</ul>"))
        figs = sorted(f.glob("fig_*.png"))
        parts.append(
            page.thumbs([(p, p.stem.removeprefix("fig_").replace("_", " ")) for p in figs])
        )
        lines += [f"Sweep {f.name}: {s}" for s in sentences[:2]]
    return _Section("sweeps", "Wind and gain sweeps", join(parts), tuple(lines))


# ----------------------------------------------------------------------- analysis


MARGIN_KEYS = (
    ("first_gain_margin_db", "GM [dB]", ".3g"),
    ("first_phase_crossover_hz", "at [Hz]", ".4g"),
    ("first_phase_margin_deg", "PM [deg]", ".3g"),
    ("first_gain_crossover_hz", "at [Hz]", ".4g"),
    ("modulus_margin", "modulus margin", ".3f"),
    ("disk_margin", "disk margin", ".3f"),
    ("delay_margin_ms", "delay margin [ms]", ".4g"),
)
"""Margins shown on the page (summary key, header, format), as margins.md shows them."""


def _margins(page: _Page) -> tuple[Fragment, list[str]]:
    rows = _load(page.root / "analysis" / "frequency" / "margins.json")
    if not isinstance(rows, list) or not rows:
        return Fragment(), []
    cells = []
    for r in rows:
        r = dict(r)
        if isinstance(r.get("delay_margin_s"), (int, float)):
            r["delay_margin_ms"] = 1e3 * r["delay_margin_s"]
        cells.append(
            [(str(r.get("label", "")), ""), ("yes" if r.get("stable") else "no", "")]
            + [(_num(r.get(k), fmt), "") for k, _, fmt in MARGIN_KEYS]
        )
    head = ["controller", "stable"] + [h for _, h, _ in MARGIN_KEYS]
    base = page.root / "analysis" / "frequency"
    body = join(
        [
            raw("<h3>Margins of the default loops</h3>"),
            table(head, cells),
            page.thumbs(
                [
                    (base / "frequency_bode.png", "Bode plots of L, S and T"),
                    (base / "frequency_nyquist.png", "Nyquist plot with modulus-margin circles"),
                    (base / "frequency_disturbance.png", "wind torque to pointing error"),
                ]
            ),
            page.links([base / "margins.md", base / "margins.csv", base / "margins.json"]),
        ]
    )
    unstable = [str(r.get("label")) for r in rows if not r.get("stable")]
    line = (
        f"Margins: all {len(rows)} default loops are stable."
        if not unstable
        else f"Margins: {', '.join(unstable)} unstable on the nominal model."
    )
    return body, [line]


def _validation(page: _Page) -> tuple[Fragment, list[str]]:
    rows = _summary_rows(page.root / "analysis" / "stationary" / "exact_vs_simulated.csv")
    if not rows:
        return Fragment(), []

    def z(r: dict[str, str]) -> float:
        try:
            return abs(float(r.get("z_quadratic", "nan")))
        except ValueError:
            return math.nan

    zs = [z(r) for r in rows if math.isfinite(z(r))]
    settled = sum(r.get("settled") == "True" for r in rows)
    within = sum(v <= 3.0 for v in zs)
    line = (
        f"Exact stationary RMS against the simulator: {within} of {len(zs)} cells within 3 "
        f"standard errors (largest |z| {max(zs):.2g}); {settled} of {len(rows)} scored where "
        "the run has settled."
        if zs
        else "Exact stationary RMS against the simulator: no finite cell."
    )
    base = page.root / "analysis" / "stationary"
    body = join(
        [
            raw(f"<h3>Exact against simulated</h3><p>{html.escape(line)}</p>"),
            page.thumbs([(base / "exact_vs_simulated.png", "simulated against exact RMS")]),
            page.links([base / "exact_vs_simulated.md", base / "exact_vs_simulated.csv"]),
        ]
    )
    return body, [line]


def _analysis(page: _Page) -> _Section | None:
    (m, ml), (v, vl) = _margins(page), _validation(page)
    if not (m or v):
        return None
    return _Section("analysis", "Frequency analysis and validation", m + v, tuple(ml + vl))


def _robust(page: _Page) -> _Section | None:
    base = page.root / "analysis" / "robust"
    res = _load(base / "robust.json")
    if not isinstance(res, list) or not res:
        return None
    head = ["gain set", "metric", "stable", 'median ["]', 'p90 ["]', 'worst ["]', 'pass 3"']
    cells: list[list[Cell]] = []
    for r in res:
        for metric, st in (r.get("stats") or {}).items():
            cells.append(
                [
                    (str(r.get("label", "")), ""),
                    (metric, ""),
                    (_num(100 * st.get("stable_fraction", math.nan), ".1f") + " %", ""),
                    (_num(st.get("median"), ".3g"), ""),
                    (_num(st.get("p90"), ".3g"), ""),
                    (_num(st.get("worst"), ".3g"), ""),
                    (_num(100 * st.get("pass_rate", math.nan), ".1f") + " %", ""),
                ]
            )
    best = max(
        res,
        key=lambda r: (r.get("stats") or {}).get("simulated", {}).get("pass_rate", -1.0),
    )
    sim = (best.get("stats") or {}).get("simulated", {})
    n = sim.get("n", 0)
    line = (
        f'Plant Monte Carlo ({n} plants): the best gain set, {best.get("label")}, meets 3" '
        f"on {_num(100 * sim.get('pass_rate', math.nan), '.0f')} % of them (simulated)."
        if sim
        else f"Plant Monte Carlo: {len(res)} gain sets."
    )
    body = join(
        [
            raw(f"<p>{html.escape(line)}</p>"),
            table(head, cells, left=2),
            page.thumbs(
                [(p, p.stem.replace("_", " ")) for p in sorted(base.glob("robust_box_*.png"))]
            ),
            page.links([base / "robust.md", base / "robust_summary.csv", base / "robust.json"]),
        ]
    )
    return _Section("robust", "Robustness to the plant", body, (line,))


# ----------------------------------------------------------------------- embedded


def _embedded(page: _Page) -> _Section | None:
    from lct_opt.studies.embedded import load_embedded

    base = page.root / "embedded"
    if not (base / "rate_resolution.json").exists():
        return None
    cells = load_embedded(base / "rate_resolution.json")
    parts, lines = [], []
    for gs in dict.fromkeys(c.gain_set for c in cells):
        sub = [c for c in cells if c.gain_set == gs and c.status == "ok"]
        ok = [c for c in sub if c.rms_arcsec < REQUIREMENT_ARCSEC and not c.chatters]
        if ok:
            slow = min(c.rate_hz for c in ok)
            coarse = min((c.bits for c in ok if c.bits > 0), default=None)
            line = (
                f'Embedded, {gs}: meets 3" in {len(ok)} of {len(sub)} stable cells; the '
                f"slowest rate that meets it is {slow:g} Hz"
                + (f", the coarsest encoder {coarse} bits." if coarse else ".")
            )
        else:
            line = f'Embedded, {gs}: no rate and resolution meets 3".'
        lines.append(line)
        parts.append(raw(f"<p>{html.escape(line)}</p>"))
    parts.append(page.thumbs([(base / "rate_resolution.png", "RMS against encoder bits")]))
    files = [base / "rate_resolution.md", base / "rate_resolution.csv"]
    files += sorted(base.glob("c_*/README.md"))
    parts.append(page.links(files))
    return _Section(
        "embedded", "Embedded controller: rate and resolution", join(parts), tuple(lines)
    )


# ---------------------------------------------------------------- synthesis, model


def _synthesis(page: _Page) -> _Section | None:
    rows = []
    for method in ("riccati", "lmi"):
        d = _load(page.root / f"synth_{method}_summary.json")
        if isinstance(d, dict):
            rows.append(
                [
                    (method, ""),
                    (_num(d.get("gamma"), ".4g"), ""),
                    (_num(d.get("order"), "d"), ""),
                    ("yes" if d.get("stable_true_plant") else "no", ""),
                    (_num(d.get("gain_margin"), ".3g"), ""),
                    (_num(d.get("phase_margin_deg"), ".3g"), ""),
                ]
            )
    if not rows:
        return None
    head = ["route", "gamma", "order", "stabilises the true plant", "GM", "PM [deg]"]
    files = [page.root / f for f in ("hinf_riccati.json", "hinf_lmi.json", "model.json")]
    lmi = page.root / "synth_lmi"
    files += [f for f in (lmi / "regions.md", lmi / "wind_v15-a6.md") if f.exists()]
    body = join(
        [
            table(head, rows),
            page.thumbs([(page.root / "hinf_weights.png", "H-inf weights")]),
            page.links(files),
        ]
    )
    return _Section("synthesis", "H-inf synthesis and the model", body)


def _constrained(page: _Page) -> _Section | None:
    """The constraint-cost table and the Pareto fronts, linked (their own files hold them)."""
    cost, front = page.root / "constraint_cost", page.root / "pareto"
    files = [cost / f"constraint_cost.{e}" for e in ("md", "csv", "json")]
    files += [front / f for f in ("pareto.json", "pareto_modulus.csv", "pareto_bits.csv")]
    present = [f for f in files if f.exists()]
    if not present:
        return None
    body = join(
        [
            raw(
                "<p>Gain sets tuned under hard constraints (modulus margin, stability over a "
                "plant ensemble, encoder noise) against their unconstrained twins: the RMS "
                "they cost on held-out seeds and the robustness Monte Carlo of both, on "
                "plants the tuning never saw; and RMS against the constraint bounds.</p>"
            ),
            page.thumbs([(front / "pareto.png", "RMS against modulus margin and encoder bits")]),
            page.links(present),
        ]
    )
    return _Section("constrained", "Deployable gain sets: what the constraints cost", body)


SECTIONS: tuple[Callable[[_Page], _Section | None], ...] = (
    lambda p: _compare(p, "compare", "Comparison with the default gains", "compare"),
    lambda p: _compare(p, "compare_tuned", "Comparison with tuned gains", "compare_tuned"),
    lambda p: _compare(p, "compare_paper", "The paper's protocol", "compare_paper"),
    _gains,
    _constrained,
    _sweeps,
    _analysis,
    _robust,
    _embedded,
    _synthesis,
)
"""The page's sections, in order."""


def write_index(results: str | Path, out: str | Path | None = None) -> IndexFiles:
    """Write ``index.html`` summarising the results under ``results``.

    Parameters
    ----------
    results : str or Path
        The results folder (as ``scripts/make_results.sh`` fills it).
    out : str or Path, optional
        Folder of the page (default: ``results``); links are relative to it.

    Returns
    -------
    IndexFiles
    """
    root = Path(results)
    dest = Path(out) if out is not None else root
    page = _Page(root.resolve(), dest.resolve())
    found = [s for s in (f(page) for f in SECTIONS) if s is not None]
    model = _load(root / "model.json")
    mh = model.get("model_hash", "")[:12] if isinstance(model, dict) else ""
    nav = " ".join(f'<a href="#{s.anchor}">{html.escape(s.title)}</a>' for s in found)
    headline = [line for s in found for line in s.headline]
    items = "".join(f"<li>{html.escape(h)}</li>" for h in headline)
    body = [
        EXTRA_CSS,
        "<h1>LCT azimuth pointing control: results</h1>",
        "<p class='sub'>Leighton Chajnantor Telescope, azimuth axis: the DOB-CPC controllers "
        f"on the reconstructed model{f' {html.escape(mh)}' if mh else ''}. Every number on "
        "this page is read from the saved results in this folder; nothing was simulated to "
        "write it.</p>",
        f"<nav>{nav}</nav>",
        f"<div class='headline'><ul>{items}</ul></div>" if headline else "",
    ]
    for s in found:
        body.append(f"<h2 id='{s.anchor}'>{html.escape(s.title)}</h2>")
        body += list(s.body.html)
    if not found:
        body.append("<p class='missing'>No saved results were found in this folder.</p>")
    path = atomic_write_text(dest / "index.html", html_document("LCT results", body))
    return IndexFiles(path, tuple(headline), tuple(s.anchor for s in found), tuple(page.images))
