"""The sweep results read as wind grids: RMS per controller, pass masks, envelopes, wording.

Owns the reading of a :class:`SweepDocument` into arrays for the report, and the small
phrases every section shares. Must not simulate or draw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lct_opt.model.paper import CLAIMED_REDUCTION_PCT, RELAXED_ARCSEC, REQUIREMENT_ARCSEC
from lct_opt.report.compare import LABELS
from lct_opt.studies.sweep.keys import PAPER_POINTS
from lct_opt.studies.sweep.results import SweepDocument

LEVELS_ARCSEC = (REQUIREMENT_ARCSEC, RELAXED_ARCSEC)
"""Pointing levels of the tolerance tables, arcsec RMS: the requirement and a 10 arcsec mark."""

PAPER_CLAIM_REDUCTION_PCT = CLAIMED_REDUCTION_PCT
"""The paper's claimed RMS reduction of H-inf+LQR-DOB against P (seed §4.2), percent."""

PAPER_MISSES_3 = ((15.0, 10.0), (20.0, 6.0), (20.0, 10.0))
"""The paper's cases (mean speed, gust amplitude), m/s, where its H-inf+LQR-DOB misses
3 arcsec (seed §4.2: 15 m/s with 10 m/s gusts, 20 m/s with gusts above 6 m/s); P misses it
at all nine."""

FIGURE_DPI = 110
"""Resolution of the PNG figures, dots per inch."""


# ------------------------------------------------------------------------- the data


@dataclass(frozen=True)
class _Grid:
    """One controller entry on the wind grid (arrays are (n_gust, n_speed))."""

    label: str
    controller: str
    gains: str
    mean: np.ndarray  # arcsec, NaN where diverged or missing
    std: np.ndarray
    diverged: np.ndarray  # bool: any seed diverged
    present: np.ndarray  # bool: the cell is in the results
    reasons: tuple[str, ...]

    @property
    def display(self) -> str:
        return self.label if self.label != self.controller else _name(self.controller)

    def meets(self, level: float) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return self.present & ~self.diverged & (self.mean < level)


def _name(controller: str) -> str:
    return LABELS.get(controller, controller)


def _grids(doc: SweepDocument) -> tuple[np.ndarray, np.ndarray, list[_Grid]]:
    """Grid axes (m/s) and one :class:`_Grid` per controller entry, in the spec's order."""
    V = np.array(doc.axes.mean_speed, dtype=float)
    A = np.array(doc.axes.gust_amplitude, dtype=float)
    iv = {float(v): j for j, v in enumerate(V)}
    ia = {float(a): i for i, a in enumerate(A)}
    out = []
    for ent in doc.controllers:
        shape = (len(A), len(V))
        mean, std = np.full(shape, np.nan), np.full(shape, np.nan)
        div, present = np.zeros(shape, bool), np.zeros(shape, bool)
        reasons: list[str] = []
        for c in doc.cells:
            if c.kind != "grid" or c.label != ent.label:
                continue
            i, j = ia[float(c.gust_amplitude)], iv[float(c.mean_speed)]
            present[i, j] = True
            div[i, j] = c.n_diverged > 0
            if c.mean_rms_arcsec is not None:
                mean[i, j] = c.mean_rms_arcsec
                std[i, j] = c.std_rms_arcsec
            if c.reason:
                reasons.append(c.reason)
        out.append(
            _Grid(ent.label, ent.controller, ent.gains, mean, std, div, present, tuple(reasons))
        )
    return V, A, out


def _reference(grids: list[_Grid]) -> _Grid | None:
    """The P entry that reductions are measured against (the first one)."""
    return next((g for g in grids if g.controller == "p"), None)


def _reduction(g: _Grid, ref: _Grid) -> np.ndarray:
    """100 (1 - RMS / RMS_P) per grid point, percent; NaN where either diverged."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return 100.0 * (1.0 - g.mean / ref.mean)


def envelope(ok: np.ndarray, values: np.ndarray) -> list[tuple[float | None, bool]]:
    """Per row, the largest value up to which every point of the row meets the level.

    Parameters
    ----------
    ok : ndarray of bool, (n_rows, n_values)
        Point meets the level.
    values : ndarray, (n_values,)
        Increasing axis values (m/s).

    Returns
    -------
    list of (value or None, at_edge)
        None when even the first value fails; ``at_edge`` when the whole row meets (the
        true limit is beyond the grid).
    """
    out: list[tuple[float | None, bool]] = []
    for row in ok:
        if not row[0]:
            out.append((None, False))
            continue
        bad = np.flatnonzero(~row)
        if bad.size == 0:
            out.append((float(values[-1]), True))
        else:
            out.append((float(values[bad[0] - 1]), False))
    return out


def _fmt_env(v: float | None, edge: bool) -> str:
    if v is None:
        return "none"
    return f"≥ {v:g}" if edge else f"{v:g}"


def _common_reason(reasons: tuple[str, ...]) -> str:
    """The most frequent divergence reason, with numbers in brackets dropped."""
    if not reasons:
        return ""
    stems = [r.split(" (")[0] for r in reasons]
    return max(sorted(set(stems)), key=stems.count)


def _nearest_index(values: np.ndarray, x: float) -> int:
    return int(np.argmin(np.abs(values - x)))


def _paper_gusts(A: np.ndarray) -> list[int]:
    """Grid rows nearest the paper's gust amplitudes 2, 6, 10 m/s (distinct)."""
    idx: list[int] = []
    for a in (2.0, 6.0, 10.0):
        i = _nearest_index(A, a)
        if i not in idx:
            idx.append(i)
    return idx


# ------------------------------------------------------------------------- wording


def _pct(n: int, d: int) -> str:
    return f"{100.0 * n / d:.0f} %" if d else "—"


def _span(values: np.ndarray) -> str:
    """``"5–25"`` for an axis, or ``"15"`` when it has one value (m/s, unit left out)."""
    lo, hi = float(values[0]), float(values[-1])
    return f"{lo:g}" if lo == hi else f"{lo:g}–{hi:g}"


def _plural(n: int, noun: str, nouns: str | None = None) -> str:
    """``"1 seed"``, ``"8 seeds"``."""
    return f"{n} {noun if n == 1 else (nouns or noun + 's')}"


def _and(items: list[str]) -> str:
    """``"a"``, ``"a and b"``, ``"a, b and c"``."""
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _paper_on_grid(V: np.ndarray, A: np.ndarray) -> list[tuple[int, int]]:
    """(row, column) of the paper's nine cases that are grid points."""
    out = []
    for v, a in PAPER_POINTS:
        j, i = np.flatnonzero(np.isclose(V, v)), np.flatnonzero(np.isclose(A, a))
        if j.size and i.size:
            out.append((int(i[0]), int(j[0])))
    return out


def _reach(env: tuple[float | None, bool], row_ok: np.ndarray, V: np.ndarray) -> str:
    """Where along the mean speeds one gust row meets a level, in words."""
    v, edge = env
    if v is None:
        k = int(row_ok.sum())
        if k == 0:
            return "nowhere"
        return f"at {k} of {len(V)} mean speeds but not at {V[0]:g} m/s mean"
    if not edge:
        return f"up to {v:g} m/s mean"
    return "at every mean speed on the grid" if len(V) > 1 else f"at {v:g} m/s mean"
