"""Options of the LMI route and the controller a route hands back; no cvxpy, no solving.

Owns :class:`LmiOptions` (validated when built) and :class:`ScaledController`, shared by the
entry point :mod:`lct_opt.synth.lmi` and the disturbance-feedforward route
:mod:`lct_opt.synth.lmi_df`. Must not import cvxpy or formulate a problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lct_opt.io.errors import ConfigError
from lct_opt.synth.region import PoleRegion

STRUCTURES = ("auto", "general", "df")


@dataclass(frozen=True)
class LmiOptions:
    """Options of the LMI route.

    Attributes
    ----------
    structure : str
        ``"general"``: the full-order output-feedback LMI in Scherer's change of variables
        (X, Y, A^, B^, C^, D^); ``"df"``: the disturbance-feedforward reduction (valid when D21
        is square and invertible and A - B1 D21^-1 C2 is stable: the output-feedback optimum
        equals the full-information one, solved as a one-Lyapunov-matrix LMI and realised with
        an observer of w; its controller cancels every mode of A - B1 D21^-1 C2, so it cannot
        hold a pole region and fails on the plant's free integrator); ``"auto"`` is
        ``"general"``.
    frequency_scale : float or None
        alpha of the exact frequency scaling s -> alpha s (H-inf norms are invariant), rad/s;
        None picks the largest |eigenvalue| of A (``df``) or a tenth of it (``general``).
    bound : float
        Bound kappa on the Lyapunov variables in the current coordinates (Y <= kappa I) at the
        first pass, 1. Small bounds keep the first SDP well-posed.
    bound_max : float
        Largest bound; the ``df`` route multiplies the bound by ``bound_growth`` each pass up to
        this, 1.
    bound_growth : float
        Growth of the bound per pass, 1.
    rescale_iterations : int
        Coordinate re-balancing passes of the ``df`` route: after each solve the state is
        whitened with the Lyapunov matrix found, and the SDP is solved again.
    rescale_rtol : float
        Stop re-balancing when gamma improves by less than this (relative).
    coupling_margin : float
        ``general`` route: [[Y, I], [I, X]] >= margin I, which keeps I - XY well away from
        singular for the controller reconstruction, 1.
    strictness : float
        Margin eps of the strict LMIs (M <= -eps I), 1.
    backoff : float
        Final gamma = backoff * gamma_opt; the SDP is re-solved at that fixed gamma for the
        best-conditioned Lyapunov matrix (smallest bound), 1 to skip.
    verify_rtol : float
        A controller is accepted when its recomputed closed-loop norm <= gamma (1 + rtol).
    time_limit_s : float
        Clarabel's time limit per SDP, s.
    gamma_max : float or None
        Largest acceptable gamma, 1: the SDP is constrained to gamma <= gamma_max and an
        infeasible SDP raises SynthesisError naming it. None: no bound.
    require_verified : bool
        Raise SynthesisError when no controller passes the independent check; with False the
        best candidate certified at the full-information level is returned, with a note and
        its honest recomputed norm.
    passes : int
        ``general`` route: most SDP passes; each re-balances the state coordinates with the
        X and Y of the previous one (T^T X T = T^-1 Y T^-T diagonal).
    warmup_passes : int
        ``general`` route: passes at the first bound before it grows.
    constrained_passes : int
        ``general`` route: most passes of a constrained problem (pole region, H2 objective,
        gamma or gain bound), which starts from the coordinates of the unconstrained passes.
    pass_growth : float
        ``general`` route: growth of the bound per pass after the warm-up (and its shrink
        after a failed solve), 1.
    stability_margin : float
        ``general`` route: every closed-loop pole satisfies Re s <= -stability_margin, rad/s.
        With the plant's free integrator kept (no shift), this keeps the loop away from the
        cancellation the optimum tends to; it must lie below the weights' own poles.
    region : PoleRegion
        ``general`` route: an LMI pole region for every closed-loop pole (empty: none).
    h2_reference_scales : tuple of float
        H2/H-inf design: the reference r enters scaled by s and z1..z3 leave scaled by 1/s,
        which leaves the H-inf channel's norm unchanged but shrinks its Lyapunov matrix by
        s^2. With one Lyapunov matrix for both channels, the H2 certificate also pays for the
        state energy the reference excites; a smaller s lowers that share until the channels
        conflict the other way (the torque model's states, observed by z). The scales are
        tried in turn; the first that gives a verified controller is kept. 1.
    """

    structure: str = "auto"
    frequency_scale: float | None = None
    bound: float = 1e3
    bound_max: float = 1e6
    bound_growth: float = 10.0
    rescale_iterations: int = 10
    rescale_rtol: float = 1e-4
    coupling_margin: float = 1e-6
    strictness: float = 1e-9
    backoff: float = 1.0
    verify_rtol: float = 1e-3
    time_limit_s: float = 30.0
    gamma_max: float | None = None
    require_verified: bool = True
    passes: int = 16
    warmup_passes: int = 4
    constrained_passes: int = 8
    pass_growth: float = 2.0
    stability_margin: float = 1e-4
    region: PoleRegion = PoleRegion()
    h2_reference_scales: tuple[float, ...] = (0.3, 1.0, 0.1)

    def __post_init__(self) -> None:
        if self.structure not in STRUCTURES:
            raise ConfigError(
                None,
                "structure",
                f"unknown {self.structure!r}",
                f"use one of {', '.join(STRUCTURES)}",
            )
        if self.frequency_scale is not None and not self.frequency_scale > 0:
            raise ConfigError(None, "frequency_scale", "must be > 0 or None", "give rad/s")
        if not (
            1 < self.bound <= self.bound_max
            and self.bound_growth >= 1
            and self.strictness > 0
            and self.coupling_margin >= 0
        ):
            raise ConfigError(
                None,
                "bound/strictness",
                "need 1 < bound <= bound_max, bound_growth >= 1, strictness > 0",
                "use bound = 1e3, bound_max = 1e6, strictness = 1e-9",
            )
        if self.backoff < 1 or self.verify_rtol < 0 or self.rescale_iterations < 1:
            raise ConfigError(
                None,
                "backoff",
                "need backoff >= 1, verify_rtol >= 0, rescale_iterations >= 1",
                "use the defaults",
            )
        if not self.time_limit_s > 0:
            raise ConfigError(None, "time_limit_s", "must be > 0", "give seconds")
        if (
            min(self.passes, self.constrained_passes) < 1
            or self.warmup_passes < 0
            or not self.pass_growth >= 1
        ):
            raise ConfigError(
                None,
                "passes",
                "need passes >= 1, warmup_passes >= 0, pass_growth >= 1",
                "use passes = 16, warmup_passes = 4, pass_growth = 2",
            )
        if not self.h2_reference_scales or not all(
            math.isfinite(v) and v > 0 for v in self.h2_reference_scales
        ):
            raise ConfigError(
                None, "h2_reference_scales", "need one or more scales > 0", "use (0.3, 1.0, 0.1)"
            )
        if not (math.isfinite(self.stability_margin) and self.stability_margin >= 0):
            raise ConfigError(None, "stability_margin", "must be finite and >= 0 rad/s", "use 1e-4")


@dataclass(frozen=True, eq=False)
class ScaledController:
    """A route's controller in the frequency-scaled coordinates (s -> alpha s), with its levels.

    Attributes
    ----------
    Ak, Bk, Ck, Dk : ndarray
        Controller from scaled y to scaled u; ``alpha Ak``, ``alpha Bk`` undo the frequency
        scaling.
    gamma : float
        Level of this controller (after any back-off), 1.
    gamma_opt : float
        The SDP's minimum, 1.
    conditioning : dict
        The route's conditioning figures (Lyapunov matrices, coordinates, passes).
    """

    Ak: np.ndarray
    Bk: np.ndarray
    Ck: np.ndarray
    Dk: np.ndarray
    gamma: float
    gamma_opt: float
    conditioning: dict[str, float]
