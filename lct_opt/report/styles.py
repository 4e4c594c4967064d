"""Line colours, styles and markers of every figure: one look per controller and per label.

Owns the palette. Each of the four controllers has its colour; a second (third, ...) entry
of the same controller, such as a tuned or a robust gain set, gets a colour of its own, a
different line style and a different marker, so no two labels of one figure look alike.
Must not draw or compute.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

CONTROLLER_COLORS = {
    "p": "tab:gray",
    "hinf": "tab:blue",
    "p+lqrdob": "tab:orange",
    "hinf+lqrdob": "tab:red",
}
"""The colour of each controller's first (default-gain) entry."""

PALETTE = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
    "black",
    "gold",
)
"""Colours handed out in order to labels without a colour of their own."""

LINESTYLES = ("-", "--", "-.", ":")
"""Line styles, in the order a controller's entries receive them."""

MARKERS = ("o", "s", "D", "v", "P", "X", "*")
"""Markers, in the order a controller's entries receive them (no "^": the sweep's tolerance
figure uses it for "beyond the grid")."""


@dataclass(frozen=True)
class Style:
    """How one label is drawn.

    Attributes
    ----------
    color : str
        A Matplotlib colour.
    ls : str
        Line style.
    marker : str
        Marker.
    """

    color: str
    ls: str = "-"
    marker: str = "o"

    def line(self, **extra: Any) -> dict[str, Any]:
        """Keyword arguments of ``Axes.plot`` for a line in this style (no marker)."""
        return {"color": self.color, "ls": self.ls, **extra}

    def markers(self, **extra: Any) -> dict[str, Any]:
        """Keyword arguments of ``Axes.plot`` for a line with markers in this style."""
        return {"color": self.color, "ls": self.ls, "marker": self.marker, **extra}


def controller_styles(entries: Iterable[tuple[str, str]]) -> dict[str, Style]:
    """A distinct style per label.

    Parameters
    ----------
    entries : iterable of (label, controller)
        In the order they are drawn; a label seen twice keeps its first style.

    Returns
    -------
    dict
        Label to :class:`Style`. The first label of each controller takes the controller's
        colour (:data:`CONTROLLER_COLORS`), a solid line and a circle; each later label of
        the same controller takes the next colour not yet used, and the next line style and
        marker.
    """
    pairs = list(dict.fromkeys((lab, ctrl) for lab, ctrl in entries))
    used = {
        CONTROLLER_COLORS[c]
        for c in dict.fromkeys(ctrl for _, ctrl in pairs)
        if c in CONTROLLER_COLORS
    }
    spare = [c for c in PALETTE if c not in used]
    seen: dict[str, int] = {}
    out: dict[str, Style] = {}
    for label, ctrl in pairs:
        if label in out:
            continue
        k = seen.get(ctrl, 0)
        seen[ctrl] = k + 1
        if k == 0 and ctrl in CONTROLLER_COLORS:
            color = CONTROLLER_COLORS[ctrl]
        else:
            color = spare.pop(0) if spare else PALETTE[len(out) % len(PALETTE)]
        out[label] = Style(color, LINESTYLES[k % len(LINESTYLES)], MARKERS[k % len(MARKERS)])
    return out


def series_colors(labels: Sequence[str]) -> dict[str, str]:
    """A distinct palette colour per label, in order (beyond the palette they repeat)."""
    return {lab: PALETTE[k % len(PALETTE)] for k, lab in enumerate(dict.fromkeys(labels))}
