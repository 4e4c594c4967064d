"""Calibration files: the fitted wind constants that overlay a model file, typed and versioned.

Owns the calibration file format (TOML, ``[calibrated]`` and ``[provenance]``): reading with
errors that name the file, the field and the fix, and writing. Must not fit anything (that is
:mod:`lct_opt.tuning.calibrate`) or decide which file applies (:func:`load_model` does).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lct_opt.io.atomic import atomic_write_text, nonfinite_path
from lct_opt.io.toml import Fields, load_toml

CALIBRATION_SCHEMA = 1
"""Version of the calibration file."""

_BOUNDS = {"k_T": (1e-3, 1e6), "L_u": (1.0, 1e5), "admittance_area": (1.0, 1e4)}
"""Plausible ranges: k_T in N m s^2/m^2 (a 10 m dish has about 30), L_u in m (Davenport's
1200 m, fitted over 100-5000 m), the admittance area in m^2 (the dish has 85)."""


FIT_SEEDS = tuple(range(1000, 1128))
"""Seeds of the simulated correction inside a calibration fit (128)."""

REPORT_SEEDS = tuple(range(2000, 2128))
"""Seeds of a calibration's reported expectations and spreads (128, never used by the fit
or a tuner)."""


@dataclass(frozen=True)
class CalibrationFile:
    """Calibrated wind constants and how they were obtained.

    Attributes
    ----------
    k_T : float
        Wind-to-torque factor in T_d = k_T v|v|, N m s^2/m^2.
    L_u : float
        Davenport length scale, m.
    admittance_area : float or None
        Area of the aerodynamic admittance, m^2 (None: the model file's area).
    provenance : Mapping
        Method, controller, seeds, targets and achieved RMS, residuals, the base model's hash
        and the gains used: free-form, kept for the reader.
    path : Path or None
        The file it was read from.
    """

    k_T: float
    L_u: float
    admittance_area: float | None = None
    provenance: Mapping[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def __post_init__(self) -> None:
        for name in ("k_T", "L_u", "admittance_area"):
            v = getattr(self, name)
            if v is None and name == "admittance_area":
                continue
            lo, hi = _BOUNDS[name]
            if not (isinstance(v, float | int) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"{name} = {v!r} is outside the plausible range [{lo}, {hi}]")

    @classmethod
    def load(cls, path: str | Path) -> CalibrationFile:
        """Read a calibration file.

        Raises
        ------
        ConfigError
            Naming the file and the field, with the fix.
        """
        p = Path(path)
        root = Fields(load_toml(p), p)
        meta = root.table("meta", required=False)
        schema = meta.integer("schema", default=CALIBRATION_SCHEMA)
        if schema != CALIBRATION_SCHEMA:
            raise meta.error(
                "schema", f"unsupported schema {schema}", f"use schema = {CALIBRATION_SCHEMA}"
            )
        meta.reject_unknown()
        tab = root.table("calibrated")
        vals: dict[str, float | None] = {"admittance_area": None}
        for name, unit in (("k_T", "N m s^2/m^2"), ("L_u", "m"), ("admittance_area", "m^2")):
            if name == "admittance_area" and name not in tab.data:
                continue
            v = tab.number(name, positive=True, unit=unit)
            lo, hi = _BOUNDS[name]
            if not lo <= v <= hi:
                raise tab.error(
                    name,
                    f"{v} {unit} is outside the plausible range [{lo}, {hi}]",
                    "check the value, or re-run `lct-opt calibrate`",
                )
            vals[name] = v
        tab.reject_unknown()
        prov = root.data.get("provenance", {})
        if not isinstance(prov, Mapping):
            raise root.error("provenance", "expected a table", "make it a [provenance] table")
        bad = nonfinite_path(prov)
        if bad is not None:
            raise root.error(f"provenance.{bad}", "is not a finite number", "write a finite number")
        root.table("provenance", required=False)
        root.reject_unknown()
        k_T, L_u = vals["k_T"], vals["L_u"]
        assert k_T is not None and L_u is not None
        return cls(k_T, L_u, vals["admittance_area"], dict(prov), p)

    def to_toml(self) -> str:
        """The file's text."""
        lines = [
            "# Calibrated wind constants, written by `lct-opt calibrate`. Apply them with",
            "# --calibration F or LCT_OPT_CALIBRATION=F; without one the shipped calibration",
            "# applies to the shipped model.",
            "",
            "[meta]",
            f"schema = {CALIBRATION_SCHEMA}",
            "",
            "[calibrated]",
            f"k_T = {self.k_T!r}   # N m s^2/m^2",
            f"L_u = {self.L_u!r}   # m",
            *(
                []
                if self.admittance_area is None
                else [f"admittance_area = {self.admittance_area!r}   # m^2"]
            ),
            "",
            "[provenance]",
        ]
        tables = []
        for k, v in self.provenance.items():
            if isinstance(v, Mapping) and v and all(isinstance(x, Mapping) for x in v.values()):
                tables.append((k, v))
            else:
                lines.append(f"{k} = {_toml(v)}")
        for k, v in tables:
            for sub, entries in v.items():
                lines += ["", f'[provenance.{k}."{sub}"]']
                lines += [f"{a} = {_toml(b)}" for a, b in entries.items() if b is not None]
        return "\n".join(lines) + "\n"

    def write(self, path: str | Path) -> Path:
        """Write the file atomically."""
        return atomic_write_text(path, self.to_toml())


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else '"nan"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f'"{k}" = {_toml(x)}' for k, x in v.items()) + " }"
    return _toml(str(v))
