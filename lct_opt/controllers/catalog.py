"""The four controllers of the paper's Table 2, enumerated once, with what each contains.

Owns the controller names and their parts (feedback law, feedforward, switching policy).
Must not build blocks or loops.
"""

from __future__ import annotations

from enum import StrEnum


class Controller(StrEnum):
    """A controller of the paper's Table 2 (seed §4.1); its value is the command-line name."""

    P = "p"
    HINF = "hinf"
    P_LQRDOB = "p+lqrdob"
    HINF_LQRDOB = "hinf+lqrdob"

    @property
    def label(self) -> str:
        """The name in tables and figures, as the paper writes it."""
        return _LABELS[self]

    @property
    def uses_hinf(self) -> bool:
        """Whether the feedback law is the H-inf controller (else the proportional law)."""
        return self in (Controller.HINF, Controller.HINF_LQRDOB)

    @property
    def feedforward(self) -> bool:
        """Whether the TD-DOB and the LQR-DOB feedforward are in the loop."""
        return self in (Controller.P_LQRDOB, Controller.HINF_LQRDOB)

    @property
    def switching(self) -> bool:
        """Whether the switching policy (Eq. 34) runs P in the transient; P alone has none."""
        return self is not Controller.P


_LABELS = {
    Controller.P: "P",
    Controller.HINF: "H-inf",
    Controller.P_LQRDOB: "P+LQR-DOB",
    Controller.HINF_LQRDOB: "H-inf+LQR-DOB",
}

CONTROLLER_NAMES = tuple(c.value for c in Controller)
"""The four names, in the paper's order: ``p``, ``hinf``, ``p+lqrdob``, ``hinf+lqrdob``."""


def label(name: str) -> str:
    """Display label of a controller name, or the name itself when it is not one of the four."""
    try:
        return Controller(name).label
    except ValueError:
        return name
