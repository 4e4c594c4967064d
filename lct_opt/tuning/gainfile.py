"""Exported gain sets (JSON, schema-versioned): the typed file, written atomically, checked.

Owns the gain-set file format. A gain set carries everything needed to reproduce its
recorded objective: the parameters with units, the H-inf matrices, the sampling, the LQR-DOB
gains (checked against a fresh solve on load), the scores with their seeds, and the
provenance (model, calibration, scenario and spec hashes, version, optimiser). Nothing outside
this module reads the document's keys. Run-dependent facts (wall time, host) are not in it:
they go to the run file beside it (:mod:`lct_opt.io.runfile`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lct_opt.controllers import lqr_dob_gains
from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.controllers.feedback import StateSpaceController
from lct_opt.controllers.gains import GainSet
from lct_opt.controllers.parameters import UNITS
from lct_opt.io.atomic import atomic_write_json, finite_or_none, nonfinite_path
from lct_opt.io.errors import ConfigError
from lct_opt.io.resources import display_path
from lct_opt.io.safetext import is_safe_name
from lct_opt.loop.structure import Sampling
from lct_opt.model.params import ModelData

SCHEMA = "lct-opt/gainset"
SCHEMA_VERSION = 2
"""Version 2: version 1 without run-dependent facts (``provenance.wall_s``) or absolute paths,
with the sampling written, non-finite scores as null, and the model identity split into the
model file's hash and the calibration's hash."""

READABLE_VERSIONS = (1, 2)
"""Versions :func:`load_gainset` reads."""

LQR_CHECK_RTOL = 1e-9
"""Relative agreement required between the file's LQR-DOB gains and a fresh solve."""

_FIX = "re-export it with `lct-opt tune`"


def package_version() -> str:
    """The installed lct-opt version (``0+unknown`` from a bare source tree)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lct-opt")
    except PackageNotFoundError:
        return "0+unknown"


@dataclass(frozen=True)
class Scores:
    """RMS pointing error per seed and scenario, arcsec (NaN where a run diverged).

    Attributes
    ----------
    seeds : tuple of int
    per_scenario : Mapping
        Scenario name to one RMS per seed, arcsec.
    """

    seeds: tuple[int, ...]
    per_scenario: Mapping[str, tuple[float, ...]]

    @property
    def mean(self) -> float:
        """Mean over scenarios of the mean over seeds, arcsec."""
        return float(np.mean([np.mean(v) for v in self.per_scenario.values()]))

    def to_dict(self) -> dict[str, Any]:
        return {
            "seeds": list(self.seeds),
            "per_scenario": {
                k: [finite_or_none(x) for x in v] for k, v in self.per_scenario.items()
            },
            "mean": finite_or_none(self.mean),
        }

    @classmethod
    def from_dict(cls, d: Any, path: Path | None, where: str) -> Scores:
        if not isinstance(d, Mapping):
            raise ConfigError(path, where, "expected an object with seeds and per_scenario", _FIX)
        seeds = d.get("seeds")
        if not isinstance(seeds, list) or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds
        ):
            raise ConfigError(path, f"{where}.seeds", "expected a list of seeds >= 0", _FIX)
        per = d.get("per_scenario")
        if not isinstance(per, Mapping):
            raise ConfigError(path, f"{where}.per_scenario", "expected an object", _FIX)
        out: dict[str, tuple[float, ...]] = {}
        for name, vals in per.items():
            if not isinstance(vals, list) or len(vals) != len(seeds):
                raise ConfigError(
                    path, f"{where}.per_scenario.{name}", "expected one RMS per seed", _FIX
                )
            out[name] = tuple(_rms_value(v, path, f"{where}.per_scenario.{name}") for v in vals)
        return cls(tuple(seeds), out)


def _rms_value(v: Any, path: Path | None, where: str) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, int | float) or not (v >= 0 and math.isfinite(v)):
        raise ConfigError(path, where, f"not an RMS value: {v!r}", _FIX)
    return float(v)


@dataclass(frozen=True)
class Provenance:
    """Where a gain set comes from; every path as outputs name it (never absolute).

    Attributes
    ----------
    model_hash : str
        :attr:`ModelData.hash` of the model tuned on (values with the calibration applied).
    base_model_hash : str
        The model file's values alone.
    calibration_hash : str or None
        The calibration's values (None when none was applied).
    model_file, calibration_file : str or None
    scenario_hashes : Mapping
    spec_hash, spec_file : str
    package_version : str
    optimizer : Mapping
        Method, objective, tuned names, evaluations, stages and the seed actually used.
    constraints : Mapping
        The hard-constraint report of a constrained tuning (the spec, the plant ensemble and
        how each constraint holds; :mod:`lct_opt.tuning.constraint_report`); empty otherwise.
    """

    model_hash: str
    base_model_hash: str | None = None
    calibration_hash: str | None = None
    model_file: str | None = None
    calibration_file: str | None = None
    scenario_hashes: Mapping[str, str] = field(default_factory=dict)
    spec_hash: str = ""
    spec_file: str = ""
    package_version: str = ""
    optimizer: Mapping[str, Any] = field(default_factory=dict)
    constraints: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, model: ModelData, **kw: Any) -> Provenance:
        """The provenance of a set tuned on ``model``."""
        return cls(
            model_hash=model.hash,
            base_model_hash=model.base_hash,
            calibration_hash=model.calibration_hash,
            model_file=display_path(model.path),
            calibration_file=display_path(model.calibration_path),
            package_version=package_version(),
            **kw,
        )

    def to_dict(self) -> dict[str, Any]:
        extra = {"constraints": dict(self.constraints)} if self.constraints else {}
        return {
            **extra,
            "model_hash": self.model_hash,
            "base_model_hash": self.base_model_hash,
            "calibration_hash": self.calibration_hash,
            "model_file": self.model_file,
            "calibration_file": self.calibration_file,
            "scenario_hashes": dict(self.scenario_hashes),
            "spec_hash": self.spec_hash,
            "spec_file": self.spec_file,
            "package_version": self.package_version,
            "optimizer": dict(self.optimizer),
        }

    @classmethod
    def from_dict(cls, d: Any, path: Path | None) -> Provenance:
        if not isinstance(d, Mapping) or not isinstance(d.get("model_hash"), str):
            raise ConfigError(path, "provenance.model_hash", "missing", _FIX)
        known = {f for f in cls.__dataclass_fields__}
        kw = {k: v for k, v in d.items() if k in known}
        for k in ("base_model_hash", "calibration_hash", "model_file", "calibration_file"):
            if kw.get(k) is not None and not isinstance(kw[k], str):
                raise ConfigError(path, f"provenance.{k}", f"expected text, got {kw[k]!r}", _FIX)
        for k in ("spec_hash", "spec_file", "package_version"):
            if not isinstance(kw.get(k, ""), str):
                raise ConfigError(path, f"provenance.{k}", f"expected text, got {kw[k]!r}", _FIX)
        for k in ("scenario_hashes", "optimizer"):
            if not isinstance(kw.get(k, {}), Mapping):
                raise ConfigError(path, f"provenance.{k}", "expected an object", _FIX)
        bad = nonfinite_path(d)
        if bad is not None:
            raise ConfigError(path, f"provenance.{bad}", "is not a finite number", _FIX)
        return cls(**kw)

    def mismatch(self, model: ModelData) -> str | None:
        """Why ``model`` is not the model this set was tuned on, or None when it is."""
        if self.model_hash == model.hash:
            return None
        if self.base_model_hash is not None and self.base_model_hash != model.base_hash:
            return (
                f"it was tuned on another model file ({self.model_file}, values "
                f"{self.base_model_hash[:12]}); the loaded model file is "
                f"{display_path(model.path)} ({model.base_hash[:12]})"
            )
        if self.base_model_hash is not None:
            return (
                f"it was tuned on the same model file with another calibration "
                f"({self.calibration_file or 'none'}); the loaded calibration is "
                f"{display_path(model.calibration_path) or 'none'}"
            )
        return (
            f"it was tuned on model {self.model_hash[:12]} ({self.model_file}); the loaded "
            f"model is {model.hash[:12]} ({display_path(model.path)})"
        )


@dataclass(frozen=True)
class LqrRecord:
    """The LQR-DOB gains a set implies, recorded so that the file is self-contained.

    Attributes
    ----------
    K1 : tuple of float
        State feedback over x_g = [I, omega_m, theta_m]: V/A, V s/rad, V/rad.
    K_r : float
        Reference gain, V/(N m).
    P : tuple of tuple of float
        Riccati solution (seed Eq. 31).
    dt : float
        Controller step the gains were discretised at, s.
    """

    K1: tuple[float, ...]
    K_r: float
    P: tuple[tuple[float, ...], ...]
    dt: float

    @classmethod
    def of(cls, gains: GainSet, model: ModelData, dt_c: float) -> LqrRecord:
        lq = lqr_dob_gains(model.plant, gains.Q, gains.R, dt_c, gains.feedforward_gain)
        return cls(
            tuple(float(x) for x in lq.K1.ravel()),
            float(lq.K_r),
            tuple(tuple(float(x) for x in row) for row in lq.P),
            float(lq.dt),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "K1": list(self.K1),
            "K_r": self.K_r,
            "P": [list(r) for r in self.P],
            "dt": self.dt,
            "K1_units": "V/A, V s/rad, V/rad",
            "K_r_unit": "V/(N m)",
        }

    @classmethod
    def from_dict(cls, d: Any, p: Path | None) -> LqrRecord | None:
        if d is None:
            return None
        try:
            K1 = tuple(float(x) for x in np.asarray(d["K1"], dtype=float).ravel())
            P = tuple(tuple(float(x) for x in row) for row in np.asarray(d["P"], dtype=float))
            rec = cls(K1, float(d["K_r"]), P, float(d["dt"]))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ConfigError(p, "lqr_dob", f"malformed ({exc})", _FIX) from exc
        vals = [*rec.K1, rec.K_r, rec.dt, *(x for r in rec.P for x in r)]
        if len(rec.K1) != 3 or not all(math.isfinite(v) for v in vals) or not rec.dt > 0:
            raise ConfigError(p, "lqr_dob", "needs three finite K1 entries and dt > 0", _FIX)
        return rec


@dataclass(frozen=True)
class GainSetFile:
    """A tuned gain set as its file holds it.

    Attributes
    ----------
    controller : str
        One of the four controllers.
    scenarios : tuple of str
        The scenarios it was tuned on.
    gains : GainSet
    feedback : StateSpaceController or None
        The H-inf controller it was tuned with (``hinf`` controllers).
    sampling : Sampling
        Controller rate and sensors it was tuned with.
    dt : float
        Plant step of the tuning scenarios, s.
    lqr_dob : LqrRecord or None
        The LQR-DOB gains of ``gains`` on the model (None in a file that lacks them).
    train, heldout : Scores
        Of the tuned set, exact switch.
    baseline_gains : GainSet
    baseline_train, baseline_heldout : Scores
        Of the starting gain set.
    provenance : Provenance
    path : Path or None
        The file it was read from.
    """

    controller: str
    scenarios: tuple[str, ...]
    gains: GainSet
    feedback: StateSpaceController | None
    sampling: Sampling
    dt: float
    lqr_dob: LqrRecord | None
    train: Scores
    heldout: Scores
    baseline_gains: GainSet
    baseline_train: Scores
    baseline_heldout: Scores
    provenance: Provenance
    path: Path | None = None

    @property
    def hinf(self) -> StateSpaceController | None:
        """The H-inf controller carried by the set (alias of :attr:`feedback`)."""
        return self.feedback

    @property
    def train_seeds(self) -> tuple[int, ...]:
        return self.train.seeds

    @property
    def heldout_seeds(self) -> tuple[int, ...]:
        return self.heldout.seeds

    def recorded(self, scenario: str, which: str = "heldout") -> tuple[float, ...]:
        """Recorded RMS per seed on ``scenario``, arcsec (``which``: train or heldout)."""
        scores = {"train": self.train, "heldout": self.heldout}[which]
        return scores.per_scenario[scenario]

    # -- writing -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The schema-2 document."""
        return {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "controller": self.controller,
            "scenarios": list(self.scenarios),
            "params": _params(self.gains),
            "feedback": _feedback_dict(self.feedback),
            "sampling": _sampling_dict(self.sampling, self.dt),
            "lqr_dob": None if self.lqr_dob is None else self.lqr_dob.to_dict(),
            "objective": {
                "metric": "RMS of r - theta_A over the scoring window, arcsec",
                "train": self.train.to_dict(),
                "heldout": self.heldout.to_dict(),
            },
            "baseline": {
                "gains": self.baseline_gains.as_dict(),
                "train": self.baseline_train.to_dict(),
                "heldout": self.baseline_heldout.to_dict(),
            },
            "provenance": self.provenance.to_dict(),
        }

    def write(self, path: str | Path) -> Path:
        """Write the file atomically (sorted keys, strict JSON)."""
        return atomic_write_json(path, self.to_dict())


def _params(g: GainSet) -> dict[str, dict[str, Any]]:
    return {k: {"value": v, "unit": UNITS[k]} for k, v in g.as_dict().items()}


def _feedback_dict(K: StateSpaceController | None) -> dict[str, Any] | None:
    if K is None:
        return None
    return {
        "kind": "hinf",
        "order": K.order,
        "A": K.A.tolist(),
        "B": K.B.tolist(),
        "C": K.C.tolist(),
        "D": K.D.tolist(),
        "input_unit": "deg (error r - theta_A)",
        "output_unit": "V",
        "time": "continuous; discretised by the bilinear (Tustin) transform at the controller step",
        "source": K.source,
        "designed_for": dict(K.designed_for),
    }


def _sampling_dict(s: Sampling, dt: float) -> dict[str, Any]:
    return {
        "every": s.every,
        "delay": s.delay,
        "bits_A": s.bits_A,
        "bits_m": s.bits_m,
        "diff_velocity": s.diff_velocity,
        "plant_dt_s": dt,
        "controller_dt_s": dt * s.every,
    }


def make_gainset(
    *,
    controller: str,
    gains: GainSet,
    model: ModelData,
    scenarios: Sequence[str],
    dt: float,
    feedback: StateSpaceController | None,
    train: Scores,
    heldout: Scores,
    baseline_gains: GainSet,
    baseline_train: Scores,
    baseline_heldout: Scores,
    sampling: Sampling | None = None,
    **provenance: Any,
) -> GainSetFile:
    """A gain set tuned on ``model``; ``provenance`` holds the scenario and spec hashes, the
    spec file and the optimiser record (see :class:`Provenance`)."""
    return GainSetFile(
        controller=controller,
        scenarios=tuple(scenarios),
        gains=gains,
        feedback=feedback,
        sampling=sampling or Sampling(),
        dt=dt,
        lqr_dob=LqrRecord.of(gains, model, dt * (sampling or Sampling()).every),
        train=train,
        heldout=heldout,
        baseline_gains=baseline_gains,
        baseline_train=baseline_train,
        baseline_heldout=baseline_heldout,
        provenance=Provenance.of(model, **provenance),
    )


# ----------------------------------------------------------------------------- reading


def _read_document(p: Path) -> dict[str, Any]:
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ConfigError(p, "<file>", "file not found", "check the path") from exc
    except IsADirectoryError as exc:
        raise ConfigError(p, "<file>", "is a folder, not a gain set", "give a .json file") from exc
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(p, "<syntax>", f"not valid JSON ({exc})", _FIX) from exc
    except OSError as exc:
        raise ConfigError(
            p, "<file>", f"cannot be read ({exc.strerror})", "check the path"
        ) from exc
    if not isinstance(doc, dict):
        raise ConfigError(p, "<root>", f"expected a JSON object, got {type(doc).__name__}", _FIX)
    if doc.get("schema") != SCHEMA:
        raise ConfigError(
            p,
            "schema",
            f"expected {SCHEMA!r}, got {doc.get('schema')!r}",
            "pass a gain set written by `lct-opt tune`",
        )
    if doc.get("schema_version") not in READABLE_VERSIONS:
        raise ConfigError(
            p,
            "schema_version",
            f"unsupported {doc.get('schema_version')!r}",
            f"re-export it with this version (schema {SCHEMA_VERSION})",
        )
    return doc


def _gains(d: Any, p: Path, where: str) -> GainSet:
    if not isinstance(d, Mapping):
        raise ConfigError(p, where, "expected an object", _FIX)
    vals = {k: (v["value"] if isinstance(v, Mapping) and "value" in v else v) for k, v in d.items()}
    unknown = [k for k in vals if k not in UNITS]
    if unknown:
        raise ConfigError(p, f"{where}.{unknown[0]}", "unknown parameter", "remove it")
    try:
        return GainSet(**vals)
    except (TypeError, ValueError) as exc:
        name = str(exc).split(":", 1)[0]
        raise ConfigError(p, f"{where}.{name}", f"invalid ({exc})", _FIX) from exc


def _feedback(d: Any, p: Path) -> StateSpaceController | None:
    if d is None:
        return None
    if not isinstance(d, Mapping):
        raise ConfigError(p, "feedback", "expected an object or null", _FIX)
    meta = {"schema": 1, **{k: d[k] for k in ("designed_for",) if k in d}}
    try:
        K = StateSpaceController.from_dict({**meta, **{k: d.get(k) for k in "ABCD"}}, p)
    except ConfigError as exc:
        raise ConfigError(p, f"feedback.{exc.field}", exc.problem, exc.fix) from exc
    return StateSpaceController(K.A, K.B, K.C, K.D, f"{display_path(p)} (feedback)", K.metadata)


def _sampling(d: Any, p: Path) -> Sampling:
    if d is None:
        return Sampling()
    if not isinstance(d, Mapping):
        raise ConfigError(p, "sampling", "expected an object", _FIX)
    kw = {k: d[k] for k in ("every", "delay", "bits_A", "bits_m", "diff_velocity") if k in d}
    for k, v in kw.items():
        ok = (
            isinstance(v, bool)
            if k == "diff_velocity"
            else (isinstance(v, int) and not isinstance(v, bool))
        )
        if not ok:
            raise ConfigError(p, f"sampling.{k}", f"invalid value {v!r}", _FIX)
    try:
        return Sampling(**kw)
    except ValueError as exc:
        raise ConfigError(p, "sampling", str(exc), _FIX) from exc


def _dt(doc: Mapping[str, Any], p: Path) -> float:
    for holder, key in ((doc.get("sampling"), "plant_dt_s"), (doc.get("lqr_dob"), "dt")):
        if isinstance(holder, Mapping) and key in holder:
            v = holder[key]
            if (
                isinstance(v, int | float)
                and not isinstance(v, bool)
                and v > 0
                and math.isfinite(v)
            ):
                return float(v)
            raise ConfigError(p, key, f"invalid step {v!r}", _FIX)
    raise ConfigError(p, "sampling.plant_dt_s", "missing", _FIX)


def _check_lqr(gs: GainSetFile, model: ModelData, p: Path) -> None:
    """The file's LQR-DOB gains must be those of its Q and R on the model (tampering shows)."""
    if gs.lqr_dob is None:
        return
    fresh = LqrRecord.of(gs.gains, model, gs.lqr_dob.dt)
    got = np.array([*gs.lqr_dob.K1, gs.lqr_dob.K_r])
    want = np.array([*fresh.K1, fresh.K_r])
    if not np.allclose(got, want, rtol=LQR_CHECK_RTOL, atol=0.0):
        raise ConfigError(
            p,
            "lqr_dob.K1",
            "the recorded LQR-DOB gains are not those of the file's Q and R on this model "
            f"(recorded {got.tolist()}, computed {want.tolist()})",
            "re-export the gain set; do not edit the gains by hand",
        )


TOP_LEVEL = (
    "baseline",
    "controller",
    "feedback",
    "lqr_dob",
    "objective",
    "params",
    "provenance",
    "sampling",
    "scenarios",
    "schema",
    "schema_version",
)
"""The top-level fields of a gain-set document; any other is refused."""


def gainset_from_dict(doc: Mapping[str, Any], p: Path) -> GainSetFile:
    """The typed gain set of a parsed document (checked field by field)."""
    unknown = sorted(str(k) for k in doc if k not in TOP_LEVEL)
    if unknown:
        raise ConfigError(p, unknown[0], "unknown field", "remove it; gain sets are not edited")
    controller = doc.get("controller")
    if controller not in CONTROLLER_NAMES:
        raise ConfigError(
            p,
            "controller",
            f"unknown controller {controller!r}",
            f"use one of {', '.join(CONTROLLER_NAMES)}",
        )
    scen = doc.get("scenarios")
    if not isinstance(scen, list) or not scen or not all(is_safe_name(s) for s in scen):
        raise ConfigError(p, "scenarios", "expected a non-empty list of scenario names", _FIX)
    if str(controller).startswith("hinf") and doc.get("feedback") is None:
        raise ConfigError(
            p,
            "feedback",
            f"a {controller} gain set needs the H-inf controller it was tuned with, got null",
            _FIX,
        )
    obj = doc.get("objective")
    base = doc.get("baseline")
    if not isinstance(obj, Mapping):
        raise ConfigError(p, "objective", "missing", _FIX)
    if not isinstance(base, Mapping):
        raise ConfigError(p, "baseline", "missing", _FIX)
    return GainSetFile(
        controller=controller,
        scenarios=tuple(scen),
        gains=_gains(doc.get("params"), p, "params"),
        feedback=_feedback(doc.get("feedback"), p),
        sampling=_sampling(doc.get("sampling"), p),
        dt=_dt(doc, p),
        lqr_dob=LqrRecord.from_dict(doc.get("lqr_dob"), p),
        train=Scores.from_dict(obj.get("train"), p, "objective.train"),
        heldout=Scores.from_dict(obj.get("heldout"), p, "objective.heldout"),
        baseline_gains=_gains(base.get("gains"), p, "baseline.gains"),
        baseline_train=Scores.from_dict(base.get("train"), p, "baseline.train"),
        baseline_heldout=Scores.from_dict(base.get("heldout"), p, "baseline.heldout"),
        provenance=Provenance.from_dict(doc.get("provenance"), p),
        path=p,
    )


def load_gainset(path: str | Path, model: ModelData, force: bool = False) -> GainSetFile:
    """Read a gain set; refuse one made for another model unless ``force``.

    Raises
    ------
    ConfigError
        Wrong schema, a missing or malformed field, LQR-DOB gains that are not those of the
        file's Q and R, or a model mismatch (the message names which: another model file or
        another calibration).
    """
    p = Path(path)
    doc = _read_document(p)
    gs = gainset_from_dict(doc, p)
    why = gs.provenance.mismatch(model)
    if why is not None and not force:
        raise ConfigError(
            p,
            "provenance.model_hash",
            f"this gain set does not belong to the loaded model: {why}",
            "load the model it was tuned on (--model, --calibration), re-tune, or pass --force",
        )
    if why is None:
        _check_lqr(gs, model, p)
    return gs
