"""Exported gain sets (JSON, schema-versioned): write atomically, read back with checks.

Owns the gain-set file format. A gain set carries everything needed to reproduce its
recorded objective: parameters with units, the H-inf matrices, the LQR-DOB gains, the scores
and their seeds, and the provenance (model, scenario and spec hashes, version, optimiser).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from lct_opt.controllers import lqr_dob_gains
from lct_opt.controllers.gains import GainSet
from lct_opt.controllers.parameters import UNITS
from lct_opt.io.atomic import atomic_write_json
from lct_opt.io.errors import ConfigError
from lct_opt.loop.setup import ContinuousController
from lct_opt.loop.structure import Sampling
from lct_opt.model.params import ModelData

SCHEMA = "lct-opt/gainset"
SCHEMA_VERSION = 1
"""Version 1 fields: schema, schema_version, controller, scenarios, params {name: {value,
unit}}, feedback {kind, order, A, B, C, D, input_unit, output_unit, source} or null,
sampling {every, delay, bits_A, bits_m, diff_velocity, plant_dt_s, controller_dt_s},
lqr_dob {K1, K_r, P, dt}, objective {metric, train {seeds, per_scenario}, heldout {...}},
baseline {gains, train, heldout}, provenance {model_hash, model_file, scenario_hashes,
spec_hash, spec_file, package_version, optimizer, wall_s}."""


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lct-opt")
    except PackageNotFoundError:
        return "0+unknown"


def _params(g: GainSet) -> dict[str, dict[str, Any]]:
    return {k: {"value": v, "unit": UNITS.get(k, "")} for k, v in g.as_dict().items()}


def gainset_document(
    *,
    controller: str,
    gains: GainSet,
    model: ModelData,
    scenarios: list[str],
    scenario_hashes: dict[str, str],
    dt: float,
    hinf: ContinuousController | None,
    train: dict,
    heldout: dict,
    baseline: dict,
    spec_hash: str = "",
    spec_file: str = "",
    optimizer: dict | None = None,
    wall_s: float = 0.0,
    sampling: Sampling | None = None,
) -> dict:
    """Assemble a schema-1 gain-set document (see :data:`SCHEMA_VERSION`)."""
    sampling = sampling or Sampling()
    dt_c = dt * sampling.every
    lq = lqr_dob_gains(model.plant, gains.Q, gains.R, dt_c, gains.feedforward_gain)
    fb = None
    if hinf is not None:
        fb = {
            "kind": "hinf",
            "order": int(hinf.A.shape[0]),
            "A": hinf.A.tolist(),
            "B": hinf.B.tolist(),
            "C": hinf.C.tolist(),
            "D": hinf.D.tolist(),
            "input_unit": "deg (error r - theta_A)",
            "output_unit": "V",
            "time": "continuous; discretised by zero-order hold at the simulation step",
            "source": hinf.source,
        }
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "controller": controller,
        "scenarios": scenarios,
        "params": _params(gains),
        "feedback": fb,
        "lqr_dob": {
            "K1": lq.K1.ravel().tolist(),
            "K_r": lq.K_r,
            "P": lq.P.tolist(),
            "dt": dt,
            "K1_units": "V/A, V s/rad, V/rad",
            "K_r_unit": "V/(N m)",
        },
        "objective": {
            "metric": "RMS of r - theta_A over the scoring window, arcsec",
            "train": train,
            "heldout": heldout,
        },
        "baseline": baseline,
        "provenance": {
            "model_hash": model.hash,
            "model_file": str(model.path),
            "calibration_file": None
            if model.calibration_path is None
            else str(model.calibration_path),
            "scenario_hashes": scenario_hashes,
            "spec_hash": spec_hash,
            "spec_file": spec_file,
            "package_version": package_version(),
            "optimizer": optimizer or {},
            "wall_s": wall_s,
        },
    }


def write_gainset(path: str | Path, doc: dict) -> Path:
    """Write a gain-set document atomically."""
    return atomic_write_json(path, doc)


@dataclasses.dataclass(frozen=True)
class LoadedGainSet:
    """A gain set read back from JSON.

    Attributes
    ----------
    gains : GainSet
    controller : str
    hinf : ContinuousController or None
    doc : dict
        The whole document.
    path : Path
    """

    gains: GainSet
    controller: str
    hinf: ContinuousController | None
    doc: dict
    path: Path

    @property
    def sampling(self) -> Sampling:
        """Controller rate and sensors the set was tuned with (ideal if not recorded)."""
        d = dict(self.doc.get("sampling") or {})
        return Sampling(
            **{k: d[k] for k in ("every", "delay", "bits_A", "bits_m", "diff_velocity") if k in d}
        )

    def train_seeds(self) -> list[int]:
        return list(self.doc["objective"]["train"]["seeds"])

    def recorded(self, scenario: str, which: str = "train") -> list[float]:
        return list(self.doc["objective"][which]["per_scenario"][scenario])


def load_gainset(path: str | Path, model: ModelData, force: bool = False) -> LoadedGainSet:
    """Read a gain set; refuse one made for another model unless ``force``.

    Raises
    ------
    ConfigError
        Wrong schema, missing fields, or a model-hash mismatch (names both hashes).
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError as exc:
        raise ConfigError(p, "<file>", "file not found", "check the path") from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(p, "<syntax>", f"not valid JSON ({exc})", "re-export it") from exc
    if doc.get("schema") != SCHEMA:
        raise ConfigError(
            p,
            "schema",
            f"expected {SCHEMA!r}, got {doc.get('schema')!r}",
            "pass a gain set written by `lct-opt tune`",
        )
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise ConfigError(
            p,
            "schema_version",
            f"unsupported {doc.get('schema_version')!r}",
            f"re-export with this version (schema {SCHEMA_VERSION})",
        )
    want = doc.get("provenance", {}).get("model_hash")
    if want != model.hash and not force:
        raise ConfigError(
            p,
            "provenance.model_hash",
            f"gain set was tuned on model {str(want)[:12]}, the loaded model is "
            f"{model.hash[:12]} ({model.path})",
            "load the model it was tuned on (--model), re-tune, or pass --force",
        )
    try:
        vals = {k: v["value"] for k, v in doc["params"].items()}
        gains = GainSet(**vals)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(p, "params", f"invalid parameters ({exc})", "re-export it") from exc
    fb = doc.get("feedback")
    hinf = None
    if fb is not None:
        hinf = ContinuousController(
            *(np.array(fb[k], dtype=float) for k in "ABCD"), source=f"{p} (feedback)"
        )
    return LoadedGainSet(gains, doc["controller"], hinf, doc, p)
