"""H-inf weights: first-order weights from (LFG, 0 dB frequency, HFG), their TOML file, a plot.

Owns the weight formula and the weight file. Must not build the generalized plant or solve.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import control
import numpy as np

from lct_opt.io import resources
from lct_opt.io.errors import ConfigError, SynthesisError
from lct_opt.io.toml import Fields, load_toml

DEFAULT_WEIGHTS_FILE = resources.data_file("tuning", "hinf_weights")
"""The shipped weights of seed §4.1 (found beside the package in a source or editable install)."""


@dataclass(frozen=True)
class WeightSpec:
    r"""A first-order (or constant) weight given by its asymptotes, as MATLAB ``makeweight``.

    .. math::

        W(s) = \frac{h\,s + l\,p}{s + p}, \qquad
        p = \omega_c \sqrt{\frac{1 - h^2}{l^2 - 1}}

    so that :math:`|W(0)| = l`, :math:`|W(j\infty)| = h` and :math:`|W(j\omega_c)| = 1`
    (from :math:`h^2\omega_c^2 + l^2 p^2 = \omega_c^2 + p^2`). The pole is real and positive
    only if ``l < 1 < h`` or ``h < 1 < l``. Limits are allowed: ``hfg = inf`` gives the improper
    lead :math:`W(s) = l + \sqrt{1 - l^2}\, s/\omega_c` (``lfg = 0`` a pure differentiator);
    ``lfg = inf`` gives the integrating weight :math:`(h s + \omega_c\sqrt{1-h^2})/s`. Both are
    representable but rejected by :meth:`to_ss`, which names the failed condition.

    Attributes
    ----------
    lfg : float
        Low-frequency gain |W(0)|, 1 (absolute, not dB); may be 0 or inf.
    hfg : float
        High-frequency gain |W(j inf)|, 1; may be 0 or inf.
    crossover : float or None
        Frequency where |W| = 1 (0 dB), rad/s. None for a constant weight (then lfg == hfg).
    source : str
        Where the numbers come from, e.g. ``"seed §4.1"``.
    """

    lfg: float
    hfg: float
    crossover: float | None = None
    source: str = ""

    def __post_init__(self) -> None:
        for name in ("lfg", "hfg"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v) or v < 0:
                raise ConfigError(
                    None,
                    name,
                    f"must be a number >= 0 (inf allowed), got {v!r}",
                    "give the gain as an absolute value, not in dB",
                )
        if self.crossover is None:
            if self.lfg != self.hfg or math.isinf(self.lfg):
                raise ConfigError(
                    None,
                    "crossover",
                    "missing for a non-constant weight",
                    "give the 0 dB frequency in rad/s, or set lfg == hfg (finite)",
                )
            return
        if not (math.isfinite(self.crossover) and self.crossover > 0):
            raise ConfigError(
                None,
                "crossover",
                f"must be finite and > 0, got {self.crossover}",
                "give the 0 dB frequency in rad/s",
            )
        lo, hi = self.lfg, self.hfg
        if not ((lo < 1.0 < hi) or (hi < 1.0 < lo)):
            raise ConfigError(
                None,
                "lfg/hfg",
                f"a first-order weight with |W(j wc)| = 1 needs LFG < 1 < HFG or HFG < 1 < LFG, "
                f"got LFG = {lo}, HFG = {hi}",
                "put the 0 dB level between the two asymptotes, or use a constant weight",
            )

    @classmethod
    def constant(cls, gain: float, source: str = "") -> WeightSpec:
        """A constant weight W(s) = gain."""
        return cls(lfg=gain, hfg=gain, crossover=None, source=source)

    @property
    def is_constant(self) -> bool:
        return self.crossover is None

    @property
    def is_proper(self) -> bool:
        """False when |W(j inf)| is infinite (HFG = inf)."""
        return not math.isinf(self.hfg)

    @property
    def pole(self) -> float | None:
        """The pole -p as p, rad/s (None for a constant or improper weight; 0 for LFG = inf)."""
        if self.crossover is None or not self.is_proper:
            return None
        if math.isinf(self.lfg):
            return 0.0
        return self.crossover * math.sqrt((1.0 - self.hfg**2) / (self.lfg**2 - 1.0))

    def tf_coeffs(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator coefficients in s, highest power first."""
        if self.crossover is None:
            return np.array([self.lfg]), np.array([1.0])
        lo, hi, wc = self.lfg, self.hfg, self.crossover
        if math.isinf(hi):
            return np.array([math.sqrt(1.0 - lo * lo) / wc, lo]), np.array([1.0])
        if math.isinf(lo):
            return np.array([hi, wc * math.sqrt(1.0 - hi * hi)]), np.array([1.0, 0.0])
        p = wc * math.sqrt((1.0 - hi * hi) / (lo * lo - 1.0))
        return np.array([hi, lo * p]), np.array([1.0, p])

    def magnitude(self, w: np.ndarray) -> np.ndarray:
        """|W(j w)| for frequencies ``w`` (rad/s), 1."""
        num, den = self.tf_coeffs()
        s = 1j * np.asarray(w, dtype=float)
        return np.abs(np.polyval(num, s) / np.polyval(den, s))

    def to_ss(self, name: str = "W") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """State-space realisation (A, B, C, D) with 0 or 1 state.

        Raises
        ------
        SynthesisError
            If the weight is improper (HFG = inf) or has a pole at s = 0 (LFG = inf).
        """
        if self.crossover is None:
            z = np.zeros((0, 0))
            return z, np.zeros((0, 1)), np.zeros((1, 0)), np.array([[self.lfg]])
        if not self.is_proper:
            raise SynthesisError(
                f"{name} is improper (HFG = inf, |{name}(j w)| grows without bound): the "
                f"generalized plant would not be proper, and both routes need a proper plant. "
                f"Give {name} a finite HFG (a high-frequency pole), e.g. HFG = 5000"
            )
        p = self.pole or 0.0
        if p == 0.0:
            raise SynthesisError(
                f"{name} has a pole at s = 0 (LFG = inf): the generalized plant would violate the "
                f"j-omega-axis rank conditions. Give {name} a finite LFG"
            )
        hi, lo = self.hfg, self.lfg
        # W = h + (l - h) p / (s + p)
        return (np.array([[-p]]), np.array([[1.0]]), np.array([[(lo - hi) * p]]), np.array([[hi]]))

    def to_statespace(self, name: str = "W") -> control.StateSpace:
        """The weight as a ``control.StateSpace`` (see :meth:`to_ss`)."""
        A, B, C, D = self.to_ss(name)
        return control.ss(A, B, C, D, name=name)

    def as_dict(self) -> dict[str, Any]:
        return {
            "lfg": self.lfg,
            "hfg": self.hfg,
            "crossover": self.crossover,
            "source": self.source,
        }


@dataclass(frozen=True)
class HinfWeights:
    """The three mixed-sensitivity weights (seed §3.3, §4.1).

    ``z1 = W1 e``, ``z2 = W2 u``, ``z3 = W3 y``, with e and y in deg and u in V.

    Attributes
    ----------
    W1 : WeightSpec
        Performance weight on the error, 1/deg-scaled (low-pass).
    W2 : WeightSpec
        Control-effort weight, 1/V-scaled (a constant in the paper).
    W3 : WeightSpec
        Weight on the output (complementary sensitivity, high-pass).
    path : Path or None
        The file the weights came from.
    """

    W1: WeightSpec
    W2: WeightSpec
    W3: WeightSpec
    path: Path | None = None

    @classmethod
    def paper(cls) -> HinfWeights:
        """The weights of seed §4.1, without reading a file."""
        src = "seed §4.1"
        return cls(
            W1=WeightSpec(5000.0, 0.1, 5.0, src),
            W2=WeightSpec.constant(1e-6, src),
            W3=WeightSpec(0.1, 5000.0, 6.0, src),
        )

    def replace(
        self,
        *,
        W1: WeightSpec | None = None,
        W2: WeightSpec | None = None,
        W3: WeightSpec | None = None,
    ) -> HinfWeights:
        """A copy with some weights changed, e.g. ``replace(W2=WeightSpec.constant(1e-2))``."""
        return dataclasses.replace(
            self,
            W1=self.W1 if W1 is None else W1,
            W2=self.W2 if W2 is None else W2,
            W3=self.W3 if W3 is None else W3,
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "W1": self.W1.as_dict(),
            "W2": self.W2.as_dict(),
            "W3": self.W3.as_dict(),
            "path": resources.display_path(self.path),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> HinfWeights:
        def one(x: dict[str, Any]) -> WeightSpec:
            return WeightSpec(
                float(x["lfg"]),
                float(x["hfg"]),
                None if x.get("crossover") is None else float(x["crossover"]),
                str(x.get("source", "")),
            )

        p = d.get("path")
        return cls(one(d["W1"]), one(d["W2"]), one(d["W3"]), None if p is None else Path(p))


def _gain(tab: Fields, key: str) -> float:
    """A gain that may be ``inf`` (TOML's inf), >= 0."""
    tab._used.add(key)
    if key not in tab.data:
        raise tab.error(key, "missing", f"add '{key} = <gain>' (absolute, not dB; inf allowed)")
    val = tab.data[key]
    if isinstance(val, bool) or not isinstance(val, int | float) or math.isnan(val) or val < 0:
        raise tab.error(
            key,
            f"expected a gain >= 0, got {val!r}",
            "write a plain non-negative number (absolute, not dB) or inf",
        )
    return float(val)


def _read_weight(root: Fields, key: str, constant: bool) -> WeightSpec:
    tab = root.table(key)
    src = tab.string("source")
    if not src.strip():
        raise tab.error("source", "empty", "say where the value comes from")
    if constant or "gain" in tab.data:
        g = tab.number("gain", nonneg=True)
        tab.reject_unknown()
        return WeightSpec.constant(g, src)
    lfg = _gain(tab, "lfg")
    hfg = _gain(tab, "hfg")
    wc = tab.number("crossover", positive=True, unit="rad/s")
    tab.reject_unknown()
    try:
        return WeightSpec(lfg, hfg, wc, src)
    except ConfigError as exc:
        raise tab.error(exc.field, exc.problem, exc.fix) from exc


def load_weights(path: str | Path | None = None) -> HinfWeights:
    """Load an H-inf weight file.

    The file has ``[meta] schema = 1`` and tables ``[W1]``, ``[W2]``, ``[W3]``. A first-order
    weight has ``lfg``, ``crossover`` (rad/s) and ``hfg`` (absolute gains; ``inf`` allowed); a
    constant one has ``gain``. Each has a ``source``.

    Parameters
    ----------
    path : str or Path, optional
        The file; ``tuning/hinf_weights.toml`` when omitted.

    Returns
    -------
    HinfWeights

    Raises
    ------
    ConfigError
        Naming the file and the field.
    """
    p = DEFAULT_WEIGHTS_FILE if path is None else resources.resolve(path, "tuning", "weights file")
    root = Fields(load_toml(p), p)
    meta = root.table("meta")
    meta.string("name", default="")
    schema = meta.integer("schema")
    if schema != 1:
        raise meta.error("schema", f"unsupported schema {schema}", "use schema = 1")
    meta.reject_unknown()
    w1 = _read_weight(root, "W1", constant=False)
    w2 = _read_weight(root, "W2", constant=False)
    w3 = _read_weight(root, "W3", constant=False)
    root.reject_unknown()
    return HinfWeights(w1, w2, w3, path=p)


def plot_weights(
    weights: HinfWeights, path: str | Path, w_range: tuple[float, float] = (1e-4, 1e6)
) -> Path:
    """Bode magnitude of W1 and W3 (as the paper's Fig. 11), written to a PNG.

    Parameters
    ----------
    weights : HinfWeights
    path : str or Path
        Output PNG.
    w_range : (float, float)
        Frequency range, rad/s.

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.logspace(math.log10(w_range[0]), math.log10(w_range[1]), 600)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, spec in (("W1", weights.W1), ("W3", weights.W3)):
        ax.semilogx(w, 20 * np.log10(spec.magnitude(w)), label=f"{name} ({spec.source})")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("magnitude (dB)")
    ax.set_title("H-inf weights W1 and W3")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
