"""Gain sets of the DOB-CPC chain: the typed parameters and their TOML loader; no dynamics."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lct_opt.controllers.parameters import BY_NAME, NUMERIC, PLAUSIBLE, POSITIVE, UNITS
from lct_opt.io import resources
from lct_opt.io.errors import ConfigError
from lct_opt.io.toml import Fields, load_toml

DEFAULT_GAINS_FILE = resources.data_file("tuning", "default_gains")
"""The shipped default gain set: the paper's fixed values and documented starting values."""

FEEDFORWARD_GAINS = ("dc", "costate")
"""The two LQR-DOB reference gains (see :attr:`GainSet.feedforward_gain`)."""


@dataclass(frozen=True)
class GainSet:
    """Parameters of the DOB-CPC chain (seed §3, §4.2).

    Attributes
    ----------
    K_p : float or None
        Proportional gain, V/deg; None takes the model file's K_p.
    L1, L2 : float
        TD-DOB gain L = [L1, L2] (seed Eq. 19-20), N m/rad and N m s/rad. The estimate
        obeys d(d_hat)/dt = (L2/J_A)(T_d - d_hat), so L2 > 0 sets the estimation bandwidth
        L2/J_A in rad/s. L1 cancels out of the ideal continuous-time estimate.
    lam : float
        Time constant of the DOB output filter T_do = d_hat/(lam s + 1), s (seed Eq. 23-24,
        read as a time constant; see the model spec).
    Q : float
        LQR-DOB weight on the torque tracking error, 1/(N m)^2 (seed Eq. 27, 31).
    R : float
        LQR-DOB weight on the feedforward command, 1/V^2. K1 depends on Q/R only.
    k_b, k_f : float
        CSP weights of the feedback and feedforward signals (seed Eq. 34), 1.
    delta_h : float
        CSP threshold on |e|, deg (seed Eq. 34).
    hysteresis : float
        Extra band, deg: once fine tracking starts it continues while |e| <= delta_h +
        hysteresis. 0 reproduces Eq. 34 (memoryless).
    bumpless : bool
        At the switch, set the feedback controller's state so its output continues u_p.
    feedforward_gain : str
        ``"dc"``: K_r makes the internal actuator model track a constant reference with zero
        steady-state error; ``"costate"``: the LQ-tracker gain
        -R^-1 B_g^T (A_g - B_g K1)^-T C_g^T Q of the model spec, whose steady-state tracking
        ratio is q/(1+q), q = (Q/R) G(0)^2.
    """

    K_p: float | None = None
    L1: float = 0.0
    L2: float = 321120.0
    lam: float = 0.002
    Q: float = 15.0
    R: float = 1e5
    k_b: float = 1.0
    k_f: float = 1.0
    delta_h: float = 0.1
    hysteresis: float = 0.0
    bumpless: bool = False
    feedforward_gain: str = "dc"

    def __post_init__(self) -> None:
        for name in NUMERIC:
            v = getattr(self, name)
            if v is None and name == "K_p":
                continue
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"{name}: expected a number ({UNITS[name]}), got {v!r}")
            if not math.isfinite(v):
                raise ValueError(f"{name}: must be finite, got {v}")
            if name in POSITIVE and v <= 0:
                raise ValueError(f"{name}: must be > 0 ({BY_NAME[name].description}), got {v}")
            lo, hi = PLAUSIBLE[name]
            if not lo <= v <= hi:
                raise ValueError(
                    f"{name}: {v:g} {UNITS[name]} is outside the plausible range "
                    f"[{lo:g}, {hi:g}]; check the unit and the exponent"
                )
        for name in ("delta_h", "hysteresis"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0 deg, got {getattr(self, name)}")
        if not isinstance(self.bumpless, bool):
            raise ValueError(f"bumpless: expected true or false, got {self.bumpless!r}")
        if self.feedforward_gain not in FEEDFORWARD_GAINS:
            raise ValueError(
                f"feedforward_gain: must be one of {FEEDFORWARD_GAINS}, "
                f"got {self.feedforward_gain!r}"
            )

    def replace(self, **changes: Any) -> GainSet:
        """A copy with the named fields changed (each checked as in construction)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float | bool | str | None]:
        return dataclasses.asdict(self)

    def dob_bandwidth(self, J_A: float) -> float:
        """Nominal DOB estimation bandwidth L2/J_A, rad/s, for an antenna inertia J_A (kg m^2)."""
        return self.L2 / J_A


def load_gains(path: str | Path | None = None) -> GainSet:
    """Load a gain set from TOML (``[gains]`` table, one number per parameter).

    Parameters
    ----------
    path : str or Path, optional
        A TOML file or the name of a shipped one; the shipped ``default_gains`` when
        omitted.
    """
    p = DEFAULT_GAINS_FILE if path is None else resources.resolve(path, "tuning", "gain set")
    root = Fields(load_toml(p), p)
    tab = root.table("gains")
    base = GainSet()
    values: dict[str, Any] = {}  # each value read and checked by the reader for its field
    for f in dataclasses.fields(GainSet):
        if f.name == "bumpless":
            values[f.name] = tab.boolean(f.name, base.bumpless)
        elif f.name == "feedforward_gain":
            values[f.name] = tab.string(f.name, base.feedforward_gain, FEEDFORWARD_GAINS)
        elif f.name == "K_p":
            values[f.name] = tab.number(f.name, positive=True) if f.name in tab.data else None
        else:
            default = getattr(base, f.name)
            values[f.name] = tab.number(f.name, default, unit=UNITS[f.name])
    tab.reject_unknown()
    root.table("sources", required=False)
    root.reject_unknown()
    try:
        return GainSet(**values)
    except ValueError as exc:
        name = str(exc).split(":", 1)[0]
        raise ConfigError(p, f"gains.{name}", str(exc), "correct the value") from exc
