"""The parameters of a DOB-CPC gain set, declared once: name, unit, sign, role in the loop.

Owns the one table every other list of gain parameters derives from (tunable names, units,
positivity, which enter the compiled loop directly, which move the switch, which a sweep may
vary). Must not hold values: defaults live in :class:`lct_opt.controllers.gains.GainSet`.
"""

from __future__ import annotations

from dataclasses import dataclass

ENTERS = ("loop", "riccati", "flag", "option")
"""How a parameter reaches the simulation: ``loop``, as an entry of the compiled loop's scalar
vector (its gradient comes straight from the adjoint); ``riccati``, through the LQR-DOB
Riccati equation (its gradient by the implicit function theorem); ``flag``, a switch of the
loop's logic; ``option``, a choice that changes which gains are computed."""


@dataclass(frozen=True)
class GainParameter:
    """One parameter of the DOB-CPC chain.

    Attributes
    ----------
    name : str
        Field name in :class:`~lct_opt.controllers.gains.GainSet` and in every file.
    unit : str
        Physical unit of its value.
    description : str
        What it is, with the paper's equation.
    numeric : bool
        A real number (a sweep may vary it; files carry it with its unit).
    positive : bool
        Must be > 0 (and is searched on a log scale by default).
    tunable : bool
        A tuning spec may name it.
    enters : str
        One of :data:`ENTERS`.
    moves_switch : bool
        Changing it moves the switch time of the switching policy, so a gradient through it
        needs the smoothed switch.
    plausible : tuple of float
        The range a value may take, in ``unit`` (numeric parameters): wide enough for any
        drive, narrow enough to catch a unit or exponent slip such as 1e300.
    """

    name: str
    unit: str
    description: str
    numeric: bool = True
    positive: bool = False
    tunable: bool = True
    enters: str = "loop"
    moves_switch: bool = False
    plausible: tuple[float, float] = (-1e15, 1e15)

    def __post_init__(self) -> None:
        if self.enters not in ENTERS:
            raise ValueError(f"{self.name}: enters must be one of {ENTERS}")


GAIN_PARAMETERS = (
    GainParameter(
        "K_p",
        "V/deg",
        "gain of the existing proportional controller (seed §4.1)",
        positive=True,
        tunable=False,
        plausible=(1e-6, 1e6),
    ),
    GainParameter("L1", "N m/rad", "TD-DOB gain on the angle, L = [L1, L2] (seed Eq. 19-20)"),
    GainParameter(
        "L2",
        "N m s/rad",
        "TD-DOB gain on the rate; L2/J_A is the estimation bandwidth in rad/s (seed Eq. 19-20)",
        positive=True,
        plausible=(1e-6, 1e15),
    ),
    GainParameter(
        "lam",
        "s",
        "time constant of the DOB output filter (seed Eq. 23-24)",
        positive=True,
        plausible=(1e-9, 1e3),
    ),
    GainParameter(
        "Q",
        "1/(N m)^2",
        "LQR-DOB weight on the torque tracking error (seed Eq. 27)",
        positive=True,
        enters="riccati",
        plausible=(1e-12, 1e15),
    ),
    GainParameter(
        "R",
        "1/V^2",
        "LQR-DOB weight on the feedforward command (seed Eq. 27)",
        positive=True,
        enters="riccati",
        plausible=(1e-12, 1e15),
    ),
    GainParameter(
        "k_b",
        "1",
        "switching-policy weight of the feedback signal (seed Eq. 34)",
        plausible=(-1e3, 1e3),
    ),
    GainParameter(
        "k_f",
        "1",
        "switching-policy weight of the feedforward signal (seed Eq. 34)",
        plausible=(-1e3, 1e3),
    ),
    GainParameter(
        "delta_h",
        "deg",
        "switching threshold on |e| (seed Eq. 34)",
        moves_switch=True,
        plausible=(0.0, 360.0),
    ),
    GainParameter(
        "hysteresis",
        "deg",
        "extra band that keeps fine tracking on once it starts",
        tunable=False,
        moves_switch=True,
        plausible=(0.0, 360.0),
    ),
    GainParameter(
        "bumpless",
        "flag",
        "set the feedback state at the switch so u continues u_p",
        numeric=False,
        tunable=False,
        enters="flag",
    ),
    GainParameter(
        "feedforward_gain",
        "choice",
        "'dc' (exact steady tracking) or 'costate' (the LQ tracker's gain)",
        numeric=False,
        tunable=False,
        enters="option",
    ),
)
"""Every field of a gain set, in the order of :class:`~lct_opt.controllers.gains.GainSet`."""

BY_NAME = {p.name: p for p in GAIN_PARAMETERS}
"""Parameter by name."""

UNITS = {p.name: p.unit for p in GAIN_PARAMETERS}
"""Unit of every gain-set field."""

TUNABLE = tuple(p.name for p in GAIN_PARAMETERS if p.tunable)
"""Names a tuning spec may list."""

POSITIVE = tuple(p.name for p in GAIN_PARAMETERS if p.positive)
"""Names that must be > 0."""

PLAUSIBLE = {p.name: p.plausible for p in GAIN_PARAMETERS if p.numeric}
"""Plausible range of every numeric parameter, in its unit."""

NUMERIC = tuple(p.name for p in GAIN_PARAMETERS if p.numeric)
"""Real-valued names: the axes a parameter sweep may vary."""

IN_LOOP = tuple(p.name for p in GAIN_PARAMETERS if p.enters == "loop")
"""Names that are entries of the compiled loop's scalar vector."""

THROUGH_RICCATI = tuple(p.name for p in GAIN_PARAMETERS if p.enters == "riccati")
"""Names that reach the loop through the LQR-DOB gains."""

MOVES_SWITCH = tuple(p.name for p in GAIN_PARAMETERS if p.moves_switch)
"""Names whose change moves the switch time."""


def unit(name: str) -> str:
    """Unit of a gain-set field, or ``""`` for a name that is not one."""
    p = BY_NAME.get(name)
    return p.unit if p is not None else ""
