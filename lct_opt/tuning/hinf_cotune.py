"""H-inf weights as tuned parameters: the weight registry, the ``[hinf]`` table, and synthesis
per candidate by the Riccati route, cached by weights.

Owns which weight quantities a tuning spec may name (the 0 dB frequencies, low- and
high-frequency gains of W1 and W3, and the constant W2), building the weights of a candidate,
calling :func:`lct_opt.synth.synthesize` with its time limit, and the cache of controllers (and
of failures) keyed by the plant, the weights and the synthesis options. Must not optimise or
evaluate loops; a failed synthesis is returned as an error for the caller to rank.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lct_opt.controllers.feedback import StateSpaceController
from lct_opt.io.errors import LctOptError, SynthesisError
from lct_opt.io.toml import Fields


@dataclass(frozen=True)
class WeightParameter:
    """One tunable quantity of the mixed-sensitivity weights (seed §4.1).

    Attributes
    ----------
    name : str
        As a tuning spec names it, ``[params.NAME]``.
    weight : str
        ``"W1"``, ``"W2"`` or ``"W3"``.
    field : str
        ``"crossover"`` (the 0 dB frequency), ``"lfg"``, ``"hfg"`` or ``"gain"`` (constant W2).
    unit : str
    """

    name: str
    weight: str
    field: str
    unit: str


WEIGHT_PARAMETERS = (
    WeightParameter("W1_crossover", "W1", "crossover", "rad/s"),
    WeightParameter("W1_lfg", "W1", "lfg", "1"),
    WeightParameter("W1_hfg", "W1", "hfg", "1"),
    WeightParameter("W3_crossover", "W3", "crossover", "rad/s"),
    WeightParameter("W3_lfg", "W3", "lfg", "1"),
    WeightParameter("W3_hfg", "W3", "hfg", "1"),
    WeightParameter("W2_gain", "W2", "gain", "1/V"),
)
"""Every weight quantity a spec may tune; all are positive (searched on a log scale)."""

WEIGHT_NAMES = tuple(p.name for p in WEIGHT_PARAMETERS)
WEIGHT_UNITS = {p.name: p.unit for p in WEIGHT_PARAMETERS}
_BY_NAME = {p.name: p for p in WEIGHT_PARAMETERS}


@dataclass(frozen=True)
class HinfSpec:
    """The ``[hinf]`` table: how candidates' controllers are synthesised.

    Attributes
    ----------
    weights : Path or None
        The starting weights (the values of the weight quantities not tuned); the shipped
        ``hinf_weights`` (seed §4.1) when None.
    time_limit_s : float
        Deadline of each synthesis (SLICOT in a child process), s.
    gtol : float
        SB10AD's gamma tolerance, 1.
    backoff : float
        gamma = backoff x gamma_opt, 1 (one back-off level, then one more if it fails).
    resolution : int
        Weight coordinates are snapped to multiples of 1/resolution of their (log) range, so
        that nearby candidates share a cached controller (0: no snapping).
    """

    weights: Path | None = None
    time_limit_s: float = 20.0
    gtol: float = 1e-3
    backoff: float = 1.02
    resolution: int = 64

    def options(self):
        """The :class:`lct_opt.synth.SynthesisOptions` of every candidate's synthesis."""
        from lct_opt.synth import RiccatiOptions, SynthesisOptions

        ric = RiccatiOptions(
            gtol=self.gtol,
            backoff=self.backoff,
            backoff_step=1.02,
            max_backoff=self.backoff * 1.02 * (1 + 1e-9),
            time_limit_s=self.time_limit_s,
        )
        return SynthesisOptions(riccati=ric)

    def to_dict(self) -> dict[str, Any]:
        from lct_opt.io.resources import display_path

        return {
            "weights": display_path(self.weights),
            "time_limit_s": self.time_limit_s,
            "gtol": self.gtol,
            "backoff": self.backoff,
            "resolution": self.resolution,
        }


def read_hinf(root: Fields, spec_dir: Path) -> HinfSpec | None:
    """The optional ``[hinf]`` table (None when absent)."""
    if "hinf" not in root.data:
        root._used.add("hinf")
        return None
    t = root.table("hinf")
    w = t.string("weights", "")
    path = None
    if w:  # a file relative to the spec's folder, or a shipped name (resolved by load_weights)
        path = spec_dir / w if w.endswith(".toml") and not Path(w).is_absolute() else Path(w)
    spec = HinfSpec(
        weights=path,
        time_limit_s=t.number("time_limit_s", 20.0, positive=True, unit="s"),
        gtol=t.number("gtol", 1e-3, positive=True),
        backoff=t.number("backoff", 1.02, positive=True),
        resolution=t.integer("resolution", 64),
    )
    if spec.backoff < 1.0:
        raise t.error("backoff", f"{spec.backoff} < 1", "give a back-off >= 1, e.g. 1.02")
    t.reject_unknown()
    return spec


def weights_with(base, values: Mapping[str, float]):
    """The weights ``base`` with the named quantities replaced (see :data:`WEIGHT_PARAMETERS`)."""
    from lct_opt.synth import WeightSpec

    new = {}
    for wname in ("W1", "W2", "W3"):
        w = getattr(base, wname)
        changes = {
            _BY_NAME[n].field: float(v) for n, v in values.items() if _BY_NAME[n].weight == wname
        }
        if not changes:
            continue
        if "gain" in changes:
            new[wname] = WeightSpec.constant(changes["gain"], "tuned")
            continue
        new[wname] = WeightSpec(
            changes.get("lfg", w.lfg),
            changes.get("hfg", w.hfg),
            changes.get("crossover", w.crossover),
            "tuned",
        )
    return base.replace(**new)


def controller_gain(K: StateSpaceController, omega: float) -> float:
    """|K(j omega)| of the continuous H-inf controller, V/deg."""
    n = K.A.shape[0]
    return float(abs((K.C @ np.linalg.solve(1j * omega * np.eye(n) - K.A, K.B) + K.D)[0, 0]))


def low_frequency_gain(K: StateSpaceController, w_max: float = 1.0) -> dict[str, float]:
    """The H-inf controller's gain below ``w_max`` rad/s: at 0.1 and 1 rad/s and its minimum
    over [0.01, w_max] rad/s, V/deg (to set beside the P gain K_p)."""
    grid = np.geomspace(0.01, w_max, 60)
    g = [controller_gain(K, float(w)) for w in grid]
    return {
        "at_0.1_rad_s": controller_gain(K, 0.1),
        "at_1_rad_s": controller_gain(K, 1.0),
        "min_below_1_rad_s": float(min(g)),
    }


_CACHE: OrderedDict[tuple, StateSpaceController | str] = OrderedDict()
_CACHE_SIZE = 4096
"""Controllers (or failure messages) by (plant hash, weights, options), shared by every run
in the process: the nine scenario runs and the Pareto points meet the same weights."""


@dataclass(eq=False)
class WeightSynthesizer:
    """Synthesises the H-inf controller of candidate weights, cached by weights.

    Parameters
    ----------
    spec : HinfSpec
    model : lct_opt.model.params.ModelData
        The model the controller is designed for.
    """

    spec: HinfSpec
    model: Any
    calls: int = 0
    failures: int = 0
    _base: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        from lct_opt.synth import load_weights

        self._base = load_weights(self.spec.weights)
        self._options = self.spec.options()

    @property
    def base(self):
        """The starting weights (HinfWeights)."""
        return self._base

    def weights(self, values: Mapping[str, float]):
        return weights_with(self._base, values)

    def _key(self, values: Mapping[str, float]) -> tuple:
        w = self.weights(values)
        return (
            self.model.plant.hash,
            *((s.lfg, s.hfg, s.crossover) for s in (w.W1, w.W2, w.W3)),
            repr(self._options),
        )

    def controller(self, values: Mapping[str, float]) -> StateSpaceController:
        """The controller of the weights ``values`` (cached).

        Raises
        ------
        SynthesisError
            When the synthesis fails or runs out of time (cached too: the same weights fail
            the same way).
        """
        from lct_opt.synth import synthesize

        self.calls += 1
        key = self._key(values)
        hit = _CACHE.get(key)
        if hit is None:
            try:
                hit = synthesize(
                    "riccati", self.weights(values), self._options, self.model
                ).controller
            except LctOptError as exc:  # SynthesisError, or ConfigError for ill-posed weights
                hit = f"{type(exc).__name__}: {exc}"
            _CACHE[key] = hit
            while len(_CACHE) > _CACHE_SIZE:
                _CACHE.popitem(last=False)
        else:
            _CACHE.move_to_end(key)
        if isinstance(hit, str):
            self.failures += 1
            raise SynthesisError(hit)
        return hit

    def stats(self) -> dict[str, Any]:
        """What the run asked of the synthesis (candidates, failures). How many were served
        from the process's cache is left out: it depends on what else the process tuned
        before, and a gain set must not (``tune --scenario S`` and ``tune --all`` write the
        same file for S)."""
        return {"calls": self.calls, "failed_candidates": self.failures}


def snap(u: float, resolution: int) -> float:
    """A unit coordinate snapped to the nearest multiple of 1/resolution (0: unchanged)."""
    if resolution <= 0:
        return u
    return min(max(round(u * resolution) / resolution, 0.0), 1.0)


def check_weight_bounds(name: str, lower: float, upper: float) -> str | None:
    """Why a weight parameter's bounds cannot make a first-order weight (None when fine)."""
    p = _BY_NAME[name]
    if lower <= 0 or not math.isfinite(upper):
        return f"{name} needs finite bounds > 0 ({p.unit})"
    if p.field == "lfg" and p.weight == "W1" and lower <= 1.0:
        return "W1_lfg must stay above 1 (W1 is low-pass: LFG > 1 > HFG)"
    if p.field == "hfg" and p.weight == "W1" and upper >= 1.0:
        return "W1_hfg must stay below 1 (W1 is low-pass: LFG > 1 > HFG)"
    if p.field == "lfg" and p.weight == "W3" and upper >= 1.0:
        return "W3_lfg must stay below 1 (W3 is high-pass: LFG < 1 < HFG)"
    if p.field == "hfg" and p.weight == "W3" and lower <= 1.0:
        return "W3_hfg must stay above 1 (W3 is high-pass: LFG < 1 < HFG)"
    return None
