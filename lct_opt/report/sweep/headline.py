"""The sweep report's headline sentences, right on any grid.

Owns the wording of the findings and the per-controller summary they rest on. Must not
compute new numbers or draw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lct_opt.model.paper import REQUIREMENT_ARCSEC
from lct_opt.report.sweep.grids import (
    PAPER_CLAIM_REDUCTION_PCT,
    PAPER_MISSES_3,
    _and,
    _common_reason,
    _fmt_env,
    _Grid,
    _grids,
    _paper_gusts,
    _paper_on_grid,
    _pct,
    _plural,
    _reach,
    _reduction,
    _reference,
    _span,
    envelope,
)
from lct_opt.studies.sweep.keys import PAPER_POINTS
from lct_opt.studies.sweep.results import SweepDocument


@dataclass(frozen=True)
class ControllerSummary:
    """One grid controller's findings: a row of the summary table.

    Attributes
    ----------
    label : str
        Display name.
    controller, gains : str
        Controller name and gain source.
    n : int
        Grid points (wind cases).
    meets_3, meets_10 : int
        Grid points meeting 3 and 10 arcsec RMS.
    diverged : int
        Grid points where a seed diverged.
    paper_3, paper_n : int
        The paper's cases that are grid points: meeting 3 arcsec, and in all.
    up_to_3 : tuple of (float, str)
        At the gust rows nearest the paper's 2, 6, 10 m/s (gust amplitude, m/s): the largest
        mean speed up to which every point meets 3 arcsec, as table text.
    reach_3 : tuple of (float, str)
        The same in words.
    median_reduction : float or None
        Median of 100 (1 - RMS / RMS_P) over the grid, percent (None without P or a finite
        point).
    reduction_points : int
        Grid points where the reduction is finite (neither diverged).
    reason : str
        The most frequent divergence reason ("" when none diverged).
    """

    label: str
    controller: str
    gains: str
    n: int
    meets_3: int
    meets_10: int
    diverged: int
    paper_3: int
    paper_n: int
    up_to_3: tuple[tuple[float, str], ...]
    reach_3: tuple[tuple[float, str], ...]
    median_reduction: float | None
    reduction_points: int
    reason: str


def summarize(V: np.ndarray, A: np.ndarray, grids: list[_Grid]) -> list[ControllerSummary]:
    """One :class:`ControllerSummary` per grid controller (``V``, ``A``: axes, m/s)."""
    ref = _reference(grids)
    rows_3 = _paper_gusts(A)
    paper = _paper_on_grid(V, A)
    out = []
    for g in grids:
        ok3 = g.meets(REQUIREMENT_ARCSEC)
        env3 = envelope(ok3, V)
        red, n_red = None, 0
        if ref is not None and g is not ref:
            r = _reduction(g, ref)
            n_red = int(np.isfinite(r).sum())
            red = float(np.nanmedian(r)) if n_red else None
        out.append(
            ControllerSummary(
                label=g.display,
                controller=g.controller,
                gains=g.gains,
                n=len(V) * len(A),
                meets_3=int(ok3.sum()),
                meets_10=int(g.meets(10.0).sum()),
                diverged=int(g.diverged.sum()),
                paper_3=int(sum(ok3[i, j] for i, j in paper)),
                paper_n=len(paper),
                up_to_3=tuple((float(A[i]), _fmt_env(*env3[i])) for i in rows_3),
                reach_3=tuple((float(A[i]), _reach(env3[i], ok3[i], V)) for i in rows_3),
                median_reduction=red,
                reduction_points=n_red,
                reason=_common_reason(g.reasons),
            )
        )
    return out


def headline(doc: SweepDocument) -> tuple[list[str], list[ControllerSummary]]:
    """Headline sentences and the per-controller summary rows.

    Returns
    -------
    sentences : list of str
    rows : list of ControllerSummary
        One per grid controller, in the spec's order.
    """
    V, A, grids = _grids(doc)
    if not grids:
        return ["No wind grid in this sweep; see the parameter-sweep curves."], []
    rows = summarize(V, A, grids)
    ref = _reference(grids)
    sentences = [
        *_requirement_sentences(rows, V, A),
        *_paper_sentences(rows, V, A),
        *_reduction_sentences(rows, "P" if ref is None else ref.display),
        *_divergence_sentences(rows),
    ]
    return sentences, rows


def _cases(n: int) -> str:
    return "the one wind case" if n == 1 else f"the {n} wind cases"


def _requirement_sentences(
    rows: list[ControllerSummary], V: np.ndarray, A: np.ndarray
) -> list[str]:
    """Who meets 3 arcsec most, where it holds, and how often the others do."""
    n = rows[0].n
    top = max(r.meets_3 for r in rows)
    if top == 0:
        who = f"{rows[0].label} does not meet" if len(rows) == 1 else "No controller meets"
        return [
            f"{who} the 3 arcsec requirement anywhere on the grid ({_span(V)} m/s mean, "
            f"{_span(A)} m/s gusts)."
        ]
    best = max(rows, key=lambda r: (r.meets_3, r.meets_10))
    groups: dict[str, list[float]] = {}
    for a, txt in best.reach_3:
        groups.setdefault(txt, []).append(a)
    reach = "; ".join(
        f"{txt} with {' and '.join(f'{a:g}' for a in amps)} m/s gusts"
        for txt, amps in groups.items()
    )
    share = f"{top} of {_plural(n, 'wind case')} ({_pct(top, n)})"
    tied = [r.label for r in rows if r.meets_3 == top]
    if len(rows) == 1:
        first = f"{best.label} meets the 3 arcsec requirement at {share}; it holds {reach}."
    elif len(tied) == 1:
        first = (
            f"{best.label} meets the 3 arcsec requirement on the most of the grid: {share}; "
            f"it holds {reach}."
        )
    else:
        first = (
            f"{_and(tied)} meet the 3 arcsec requirement on the most of the grid: {share} "
            f"each; {best.label} holds it {reach}."
        )
    others = [r for r in rows if r is not best]
    if not others:
        return [first]
    counts = [
        f"{'none' if r.meets_3 == 0 else f'{r.meets_3} ({_pct(r.meets_3, n)})'} with {r.label}"
        for r in others
    ]
    return [first, f"Of {_cases(n)}, the others meet it at {_and(counts)}."]


def _paper_sentences(rows: list[ControllerSummary], V: np.ndarray, A: np.ndarray) -> list[str]:
    """3 arcsec at the paper's cases that are grid points, beside the paper's own finding."""
    on = [(v, a) for v, a in PAPER_POINTS if np.isclose(V, v).any() and np.isclose(A, a).any()]
    k = len(on)
    if k == 0:
        return []

    def pt(p: tuple[float, float]) -> str:
        return f"({p[0]:g}, {p[1]:g})"

    if k == len(PAPER_POINTS):
        where = "At the paper's nine cases"
    else:
        noun = "case" if k == 1 else "cases"
        where = f"At the paper's {noun} on this grid ({_and([pt(p) for p in on])}; {k} of nine)"
    misses = [p for p in PAPER_MISSES_3 if p in on]
    if not misses:
        theirs = "all"
    elif len(misses) == k:
        theirs = "none"
    else:
        theirs = "all but " + _and([pt(p) for p in misses])
    return [
        f"{where}, 3 arcsec is met by: "
        + "; ".join(f"{r.label} {r.paper_3} of {k}" for r in rows)
        + f" (the paper: P none, H-inf+LQR-DOB {theirs})."
    ]


def _reduction_sentences(rows: list[ControllerSummary], ref: str) -> list[str]:
    reds = [r for r in rows if r.median_reduction is not None]
    if not reds:
        return []

    def one(r: ControllerSummary) -> str:
        txt = f"{r.label} {r.median_reduction:.0f} %"
        if r.reduction_points < r.n:
            txt += f" (over the {_plural(r.reduction_points, 'point')} where neither diverged)"
        return txt

    return [
        f"Median RMS reduction against {ref} over the grid: "
        + "; ".join(one(r) for r in reds)
        + f" (the paper claims over {PAPER_CLAIM_REDUCTION_PCT:.0f} % for H-inf+LQR-DOB)."
    ]


def _divergence_sentences(rows: list[ControllerSummary]) -> list[str]:
    return [
        f"{r.label} diverged at {r.diverged} of {_plural(r.n, 'wind case')}"
        + (f" ({r.reason})" if r.reason else "")
        + ": hatched in the figures, never shown as a number."
        for r in rows
        if r.diverged
    ]
