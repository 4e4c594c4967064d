"""The model data file: typed parameters with their sources; no dynamics, no numerics."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from lct_opt.io import resources
from lct_opt.io.toml import Fields, load_toml

DEFAULT_MODEL_FILE = resources.data_file("model", "lct_azimuth")
"""The shipped default reconstruction of the LCT azimuth axis."""

DEFAULT_CALIBRATION_FILE = resources.data_file("model", "calibration")
"""The shipped calibration of the wind constants, applied to the shipped model by default.
It is package data: nothing writes it at run time (``lct-opt calibrate`` writes to ``--out``)."""

CALIBRATION_ENV = "LCT_OPT_CALIBRATION"
"""Environment variable naming a calibration file to apply instead of the shipped one."""

PLAUSIBLE: dict[str, tuple[float, float]] = {
    "J_A": (1.0, 1e10),  # kg m^2: a 1 m dish to beyond the largest steerable antennas
    "D1": (0.0, 1e12),  # N m s/rad
    "K_RDC": (1e3, 1e13),  # N m/rad
    "f2": (0.1, 1000.0),  # Hz: structural modes of a dish
    "zeta2": (1e-5, 1.0),  # 1: lightly damped up to critically damped
    "N": (1.0, 1e6),  # motor rad per antenna rad
    "J_m": (1e-6, 1e3),  # kg m^2
    "D_m": (0.0, 1e3),  # N m s/rad
    "K_DCM": (1e-4, 1e4),  # N m/A
    "K_b": (1e-4, 1e4),  # V s/rad
    "R_a": (1e-4, 1e4),  # ohm
    "L_a": (1e-7, 10.0),  # H
    "K_amp": (1e-3, 1e4),  # V/V
    "U_COM": (1e-2, 1e4),  # V
    "K_p": (1e-6, 1e6),  # V/deg
    "kappa": (1e-4, 0.1),  # 1: surface drag coefficient
    "L_u": (1.0, 1e5),  # m
    "rho": (0.1, 2.0),  # kg/m^3: air from 15 km altitude to a cold sea level
    "area": (1e-2, 1e5),  # m^2
    "arm": (1e-2, 1e3),  # m
    "C_M": (1e-4, 10.0),  # 1
}
"""Physical plausibility range of every model-file parameter, in its unit: wide enough for any
telescope azimuth drive, narrow enough to catch a unit or exponent slip (``J_A = 1e-300``). An
entry of a model file may state its own range with ``plausible = [lo, hi]``."""


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the 7-state azimuth model (SI units).

    Attributes
    ----------
    J_A : float
        Antenna inertia about azimuth, kg m^2.
    D1 : float
        Rigid-body viscous damping, N m s/rad.
    K_RDC : float
        Reducer stiffness, N m/rad.
    f2 : float
        Reflector (main structural) mode frequency, Hz.
    zeta2 : float
        Reflector mode damping ratio, 1.
    N : float
        Gear ratio, motor rad per antenna rad.
    J_m : float
        Motor inertia (both motors), kg m^2.
    D_m : float
        Motor viscous damping, N m s/rad.
    K_DCM : float
        Motor torque constant (both motors), N m/A.
    K_b : float
        Back-EMF constant, V s/rad.
    R_a : float
        Armature resistance, ohm.
    L_a : float
        Armature inductance, H.
    K_amp : float
        Amplifier gain, V/V.
    U_COM : float
        Command voltage limit, V.
    """

    J_A: float
    D1: float
    K_RDC: float
    f2: float
    zeta2: float
    N: float
    J_m: float
    D_m: float
    K_DCM: float
    K_b: float
    R_a: float
    L_a: float
    K_amp: float
    U_COM: float

    @property
    def omega2(self) -> float:
        """Reflector mode angular frequency 2 pi f2, rad/s (seed Eq. 8)."""
        return 2.0 * math.pi * self.f2

    @property
    def K2(self) -> float:
        """Reflector mode stiffness J_A omega2^2, N m/rad (seed Eq. 7)."""
        return self.J_A * self.omega2**2

    @property
    def D2(self) -> float:
        """Reflector mode damping 2 zeta2 sqrt(K2 J_A), N m s/rad (seed Eq. 6)."""
        return 2.0 * self.zeta2 * math.sqrt(self.K2 * self.J_A)

    @property
    def hash(self) -> str:
        """SHA-256 of the values: the identity of the plant a controller is designed for."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()

    def replace(self, **changes: float) -> PlantParams:
        """Return a copy with some parameters changed."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class WindParams:
    """Constants of the wind model.

    Attributes
    ----------
    kappa : float
        Surface drag coefficient of the Davenport spectrum, 1.
    L_u : float
        Davenport length scale, m.
    rho : float
        Air density, kg/m^3.
    area : float
        Wind area of the dish, m^2.
    arm : float
        Moment arm, m.
    C_M : float
        Azimuth moment coefficient, 1.
    k_T_override : float or None
        Calibrated wind-to-torque factor, N m s^2/m^2; replaces the physical one when set.
    admittance : str
        Aerodynamic admittance applied to the gust before the quasi-steady law: ``none``,
        ``davenport`` (the square-plate form of :mod:`lct_opt.model.wind.admittance`) or
        ``rational`` (``admittance_poles_hz`` / ``admittance_zeros_hz``).
    admittance_poles_hz, admittance_zeros_hz : tuple of float
        Corner frequencies of a ``rational`` admittance, Hz (one zero fewer than poles).
    admittance_area_override : float or None
        Calibrated area of the admittance, m^2; ``area`` when None.
    """

    kappa: float
    L_u: float
    rho: float
    area: float
    arm: float
    C_M: float
    k_T_override: float | None = None
    admittance: str = "none"
    admittance_poles_hz: tuple[float, ...] = ()
    admittance_zeros_hz: tuple[float, ...] = ()
    admittance_area_override: float | None = None

    @property
    def k_T_physical(self) -> float:
        """Physical factor 1/2 rho A D C_M, N m s^2/m^2."""
        return 0.5 * self.rho * self.area * self.arm * self.C_M

    @property
    def k_T(self) -> float:
        """Factor in T_d = k_T v|v|, N m s^2/m^2 (the calibrated one when present)."""
        return self.k_T_physical if self.k_T_override is None else self.k_T_override

    @property
    def admittance_area(self) -> float:
        """Area of the aerodynamic admittance, m^2 (the calibrated one when present)."""
        return self.area if self.admittance_area_override is None else self.admittance_area_override


@dataclass(frozen=True)
class ModelData:
    """Everything read from a model data file (and its calibration overlay).

    Attributes
    ----------
    plant : PlantParams
        The plant.
    K_p : float
        Gain of the existing proportional controller, V/deg.
    wind : WindParams
        Wind constants.
    sources : dict
        Parameter name to its source string.
    path : Path or None
        The model file.
    calibration_path : Path or None
        The overlay applied, if any.
    uncalibrated_wind : WindParams or None
        The model file's own wind constants, when a calibration replaced some of them.
    """

    plant: PlantParams
    K_p: float
    wind: WindParams
    sources: dict[str, str] = field(default_factory=dict, compare=False)
    path: Path | None = field(default=None, compare=False)
    calibration_path: Path | None = field(default=None, compare=False)
    uncalibrated_wind: WindParams | None = field(default=None, compare=False)

    @property
    def hash(self) -> str:
        """SHA-256 of the parameter values (not the file's comments): the model identity."""
        return _values_hash(self.plant, self.K_p, self.wind)

    @property
    def base_hash(self) -> str:
        """SHA-256 of the model file's values alone, without any calibration."""
        return _values_hash(self.plant, self.K_p, self.uncalibrated_wind or self.wind)

    @property
    def calibration_hash(self) -> str | None:
        """SHA-256 of the calibrated constants applied (None without a calibration)."""
        if self.uncalibrated_wind is None:
            return None
        vals = {
            "k_T": self.wind.k_T_override,
            "L_u": self.wind.L_u,
            "admittance_area": self.wind.admittance_area_override,
        }
        blob = json.dumps(vals, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def replace(self, **changes: Any) -> ModelData:
        return dataclasses.replace(self, **changes)


def _values_hash(plant: PlantParams, K_p: float, wind: WindParams) -> str:
    payload = {"plant": plant.as_dict(), "K_p": K_p, "wind": dataclasses.asdict(wind)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _plausible_range(entry: Fields, name: str) -> tuple[float, float]:
    """The entry's own ``plausible = [lo, hi]``, else :data:`PLAUSIBLE`."""
    entry._used.add("plausible")
    if "plausible" not in entry.data:
        return PLAUSIBLE.get(name, (-math.inf, math.inf))
    rng = entry.data["plausible"]
    ok = (
        isinstance(rng, list)
        and len(rng) == 2
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in rng)
        and all(math.isfinite(x) for x in rng)
        and rng[0] <= rng[1]
    )
    if not ok:
        raise entry.error("plausible", f"expected [lower, upper], got {rng!r}", "write [lo, hi]")
    return float(rng[0]), float(rng[1])


def _read_value(entry: Fields, name: str) -> float:
    """An entry's ``value``: a finite number (> 0 but for D_m) inside its plausible range."""
    v = entry.number("value", positive=name not in ("D_m",), nonneg=True)
    lo, hi = _plausible_range(entry, name)
    if not lo <= v <= hi:
        raise entry.error(
            "value",
            f"{v:g} is outside the plausible range [{lo:g}, {hi:g}] of {name}",
            "check the unit and the exponent, or state the entry's own "
            "plausible = [lo, hi] if the value is right",
        )
    return v


def _read_group(tab: Fields, names: list[str], sources: dict[str, str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for name in names:
        entry = tab.table(name)
        out[name] = _read_value(entry, name)
        entry.string("unit", default="")
        src = entry.string("source")
        if not src.strip():
            raise entry.error("source", "empty", "say where the value comes from")
        sources[name] = src
        entry.reject_unknown()
    tab.reject_unknown()
    return out


def _read_admittance(wind: Fields, sources: dict[str, str]) -> dict[str, Any]:
    """The optional ``[wind.admittance]`` table: kind, source, and a rational filter's corners."""
    from lct_opt.model.wind.admittance import ADMITTANCE_KINDS

    if "admittance" not in wind.data:
        wind._used.add("admittance")
        return {}
    tab = wind.table("admittance")
    kind = tab.string("kind", choices=ADMITTANCE_KINDS)
    src = tab.string("source")
    if not src.strip():
        raise tab.error("source", "empty", "say where the admittance comes from")
    sources["admittance"] = src
    out: dict[str, Any] = {"admittance": kind}
    if kind == "rational":
        for key in ("poles_hz", "zeros_hz"):
            raw = tab.data.get(key)
            tab._used.add(key)
            if not isinstance(raw, list):
                raw = [raw]
            ok = bool(raw) and all(
                isinstance(v, int | float)
                and not isinstance(v, bool)
                and math.isfinite(v)
                and v > 0
                for v in raw
            )
            if not ok:
                raise tab.error(
                    key,
                    f"expected a list of corner frequencies > 0 Hz, got {raw!r}",
                    f"write e.g. {key} = [1.0, 5.0]",
                )
            out[f"admittance_{key}"] = tuple(float(v) for v in raw)
        if len(out["admittance_zeros_hz"]) != len(out["admittance_poles_hz"]) - 1:
            raise tab.error(
                "zeros_hz",
                "needs exactly one zero fewer than poles",
                "add or remove a corner frequency",
            )
    tab.reject_unknown()
    return out


def load_model(
    path: str | Path | None = None,
    calibration: str | Path | None | bool = True,
) -> ModelData:
    """Load a model data file.

    Parameters
    ----------
    path : str or Path, optional
        The model file; the shipped default when omitted.
    calibration : path, bool
        ``True`` applies the file named by ``$LCT_OPT_CALIBRATION`` when set, else the
        shipped calibration when the model is the shipped one; ``False`` or ``None`` applies
        none; a path applies that calibration file.

    Returns
    -------
    ModelData
    """
    p = DEFAULT_MODEL_FILE if path is None else resources.resolve(path, "model", "model file")
    root = Fields(load_toml(p), p)
    meta = root.table("meta")
    meta.string("name")
    schema = meta.integer("schema")
    if schema != 1:
        raise meta.error("schema", f"unsupported schema {schema}", "use schema = 1")
    meta.reject_unknown()
    sources: dict[str, str] = {}
    plant_names = [f.name for f in fields(PlantParams)]
    plant = PlantParams(**_read_group(root.table("plant"), plant_names, sources))
    ctrl = _read_group(root.table("controller"), ["K_p"], sources)
    wind_tab = root.table("wind")
    admittance = _read_admittance(wind_tab, sources)
    wind_names = [f.name for f in fields(WindParams) if f.init and f.default is dataclasses.MISSING]
    values: dict[str, Any] = {**_read_group(wind_tab, wind_names, sources), **admittance}
    wind = WindParams(**values)
    root.reject_unknown()
    model = ModelData(plant=plant, K_p=ctrl["K_p"], wind=wind, sources=sources, path=p)

    cal: Path | None
    if calibration is True:
        env = os.environ.get(CALIBRATION_ENV)
        if env:
            cal = Path(env)
        elif path is None and DEFAULT_CALIBRATION_FILE.exists():
            cal = DEFAULT_CALIBRATION_FILE
        else:
            cal = None
    elif calibration is False or calibration is None:
        cal = None
    else:
        cal = Path(calibration)
    if cal is not None:
        model = apply_calibration(model, cal)
    return model


def apply_calibration(model: ModelData, path: str | Path) -> ModelData:
    """Overlay calibrated wind constants (``[calibrated] k_T``, ``L_u``) on a model."""
    from lct_opt.model.calibration import CalibrationFile

    p = Path(path)
    cal = CalibrationFile.load(p)
    wind = dataclasses.replace(
        model.wind,
        k_T_override=cal.k_T,
        L_u=cal.L_u,
        admittance_area_override=cal.admittance_area,
    )
    sources = dict(model.sources)
    sources["k_T"] = f"calibrated: {p.name}"
    sources["L_u"] = f"calibrated: {p.name}"
    return dataclasses.replace(
        model,
        wind=wind,
        sources=sources,
        calibration_path=p,
        uncalibrated_wind=model.uncalibrated_wind or model.wind,
    )
