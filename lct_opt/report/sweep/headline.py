"""The sweep report's headline sentences, right on any grid.

Owns the wording of the findings. Must not compute new numbers or draw.
"""

from __future__ import annotations

import numpy as np

from lct_opt.report.sweep.grids import (
    PAPER_CLAIM_REDUCTION_PCT,
    _common_reason,
    _fmt_env,
    _grids,
    _paper_gusts,
    _paper_on_grid,
    _pct,
    _reach,
    _reduction,
    _reference,
    envelope,
)


def headline(doc: dict) -> tuple[list[str], list[dict]]:
    """Headline sentences and the per-controller summary rows.

    Returns
    -------
    sentences : list of str
    rows : list of dict
        One per grid controller: ``label``, ``gains``, ``n``, ``meets_3``, ``meets_10``,
        ``diverged``, ``paper_3`` (paper cases meeting 3 arcsec, of ``paper_n``),
        ``up_to_3`` ((gust, text) at the paper's gust levels), ``median_reduction``,
        ``reason``.
    """
    V, A, grids = _grids(doc)
    sentences: list[str] = []
    rows: list[dict] = []
    if not grids:
        return ["No wind grid in this sweep; see the parameter-sweep curves."], rows
    n = len(V) * len(A)
    ref = _reference(grids)
    prow = _paper_gusts(A)
    paper = _paper_on_grid(V, A)
    for g in grids:
        ok3 = g.meets(3.0)
        env3 = envelope(ok3, V)
        red = None
        if ref is not None and g is not ref:
            r = _reduction(g, ref)
            red = float(np.nanmedian(r)) if np.isfinite(r).any() else None
        rows.append(
            {
                "label": g.display,
                "controller": g.controller,
                "gains": g.gains,
                "n": n,
                "meets_3": int(ok3.sum()),
                "meets_10": int(g.meets(10.0).sum()),
                "diverged": int(g.diverged.sum()),
                "paper_3": int(sum(ok3[i, j] for i, j in paper)),
                "paper_n": len(paper),
                "up_to_3": [(float(A[i]), _fmt_env(*env3[i])) for i in prow],
                "reach_3": [(float(A[i]), _reach(env3[i])) for i in prow],
                "median_reduction": red,
                "reason": _common_reason(g.reasons),
            }
        )
    best = max(rows, key=lambda r: (r["meets_3"], r["meets_10"]))
    if best["meets_3"] == 0:
        sentences.append(
            f"No controller meets the 3 arcsec requirement anywhere on the grid "
            f"({V[0]:g}–{V[-1]:g} m/s mean, {A[0]:g}–{A[-1]:g} m/s gusts)."
        )
    else:
        groups: dict[str, list[float]] = {}
        for a, txt in best["reach_3"]:
            groups.setdefault(txt, []).append(a)
        reach = "; ".join(
            f"{txt} with {' and '.join(f'{a:g}' for a in amps)} m/s gusts"
            for txt, amps in groups.items()
        )
        sentences.append(
            f"{best['label']} meets the 3 arcsec requirement on the most of the grid: "
            f"{best['meets_3']} of {n} wind cases ({_pct(best['meets_3'], n)}); it holds "
            f"{reach}."
        )
    others = [r for r in rows if r is not best]
    if others:
        sentences.append(
            "The others meet it at "
            + "; ".join(f"{r['label']} {r['meets_3']} ({_pct(r['meets_3'], n)})" for r in others)
            + f" of the {n} cases."
        )
    if paper:
        sentences.append(
            "At the paper's nine cases, 3 arcsec is met by: "
            + "; ".join(f"{r['label']} {r['paper_3']} of {r['paper_n']}" for r in rows)
            + " (the paper: P none, H-inf+LQR-DOB all but (15, 10), (20, 6) and (20, 10))."
        )
    reds = [r for r in rows if r["median_reduction"] is not None]
    if reds:
        sentences.append(
            "Median RMS reduction against P over the grid: "
            + "; ".join(f"{r['label']} {r['median_reduction']:.0f} %" for r in reds)
            + f" (the paper claims over {PAPER_CLAIM_REDUCTION_PCT:.0f} % for H-inf+LQR-DOB)."
        )
    for r in rows:
        if r["diverged"]:
            sentences.append(
                f"{r['label']} diverged at {r['diverged']} of {n} wind cases"
                + (f" ({r['reason']})" if r["reason"] else "")
                + ": hatched in the figures, never shown as a number."
            )
    return sentences, rows
