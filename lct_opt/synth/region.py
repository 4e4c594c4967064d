"""LMI pole regions (Chilali & Gahinet, IEEE TAC 41(3), 1996): half-plane, disk, sector.

Owns :class:`PoleRegion` (parsed from ``alpha=A,radius=R,sector=DEG``, validated when built),
its characteristic matrices (L, M), the membership test of a set of poles, and the move of a
first-order weight's pole onto the region. Must not import cvxpy or formulate a problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.synth.weights import WeightSpec

_KEYS = ("alpha", "radius", "sector")
INSIDE_MARGIN = 0.1
"""How far inside the region a moved weight pole is put, relative (the LMIs are strict)."""
_FIX = "write e.g. alpha=0.5,radius=2000,sector=60 (any subset, comma separated)"


@dataclass(frozen=True)
class PoleRegion:
    r"""An intersection of LMI regions of the complex plane.

    .. math::

        \mathcal D = \{ s : \operatorname{Re} s \le -\alpha \} \cap \{ s : |s| \le R \} \cap
        \{ s : |\operatorname{Im} s| \le \tan\theta \, (-\operatorname{Re} s) \}

    each given as :math:`\{ s : L + M s + M^T \bar s \prec 0 \}`: the half-plane with
    :math:`L = 2\alpha,\ M = 1`; the disk with :math:`L = -R I_2,\ M = [[0, 1], [0, 0]]`; the
    sector with :math:`L = 0,\ M = [[\sin\theta, \cos\theta], [-\cos\theta, \sin\theta]]`.
    A sector of half-angle theta bounds the damping ratio below by cos(theta).

    Attributes
    ----------
    alpha : float or None
        Decay rate of the half-plane Re s <= -alpha, rad/s (>= 0).
    radius : float or None
        Radius R of the disk |s| <= R centred at 0, rad/s (> 0).
    sector_deg : float or None
        Half-angle theta of the sector around the negative real axis, deg (0 < theta < 90).
    """

    alpha: float | None = None
    radius: float | None = None
    sector_deg: float | None = None

    def __post_init__(self) -> None:
        a, r, t = self.alpha, self.radius, self.sector_deg
        if a is not None and not (math.isfinite(a) and a >= 0):
            raise ConfigError(None, "pole_region.alpha", f"must be >= 0 rad/s, got {a}", _FIX)
        if r is not None and not (math.isfinite(r) and r > 0):
            raise ConfigError(None, "pole_region.radius", f"must be > 0 rad/s, got {r}", _FIX)
        if t is not None and not (math.isfinite(t) and 0 < t < 90):
            raise ConfigError(None, "pole_region.sector", f"must be in (0, 90) deg, got {t}", _FIX)
        if a is not None and r is not None and a >= r:
            raise ConfigError(
                None, "pole_region", f"alpha = {a} >= radius = {r}: the region is empty", _FIX
            )

    @classmethod
    def parse(cls, text: str) -> PoleRegion:
        """Read ``alpha=A,radius=R,sector=DEG`` (any subset, in any order).

        Raises
        ------
        ConfigError
            Naming the unknown key or the malformed value.
        """
        vals: dict[str, float] = {}
        for part in (p.strip() for p in text.split(",")):
            if not part:
                continue
            key, sep, val = part.partition("=")
            key = key.strip()
            if not sep or key not in _KEYS:
                raise ConfigError(None, "pole_region", f"cannot read {part!r}", _FIX)
            try:
                vals[key] = float(val)
            except ValueError as exc:
                raise ConfigError(
                    None, f"pole_region.{key}", f"not a number: {val!r}", _FIX
                ) from exc
        if not vals:
            raise ConfigError(None, "pole_region", "empty region", _FIX)
        return cls(vals.get("alpha"), vals.get("radius"), vals.get("sector"))

    @property
    def empty(self) -> bool:
        """True when no constraint is given (the whole left half-plane)."""
        return self.alpha is None and self.radius is None and self.sector_deg is None

    def with_margin(self, alpha0: float) -> PoleRegion:
        """The region intersected with Re s <= -alpha0 (rad/s)."""
        a = alpha0 if self.alpha is None else max(self.alpha, alpha0)
        return PoleRegion(a, self.radius, self.sector_deg)

    def characteristic(self, scale: float = 1.0) -> list[tuple[np.ndarray, np.ndarray]]:
        """The (L, M) pairs of each sub-region for poles divided by ``scale`` (rad/s)."""
        out: list[tuple[np.ndarray, np.ndarray]] = []
        if self.alpha is not None:
            out.append((np.array([[2.0 * self.alpha / scale]]), np.array([[1.0]])))
        if self.radius is not None:
            out.append((-self.radius / scale * np.eye(2), np.array([[0.0, 1.0], [0.0, 0.0]])))
        if self.sector_deg is not None:
            t = math.radians(self.sector_deg)
            s, c = math.sin(t), math.cos(t)
            out.append((np.zeros((2, 2)), np.array([[s, c], [-c, s]])))
        return out

    def violation(self, poles: np.ndarray) -> float:
        """Largest violation of the region by ``poles`` (rad/s; <= 0 when all lie inside)."""
        p = np.asarray(poles, dtype=complex).ravel()
        if p.size == 0:
            return -math.inf
        worst = [np.max(p.real)]
        if self.alpha is not None:
            worst.append(np.max(p.real + self.alpha))
        if self.radius is not None:
            worst.append(np.max(np.abs(p) - self.radius))
        if self.sector_deg is not None:
            t = math.radians(self.sector_deg)
            worst.append(np.max(np.abs(p.imag) * math.cos(t) + p.real * math.sin(t)))
        return float(max(worst))

    def contains(self, poles: np.ndarray, rtol: float = 1e-6) -> bool:
        """All ``poles`` inside the region, to ``rtol`` times their magnitude."""
        p = np.asarray(poles, dtype=complex).ravel()
        tol = rtol * max(1.0, float(np.max(np.abs(p)))) if p.size else 0.0
        return self.violation(p) <= tol

    def real_pole_inside(self, p: float, margin: float = INSIDE_MARGIN) -> float:
        """A real pole s = -q (rad/s) strictly inside the region, as near as ``margin`` allows
        to s = -p: ``p`` itself when inside, else ``(1 + margin) alpha`` or
        ``radius / (1 + margin)``."""
        q = p
        if self.alpha is not None and q < self.alpha:
            q = (1.0 + margin) * self.alpha
        if self.radius is not None and q > self.radius:
            q = self.radius / (1.0 + margin)
        return q

    def as_dict(self) -> dict[str, float | None]:
        return {"alpha": self.alpha, "radius": self.radius, "sector_deg": self.sector_deg}


def move_weight_pole(spec: WeightSpec, region: PoleRegion) -> WeightSpec:
    """The first-order weight with its pole moved into ``region``, crossover kept.

    A weight's pole is a pole of the weighted closed loop that no controller moves. When it
    lies outside the region, the weight is redrawn with the pole just inside the region's
    boundary (:meth:`PoleRegion.real_pole_inside`), keeping the crossover and the asymptote on
    the crossover's side of the pole: a low-pass weight (pole below crossover) keeps its HFG,
    a high-pass one keeps its LFG.

    Parameters
    ----------
    spec : WeightSpec
    region : PoleRegion

    Returns
    -------
    WeightSpec
        ``spec`` itself when it has no pole or the pole already lies inside.
    """
    p = spec.pole
    if p is None or p == 0.0 or spec.crossover is None:
        return spec
    q = region.real_pole_inside(p)
    if q == p:
        return spec
    wc, lo, hi = spec.crossover, spec.lfg, spec.hfg
    src = f"{spec.source}; pole moved from {p:.6g} to {q:.6g} rad/s for the pole region"
    if p < wc:
        # p^2 = wc^2 (1 - h^2) / (l^2 - 1): solve for l
        lo = math.sqrt(1.0 + wc**2 * (1.0 - hi**2) / q**2)
    else:
        hi = math.sqrt(1.0 + q**2 * (1.0 - lo**2) / wc**2)
    return WeightSpec(lfg=lo, hfg=hi, crossover=wc, source=src)
