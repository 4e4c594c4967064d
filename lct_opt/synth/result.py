"""The result of an H-inf synthesis, its verification, its file, and controller reduction.

Owns ``HinfResult`` (returned by both routes), the controller file format and balanced
truncation. Must not call a synthesis backend: every figure is recomputed from the matrices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

from lct_opt.controllers.feedback import StateSpaceController
from lct_opt.io.errors import ConfigError, SynthesisError
from lct_opt.synth.analysis import (
    Margins,
    StateSpaceData,
    hinf_norm,
    is_stable,
    lft,
    loop_margins,
    series,
)
from lct_opt.synth.plant import ControllerMatrices, GeneralizedPlant, mixed_sensitivity
from lct_opt.synth.weights import HinfWeights


@dataclass(frozen=True, eq=False)
class HinfResult:
    r"""An H-inf controller with solver-independent figures of merit.

    The controller is :math:`u = K(s)\, e`, with e = r - theta_A in deg and u = u_c in V.
    ``hinf_norm`` is the H-inf norm of the closed loop :math:`T_{zw} = F_l(P, K)` of the design
    plant, recomputed here (sweep + Hamiltonian test), never a number the solver reported; the
    synthesis certifies ``hinf_norm <= gamma``. Margins are those of L = K P on the
    **unshifted** plant.

    Attributes
    ----------
    controller : StateSpaceController
        K from e [deg] to u_c [V], continuous time.
    gamma : float
        Level the controller was synthesized for (the solver's certified bound), 1.
    gamma_opt : float
        The route's estimate of the optimal level (before any back-off), 1.
    hinf_norm : float
        ||T_zw||_inf of the design closed loop, recomputed, 1.
    peak_frequency : float
        Frequency of that peak, rad/s.
    closed_loop_poles : ndarray
        Poles of the design closed loop, rad/s.
    stable : bool
        Design closed loop stable.
    stable_true_plant : bool
        Closed loop with the unshifted plant stable (True when not applicable).
    hinf_norm_true_plant : float
        ||T_zw||_inf with the unshifted plant (nan when not applicable).
    gain_margin : float
        Of L = K P (unshifted), 1 (nan when not applicable).
    phase_margin_deg : float
        Of L, deg.
    crossover : float
        Gain crossover of L, rad/s.
    method : str
        ``"riccati"`` or ``"lmi"`` (with the variant, e.g. ``"lmi-df"``).
    solve_time_s : float
        Wall time of the solver call(s), s.
    conditioning : dict
        Condition figures: plant scaling, solver (reciprocal) conditions, X/Y or Lyapunov
        matrices, and ``controller_A_cond`` / ``controller_eig_ratio`` of the realisation.
    weights : HinfWeights or None
    options : dict
        The plant and solver options, for provenance.
    notes : tuple of str
        Things the caller should know (back-off steps, bound activity, ...).
    designed_for : dict
        The plant it was designed for: ``plant_hash`` (:attr:`PlantParams.hash`),
        ``model_hash`` and ``model_file`` (as outputs name it).
    loop_poles : ndarray
        Poles of the feedback loop the telescope runs: the unshifted 7-state plant with the
        controller (no weights), rad/s; empty when the plant is not known.
    h2_norm : float
        H2/H-inf route: the stationary standard deviation of the pointing error under the
        design scenario's wind (linearised torque), recomputed by the stationary analysis
        (discrete Lyapunov solve of the simulated loop), arcsec; nan otherwise.
    h2_norm_continuous : float
        The same H2 norm of the continuous design loop (continuous Lyapunov solve), arcsec.
    h2_bound : float
        The LMI's certificate on that H2 norm, arcsec (nan when not an H2 design).
    gamma_max : float
        The bound imposed on the mixed-sensitivity norm, 1 (nan when none).
    design : dict
        The LMI design's extra requests: ``pole_region``, ``gain_bound``, ``scenario``.
    """

    controller: StateSpaceController
    gamma: float
    gamma_opt: float
    hinf_norm: float
    peak_frequency: float
    closed_loop_poles: np.ndarray
    stable: bool
    stable_true_plant: bool
    hinf_norm_true_plant: float
    gain_margin: float
    phase_margin_deg: float
    crossover: float
    method: str
    solve_time_s: float
    conditioning: dict[str, float] = field(default_factory=dict)
    weights: HinfWeights | None = None
    options: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    designed_for: dict[str, Any] = field(default_factory=dict)
    loop_poles: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    h2_norm: float = math.nan
    h2_norm_continuous: float = math.nan
    h2_bound: float = math.nan
    gamma_max: float = math.nan
    design: dict[str, Any] = field(default_factory=dict)

    @property
    def order(self) -> int:
        return self.controller.order

    def matrices(self) -> StateSpaceData:
        """The controller's (A, B, C, D): e [deg] -> u_c [V]."""
        K = self.controller
        return StateSpaceData(K.A, K.B, K.C, K.D)

    def to_dict(self) -> dict[str, Any]:
        """The controller file as a JSON-able dictionary (matrices and figures of merit)."""
        return self.file_controller().to_dict()

    def file_controller(self) -> StateSpaceController:
        """The controller with the figures of merit as its metadata, as its file holds it."""
        K = self.controller
        return StateSpaceController(K.A, K.B, K.C, K.D, K.source, self._metadata())

    def _metadata(self) -> dict[str, Any]:
        return {
            "gamma": self.gamma,
            "gamma_opt": self.gamma_opt,
            "hinf_norm": self.hinf_norm,
            "peak_frequency_rad_s": _num(self.peak_frequency),
            "stable": self.stable,
            "stable_true_plant": self.stable_true_plant,
            "hinf_norm_true_plant": _num(self.hinf_norm_true_plant),
            "gain_margin": _num(self.gain_margin),
            "phase_margin_deg": _num(self.phase_margin_deg),
            "crossover_rad_s": _num(self.crossover),
            "closed_loop_poles": [[float(p.real), float(p.imag)] for p in self.closed_loop_poles],
            "method": self.method,
            "conditioning": {k: _num(v) for k, v in self.conditioning.items()},
            "weights": None if self.weights is None else self.weights.as_dict(),
            "options": _jsonable(self.options),
            "notes": list(self.notes),
            "designed_for": dict(self.designed_for),
            "loop_poles": _pairs(self.loop_poles),
            "h2_norm": _num(self.h2_norm),
            "h2_norm_continuous": _num(self.h2_norm_continuous),
            "h2_bound": _num(self.h2_bound),
            "gamma_max": _num(self.gamma_max),
            "design": _jsonable(self.design),
        }

    def to_json(self) -> str:
        """The controller file's text (see :func:`lct_opt.controllers.feedback.load_controller`)."""
        return self.file_controller().to_json()

    def save(self, path: str | Path) -> Path:
        """Write the controller file atomically."""
        return self.file_controller().save(path)


def _pairs(poles: np.ndarray) -> list[list[float]]:
    """Poles as [[re, im], ...], rad/s."""
    return [[float(p.real), float(p.imag)] for p in np.asarray(poles, complex).ravel()]


def loop_poles(
    plant: tuple[np.ndarray, np.ndarray, np.ndarray], K: tuple[np.ndarray, ...]
) -> np.ndarray:
    """Poles of u = K(s) e, e = -y around the plant (A, B, C), sorted by real part, rad/s."""
    Ap, Bp, Cp = plant
    Ak, Bk, Ck, Dk = K
    Acl = np.block([[Ap - Bp @ Dk @ Cp, Bp @ Ck], [-Bk @ Cp, Ak]])
    ev = np.linalg.eigvals(Acl)
    return ev[np.lexsort((ev.imag, ev.real))]


def _num(v: float) -> float | str:
    """JSON has no inf/nan: write them as strings."""
    v = float(v)
    if math.isfinite(v):
        return v
    return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float):
        return _num(x)
    if isinstance(x, int | str | bool) or x is None:
        return x
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    return str(x)


# --------------------------------------------------------------------------- verification


UNSTABLE_NOTE = (
    "the controller does NOT stabilize the unshifted plant (closed loop with the free "
    "integrator has a pole with Re s >= 0): do not simulate it"
)


def true_plant_generalized(gp: GeneralizedPlant) -> GeneralizedPlant | None:
    """The generalized plant rebuilt around the unshifted plant (None if not available)."""
    if gp.plant_true is None or gp.weights is None:
        return None
    return mixed_sensitivity(*gp.plant_true, gp.weights)


def make_result(
    gp: GeneralizedPlant,
    Ak: np.ndarray,
    Bk: np.ndarray,
    Ck: np.ndarray,
    Dk: np.ndarray,
    *,
    gamma: float,
    gamma_opt: float,
    method: str,
    solve_time_s: float,
    conditioning: dict[str, float],
    options: dict[str, Any],
    notes: tuple[str, ...] = (),
    norm_rtol: float = 1e-7,
) -> HinfResult:
    """Verify a design-coordinate controller and package it as an :class:`HinfResult`.

    Parameters
    ----------
    gp : GeneralizedPlant
        The (scaled) plant the controller was designed on.
    Ak, Bk, Ck, Dk : ndarray
        Controller in design coordinates (scaled y to scaled u).
    gamma, gamma_opt : float
        Certified level and optimal-level estimate from the solver.
    method : str
    solve_time_s : float
    conditioning : dict
        Solver conditioning figures; the plant's and the controller's are added.
    options : dict
    notes : tuple of str
    norm_rtol : float
        Relative accuracy of the recomputed norm.
    """
    Ak, Bk, Ck, Dk = (np.atleast_2d(np.asarray(M, float)) for M in (Ak, Bk, Ck, Dk))
    if not all(np.all(np.isfinite(M)) for M in (Ak, Bk, Ck, Dk)):
        raise SynthesisError(f"{method}: the controller has non-finite entries")
    cl = lft(gp.A, gp.B, gp.C, gp.D, Ak, Bk, Ck, Dk, gp.nu, gp.ny)
    poles = np.linalg.eigvals(cl.A)
    stable = is_stable(cl.A)
    nr = hinf_norm(cl.A, cl.B, cl.C, cl.D, rtol=norm_rtol)
    Kp = gp.unscale_controller(Ak, Bk, Ck, Dk)
    cond = dict(gp.conditioning)
    cond.update(conditioning)
    cond.update(controller_conditioning(Kp[0]))
    true = _on_true_plant(gp, Kp)
    lp = np.zeros(0, complex) if gp.plant_true is None else loop_poles(gp.plant_true, Kp)
    K = StateSpaceController(*Kp, source=f"synthesized ({method})")
    notes = notes if true.stable else (*notes, UNSTABLE_NOTE)
    return HinfResult(
        controller=K,
        gamma=float(gamma),
        gamma_opt=float(gamma_opt),
        hinf_norm=nr.value,
        peak_frequency=nr.peak_frequency,
        closed_loop_poles=poles,
        stable=stable,
        stable_true_plant=true.stable,
        hinf_norm_true_plant=true.hinf_norm,
        gain_margin=true.gain_margin,
        phase_margin_deg=true.phase_margin_deg,
        crossover=true.crossover,
        method=method,
        solve_time_s=float(solve_time_s),
        conditioning=cond,
        weights=gp.weights,
        options=options,
        notes=notes,
        loop_poles=lp,
    )


@dataclass(frozen=True)
class _TruePlantFigures:
    """A controller on the unshifted plant (see :class:`HinfResult` for the meanings).

    Attributes
    ----------
    stable : bool
        True also when there is no unshifted plant to check.
    hinf_norm : float
        1; NaN without an unshifted plant, inf when unstable.
    gain_margin, phase_margin_deg, crossover : float
        Of L = K P: 1, deg, rad/s; NaN without an unshifted plant.
    """

    stable: bool = True
    hinf_norm: float = math.nan
    gain_margin: float = math.nan
    phase_margin_deg: float = math.nan
    crossover: float = math.nan


def _on_true_plant(gp: GeneralizedPlant, K: ControllerMatrices) -> _TruePlantFigures:
    """Stability, closed-loop norm and loop margins of the physical controller ``K`` on the
    unshifted plant of ``gp`` (the defaults when ``gp`` has none)."""
    gtrue = true_plant_generalized(gp)
    if gtrue is None or gp.plant_true is None:
        return _TruePlantFigures()
    clt = lft(gtrue.A, gtrue.B, gtrue.C, gtrue.D, *K, gtrue.nu, gtrue.ny)
    stable = is_stable(clt.A)
    norm = hinf_norm(clt.A, clt.B, clt.C, clt.D, rtol=1e-6).value if stable else math.inf
    Ap, Bp, Cp = gp.plant_true
    mg: Margins = loop_margins(series(Ap, Bp, Cp, np.zeros((1, 1)), *K))
    return _TruePlantFigures(stable, norm, mg.gain_margin, mg.phase_margin_deg, mg.crossover)


def controller_conditioning(Ak: np.ndarray) -> dict[str, float]:
    """Condition figures of a controller realisation: cond(A_K), eigenvalue spread."""
    if Ak.shape[0] == 0:
        return {"controller_A_cond": 1.0, "controller_eig_ratio": 1.0}
    ev = np.abs(np.linalg.eigvals(Ak))
    ev = ev[ev > 0]
    return {
        "controller_A_cond": float(np.linalg.cond(Ak)),
        "controller_eig_ratio": float(ev.max() / ev.min()) if ev.size else math.inf,
    }


# --------------------------------------------------------------------------- reduction


@dataclass(frozen=True, eq=False)
class ReductionResult:
    """A reduced controller and what the reduction cost.

    Attributes
    ----------
    controller : StateSpaceController
        Reduced K, e [deg] -> u_c [V].
    order : int
        Its order.
    kept_slow : int
        States kept unreduced because they are unstable or slow (|Re s| < slow_limit).
    hankel_singular_values : ndarray
        Of the reduced (stable, fast) part, descending.
    hinf_norm : float
        Closed-loop norm with the reduced controller on the design plant (inf if unstable).
    hinf_norm_full : float
        The same with the full controller.
    norm_loss : float
        hinf_norm / hinf_norm_full - 1.
    stable : bool
        Design closed loop stable with the reduced controller.
    """

    controller: StateSpaceController
    order: int
    kept_slow: int
    hankel_singular_values: np.ndarray
    hinf_norm: float
    hinf_norm_full: float
    norm_loss: float
    stable: bool


def _split_slow(A: np.ndarray, B: np.ndarray, C: np.ndarray, slow: float) -> tuple:
    """Block-diagonalise A into a slow/unstable part (Re s > -slow) and a fast stable part."""
    T, Z, k = scipy.linalg.schur(A, output="real", sort=lambda re, im: re > -slow)
    n = A.shape[0]
    if k in (0, n):
        Bt, Ct = Z.T @ B, C @ Z
        return (T[:k, :k], Bt[:k], Ct[:, :k]), (T[k:, k:], Bt[k:], Ct[:, k:])
    # Solve T11 X - X T22 = -T12 to decouple the blocks.
    X = scipy.linalg.solve_sylvester(T[:k, :k], -T[k:, k:], -T[:k, k:])
    S = np.eye(n)
    S[:k, k:] = X
    Si = np.eye(n)
    Si[:k, k:] = -X
    Tt = Si @ T @ S
    Bt = Si @ Z.T @ B
    Ct = C @ Z @ S
    return (Tt[:k, :k], Bt[:k], Ct[:, :k]), (Tt[k:, k:], Bt[k:], Ct[:, k:])


def _balanced_truncation(A: np.ndarray, B: np.ndarray, C: np.ndarray, r: int) -> tuple:
    """Square-root balanced truncation of a stable system to order r."""
    n = A.shape[0]
    if r >= n or n == 0:
        return A, B, C, np.zeros(0)
    _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    As, Bs, Cs = A * sc[None, :] / sc[:, None], B / sc[:, None], C * sc[None, :]
    P = scipy.linalg.solve_continuous_lyapunov(As, -Bs @ Bs.T)
    Q = scipy.linalg.solve_continuous_lyapunov(As.T, -Cs.T @ Cs)

    def factor(M: np.ndarray) -> np.ndarray:
        w, U = np.linalg.eigh((M + M.T) / 2)
        w = np.clip(w, 0.0, None)
        return U * np.sqrt(w)[None, :]

    Lp, Lq = factor(P), factor(Q)
    U, s, Vt = np.linalg.svd(Lq.T @ Lp)
    sr = s[:r]
    if sr.size and sr[-1] <= 0:
        raise SynthesisError("balanced truncation: the requested order exceeds the minimal order")
    Tl = (U[:, :r] / np.sqrt(sr)[None, :]).T @ Lq.T
    Tr = Lp @ Vt[:r].T / np.sqrt(sr)[None, :]
    return Tl @ As @ Tr, Tl @ Bs, Cs @ Tr, s


def reduce(
    result: HinfResult, order: int, gp: GeneralizedPlant | None = None, slow_limit: float = 1e-2
) -> ReductionResult:
    """Balanced truncation of the controller, keeping its unstable and slow part whole.

    Poles with Re s > -``slow_limit`` (the near-integrator of the W1 pole, any unstable pole)
    are separated by an ordered Schur form and a Sylvester equation and kept; the fast stable
    part is balanced and truncated. D is kept (no singular-perturbation matching).

    Parameters
    ----------
    result : HinfResult
    order : int
        Total order of the reduced controller (>= the slow part's order).
    gp : GeneralizedPlant, optional
        The design plant, to report the closed-loop norm; rebuilt from the result's options
        and weights when omitted.
    slow_limit : float
        Threshold on -Re s below which a pole counts as slow, rad/s.

    Returns
    -------
    ReductionResult
    """
    from lct_opt.synth.plant import PlantOptions, build_generalized_plant

    K = result.matrices()
    n = K.A.shape[0]
    if not (0 <= order <= n):
        raise ConfigError(
            None,
            "order",
            f"must be between 0 and {n}, got {order}",
            "give the reduced controller's order",
        )
    (As_, Bs_, Cs_), (Af, Bf, Cf) = _split_slow(K.A, K.B, K.C, slow_limit)
    ks = As_.shape[0]
    if order < ks:
        raise SynthesisError(
            f"order {order} is below the {ks} slow/unstable controller states that must be kept "
            f"(poles with Re s > -{slow_limit} rad/s); ask for order >= {ks}"
        )
    Ar, Br, Cr, hsv = _balanced_truncation(Af, Bf, Cf, order - ks)
    A = scipy.linalg.block_diag(As_, Ar)
    B = np.vstack([Bs_, Br])
    C = np.hstack([Cs_, Cr])
    src = result.controller.source
    Kr = StateSpaceController(A, B, C, K.D, source=f"{src}, reduced to order {A.shape[0]}")
    if gp is None:
        popts = result.options.get("plant")
        gp = build_generalized_plant(
            result.weights, PlantOptions(**popts) if isinstance(popts, dict) else None
        )
    g = gp.unscaled()
    cl_full = lft(g.A, g.B, g.C, g.D, K.A, K.B, K.C, K.D, g.nu, g.ny)
    cl_red = lft(g.A, g.B, g.C, g.D, A, B, C, K.D, g.nu, g.ny)
    stable = is_stable(cl_red.A)
    full = hinf_norm(cl_full.A, cl_full.B, cl_full.C, cl_full.D).value
    red = hinf_norm(cl_red.A, cl_red.B, cl_red.C, cl_red.D).value if stable else math.inf
    return ReductionResult(Kr, A.shape[0], ks, np.asarray(hsv), red, full, red / full - 1.0, stable)
