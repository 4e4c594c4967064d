"""Gain sets of the DOB-CPC chain: the typed parameters and their TOML loader; no dynamics."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from lct_opt.io import resources
from lct_opt.io.errors import ConfigError
from lct_opt.io.toml import Fields, load_toml

DEFAULT_GAINS_FILE = resources.data_file("tuning", "default_gains")
"""The shipped default gain set: the paper's fixed values and documented starting values."""

TUNABLE = ("L1", "L2", "lam", "Q", "R", "k_b", "k_f", "delta_h")
"""Gain-set parameters a tuning spec may name."""

UNITS = {
    "K_p": "V/deg",
    "L1": "N m/rad",
    "L2": "N m s/rad",
    "lam": "s",
    "Q": "1/(N m)^2",
    "R": "1/V^2",
    "k_b": "1",
    "k_f": "1",
    "delta_h": "deg",
    "hysteresis": "deg",
    "smooth_eps": "deg",
}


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
        checks = [
            ("L2", self.L2 > 0, "TD-DOB needs L B_n > 0, i.e. L2 > 0 (N m s/rad)"),
            ("lam", self.lam > 0, "the DOB filter time constant must be > 0 s"),
            ("Q", self.Q > 0, "Q must be > 0"),
            ("R", self.R > 0, "R must be > 0"),
            ("delta_h", self.delta_h >= 0, "delta_h must be >= 0 deg"),
            ("hysteresis", self.hysteresis >= 0, "hysteresis must be >= 0 deg"),
            (
                "feedforward_gain",
                self.feedforward_gain in ("dc", "costate"),
                "feedforward_gain must be 'dc' or 'costate'",
            ),
        ]
        if self.K_p is not None:
            checks.append(("K_p", self.K_p > 0, "K_p must be > 0 V/deg"))
        for name, ok, msg in checks:
            if not ok:
                raise ValueError(f"{name}: {msg}")
        for name in ("L1", "L2", "lam", "Q", "R", "k_b", "k_f", "delta_h", "hysteresis"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")

    def replace(self, **changes: float | bool | str) -> GainSet:
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def as_dict(self) -> dict[str, float | bool | str | None]:
        return dataclasses.asdict(self)

    @property
    def dob_bandwidth(self) -> float:
        """Nominal DOB estimation bandwidth L2/J_A for the default J_A, rad/s."""
        return self.L2 / 160560.0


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
    values: dict[str, float | bool | str | None] = {}
    for f in dataclasses.fields(GainSet):
        if f.name == "bumpless":
            values[f.name] = tab.boolean(f.name, base.bumpless)
        elif f.name == "feedforward_gain":
            values[f.name] = tab.string(f.name, base.feedforward_gain, ("dc", "costate"))
        elif f.name == "K_p":
            values[f.name] = tab.number(f.name, positive=True) if f.name in tab.data else None
        else:
            default = getattr(base, f.name)
            values[f.name] = tab.number(f.name, default, unit=UNITS.get(f.name, ""))
    tab.reject_unknown()
    root.table("sources", required=False)
    root.reject_unknown()
    try:
        return GainSet(**values)  # type: ignore[arg-type]
    except ValueError as exc:
        name = str(exc).split(":", 1)[0]
        raise ConfigError(p, f"gains.{name}", str(exc), "correct the value") from exc
