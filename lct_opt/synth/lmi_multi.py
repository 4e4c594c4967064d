"""Multi-objective output-feedback LMIs with one Lyapunov matrix (Scherer, Gahinet & Chilali).

Owns the channels of a multi-objective plant, Scherer's change of variables for H-inf and H2
channels and LMI pole regions, the controller reconstruction and the re-balanced passes with
their independent check of every candidate. Must not build a generalized plant (that is
:mod:`lct_opt.synth.lmi_plant`), call SLICOT or build an :class:`HinfResult`.

Reference: C. Scherer, P. Gahinet, M. Chilali, "Multiobjective output-feedback control via
LMI optimization", IEEE TAC 42(7), 1997; M. Chilali, P. Gahinet, "H-inf design with pole
placement constraints: an LMI approach", IEEE TAC 41(3), 1996.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from lct_opt.io.errors import SynthesisError
from lct_opt.synth._sdp import SOLVED, solve_sdp, sym
from lct_opt.synth.analysis import hinf_norm, is_stable, lft
from lct_opt.synth.lmi_options import LmiOptions
from lct_opt.synth.region import PoleRegion

CHANNEL_KINDS = ("hinf", "h2")


@dataclass(frozen=True)
class Channel:
    """One closed-loop map w_j -> z_j of a multi-objective plant.

    Attributes
    ----------
    kind : {"hinf", "h2"}
    inputs : tuple of int
        Columns of B1 (exogenous inputs) of the channel.
    outputs : tuple of int
        Rows of C1 (performance outputs) of the channel.
    level : float or None
        Fixed bound on the channel's norm (H-inf: gamma; H2: the norm itself, not squared),
        in the channel's units; None for the one channel whose norm is minimised.
    name : str
    """

    kind: str
    inputs: tuple[int, ...]
    outputs: tuple[int, ...]
    level: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in CHANNEL_KINDS:
            raise ValueError(f"channel kind must be one of {CHANNEL_KINDS}, got {self.kind!r}")
        if self.level is not None and not self.level > 0:
            raise ValueError(f"channel {self.name}: level must be > 0, got {self.level}")


@dataclass(frozen=True, eq=False)
class MultiPlant:
    r"""A generalized plant with several exogenous channels and D22 = 0.

    .. math::

        \dot x = A x + B_1 w + B_2 u, \quad z = C_1 x + D_{11} w + D_{12} u, \quad
        y = C_2 x + D_{21} w

    Attributes
    ----------
    A, B1, B2, C1, C2, D11, D12, D21 : ndarray
        The blocks, physical units (u in V, y in deg).
    channels : tuple of Channel
        Exactly one has ``level = None``: the objective.
    region : PoleRegion
        Where every closed-loop pole must lie (including the fixed modes of weights and
        disturbance models, which must already lie inside).
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    channels: tuple[Channel, ...]
    region: PoleRegion = field(default_factory=PoleRegion)

    def __post_init__(self) -> None:
        free = [c for c in self.channels if c.level is None]
        if len(free) != 1:
            raise ValueError("exactly one channel must have level None (the objective)")

    @property
    def n(self) -> int:
        return int(self.A.shape[0])

    @property
    def objective(self) -> Channel:
        return next(c for c in self.channels if c.level is None)

    def channel_blocks(self, c: Channel) -> dict[str, np.ndarray]:
        """(B, C, D11, D12, D21) of one channel."""
        i, o = list(c.inputs), list(c.outputs)
        return {
            "B": self.B1[:, i],
            "C": self.C1[o],
            "D11": self.D11[np.ix_(o, i)],
            "D12": self.D12[o],
            "D21": self.D21[:, i],
        }

    def closed_loop(self, K: tuple[np.ndarray, ...]) -> Any:
        """The closed loop w -> z with controller K = (Ak, Bk, Ck, Dk) (all channels)."""
        B = np.hstack([self.B1, self.B2])
        C = np.vstack([self.C1, self.C2])
        nu, ny = self.B2.shape[1], self.C2.shape[0]
        D = np.block([[self.D11, self.D12], [self.D21, np.zeros((ny, nu))]])
        Ak, Bk, Ck, Dk = K
        return lft(self.A, B, C, D, Ak, Bk, Ck, Dk, nu, ny)


@dataclass(frozen=True, eq=False)
class MultiSolution:
    """The best verified controller of the passes, with its certificates.

    Attributes
    ----------
    K : tuple of ndarray
        (Ak, Bk, Ck, Dk), y [deg] -> u [V], physical frequency.
    certificate : float
        The SDP's bound on the objective channel's norm.
    norms : dict
        Independently recomputed norm of every channel (by name).
    poles : ndarray
        Closed-loop poles of the multi-objective plant, rad/s.
    passes : list of dict
        One summary per solved pass (bound, certificate, verified).
    conditioning : dict
    coordinates : ndarray
        The state coordinates x = T x~ after the last pass (a warm start for another solve).
    bound : float
        The bound after the last pass.
    starts : tuple of (ndarray, float)
        Coordinates and bound after each verified pass, latest first (warm starts to retry).
    """

    K: tuple[np.ndarray, ...]
    certificate: float
    norms: dict[str, float]
    poles: np.ndarray
    passes: list[dict[str, float]]
    conditioning: dict[str, float]
    coordinates: np.ndarray
    bound: float
    starts: tuple[tuple[np.ndarray, float], ...] = ()


# --------------------------------------------------------------------------- the LMIs


def _psi(b: dict[str, Any], v: dict[str, Any], cp: Any) -> Any:
    """Pi_1^T X_cl A_cl Pi_1 = [[AY + B2 C^, A + B2 D^ C2], [A^, XA + B^ C2]]."""
    A, B2, C2 = b["A"], b["B2"], b["C2"]
    return cp.bmat(
        [
            [A @ v["Y"] + B2 @ v["Ch"], A + B2 @ v["Dh"] @ C2],
            [v["Ah"], v["X"] @ A + v["Bh"] @ C2],
        ]
    )


def _hinf_lmi(b: dict[str, Any], cb: dict[str, Any], v: dict[str, Any], g: Any, cp: Any) -> Any:
    """The bounded-real LMI of one channel in the change of variables (must be < 0)."""
    B2, C2 = b["B2"], b["C2"]
    B, C, D11, D12, D21 = cb["B"], cb["C"], cb["D11"], cb["D12"], cb["D21"]
    X, Y, Bh, Ch, Dh = v["X"], v["Y"], v["Bh"], v["Ch"], v["Dh"]
    psi = _psi(b, v, cp)
    Bcl = cp.vstack([B + B2 @ Dh @ D21, X @ B + Bh @ D21])
    Ccl = cp.hstack([C @ Y + D12 @ Ch, C + D12 @ Dh @ C2])
    Dcl = D11 + D12 @ Dh @ D21
    nw, nz = B.shape[1], C.shape[0]
    return cp.bmat(
        [
            [psi + psi.T, Bcl, Ccl.T],
            [Bcl.T, -g * np.eye(nw), Dcl.T],
            [Ccl, Dcl, -g * np.eye(nz)],
        ]
    )


def _h2_lmis(
    b: dict[str, Any], cb: dict[str, Any], v: dict[str, Any], Z: Any, cp: Any
) -> tuple[Any, Any]:
    """The two H2 LMIs of one channel (first < 0, second > 0) for D11 + D12 D^ D21 = 0."""
    B2, C2 = b["B2"], b["C2"]
    B, C, D12, D21 = cb["B"], cb["C"], cb["D12"], cb["D21"]
    X, Y, Bh, Ch, Dh = v["X"], v["Y"], v["Bh"], v["Ch"], v["Dh"]
    n, nw = b["A"].shape[0], B.shape[1]
    psi = _psi(b, v, cp)
    Bcl = cp.vstack([B + B2 @ Dh @ D21, X @ B + Bh @ D21])
    Ccl = cp.hstack([C @ Y + D12 @ Ch, C + D12 @ Dh @ C2])
    first = cp.bmat([[psi + psi.T, Bcl], [Bcl.T, -np.eye(nw)]])
    eye = np.eye(n)
    second = cp.bmat([[cp.bmat([[Y, eye], [eye, X]]), Ccl.T], [Ccl, Z]])
    return first, second


def _region_lmis(b: dict[str, Any], v: dict[str, Any], region: PoleRegion, scale: float, cp: Any):
    """Chilali-Gahinet: [l_kl Phi + m_kl Psi + m_lk Psi^T]_kl < 0 for each sub-region."""
    n = b["A"].shape[0]
    eye = np.eye(n)
    phi = cp.bmat([[v["Y"], eye], [eye, v["X"]]])
    psi = _psi(b, v, cp)
    out = []
    for L, M in region.characteristic(scale):
        k = L.shape[0]
        rows = [
            [L[i, j] * phi + M[i, j] * psi + M[j, i] * psi.T for j in range(k)] for i in range(k)
        ]
        out.append(cp.bmat(rows))
    return out


def _variables(n: int, nu: int, ny: int, cp: Any) -> dict[str, Any]:
    return {
        "X": cp.Variable((n, n), symmetric=True),
        "Y": cp.Variable((n, n), symmetric=True),
        "Ah": cp.Variable((n, n)),
        "Bh": cp.Variable((n, ny)),
        "Ch": cp.Variable((nu, n)),
        "Dh": cp.Variable((nu, ny)),
    }


def _constraints(
    plant: MultiPlant, b: dict[str, Any], v: dict[str, Any], scale: float, opts: LmiOptions, cp
) -> tuple[list[Any], Any, float]:
    """All LMIs of one pass; returns (constraints, objective variable, its physical factor).

    The objective variable is gamma of an H-inf channel or nu >= ||.||_2^2 of an H2 channel in
    the frequency-scaled plant (the physical H2 norm is sqrt(nu * scale)).
    """
    n = b["A"].shape[0]
    eps = opts.strictness
    cons: list[Any] = []
    obj_var, factor = None, 1.0
    for c in plant.channels:
        cb = {k: b[f"{c.name}:{k}"] for k in ("B", "C", "D11", "D12", "D21")}
        free = c.level is None
        level = 0.0 if c.level is None else float(c.level)
        if c.kind == "hinf":
            g: Any = cp.Variable() if free else level
            M = _hinf_lmi(b, cb, v, g, cp)
            cons.append(sym(M) << -eps * np.eye(M.shape[0]))
            if free:
                obj_var = g
                if opts.gamma_max is not None:
                    cons.append(g <= opts.gamma_max)
        else:
            nz = cb["C"].shape[0]
            Z = cp.Variable((nz, nz), symmetric=True)
            first, second = _h2_lmis(b, cb, v, Z, cp)
            cons += [
                sym(first) << -eps * np.eye(first.shape[0]),
                sym(second) >> eps * np.eye(second.shape[0]),
            ]
            nu_bound = cp.trace(Z)
            if free:
                obj_var, factor = nu_bound, scale
            else:
                cons.append(nu_bound <= level**2 / scale)
    for R in _region_lmis(b, v, plant.region, scale, cp):
        cons.append(sym(R) << -eps * np.eye(R.shape[0]))
    eye = np.eye(n)
    cons.append(
        sym(cp.bmat([[v["Y"], eye], [eye, v["X"]]])) >> opts.coupling_margin * np.eye(2 * n)
    )
    return cons, obj_var, factor


def reconstruct(b: dict[str, np.ndarray], s: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    """Controller from the change of variables, with N M^T = I - XY factored by an SVD."""
    A, B2, C2 = b["A"], b["B2"], b["C2"]
    X, Y = s["X"], s["Y"]
    n = A.shape[0]
    U, sv, Vt = np.linalg.svd(np.eye(n) - X @ Y)
    # An ill-conditioned I - XY still gives a usable controller often enough: every candidate
    # is checked independently, so only an exactly singular one is refused here.
    if not sv[-1] > 0:
        raise SynthesisError(
            "LMI controller reconstruction: I - XY is singular; raise coupling_margin"
        )
    Nm = U * np.sqrt(sv)[None, :]
    Mt = np.sqrt(sv)[:, None] * Vt  # M^T
    Dk = s["Dh"]
    Ck = np.linalg.solve(Mt.T, (s["Ch"] - Dk @ C2 @ Y).T).T
    Bk = np.linalg.solve(Nm, s["Bh"] - X @ B2 @ Dk)
    inner = s["Ah"] - X @ (A + B2 @ Dk @ C2) @ Y - Nm @ Bk @ C2 @ Y - X @ B2 @ Ck @ Mt
    Ak = np.linalg.solve(Mt.T, np.linalg.solve(Nm, inner).T).T
    return Ak, Bk, Ck, Dk


# --------------------------------------------------------------------------- the passes


def _pass_blocks(plant: MultiPlant, T: np.ndarray, scale: float) -> dict[str, np.ndarray]:
    """The plant in state coordinates x = T x~ and frequency s -> scale s."""
    Ti = np.linalg.inv(T)
    b: dict[str, np.ndarray] = {
        "A": Ti @ plant.A @ T / scale,
        "B2": Ti @ plant.B2 / scale,
        "C2": plant.C2 @ T,
    }
    for c in plant.channels:
        cb = plant.channel_blocks(c)
        b[f"{c.name}:B"] = Ti @ cb["B"] / scale
        b[f"{c.name}:C"] = cb["C"] @ T
        for k in ("D11", "D12", "D21"):
            b[f"{c.name}:{k}"] = cb[k]
    return b


def _solve_pass(
    plant: MultiPlant, b: dict[str, np.ndarray], scale: float, bound: float, opts, cp
) -> dict[str, Any]:
    """One SDP: minimise the objective with X, Y <= t I, t <= bound."""
    n, nu, ny = plant.n, plant.B2.shape[1], plant.C2.shape[0]
    v = _variables(n, nu, ny, cp)
    cons, obj, factor = _constraints(plant, b, v, scale, opts, cp)
    t = cp.Variable()
    cons += [v["X"] << t * np.eye(n), v["Y"] << t * np.eye(n), t <= bound]
    status = solve_sdp(cp.Problem(cp.Minimize(obj), cons), cp, opts.time_limit_s)
    if status not in SOLVED or v["X"].value is None:
        return {"status": status}
    s = {k: np.asarray(x.value, float) for k, x in v.items()}
    s["X"], s["Y"] = sym(s["X"]), sym(s["Y"])
    val = float(obj.value) * factor
    cert = math.sqrt(max(val, 0.0)) if plant.objective.kind == "h2" else val
    return {"status": status, "certificate": cert, **s}


def channel_norms(plant: MultiPlant, K: tuple[np.ndarray, ...]) -> tuple[bool, dict, np.ndarray]:
    """(stable, norm of every channel recomputed, closed-loop poles) for controller K."""
    cl = plant.closed_loop(K)
    poles = np.linalg.eigvals(cl.A)
    if not is_stable(cl.A):
        return False, {c.name: math.inf for c in plant.channels}, poles
    norms = {}
    for c in plant.channels:
        B, C, D = cl.B[:, list(c.inputs)], cl.C[list(c.outputs)], cl.D[np.ix_(c.outputs, c.inputs)]
        if c.kind == "hinf":
            norms[c.name] = hinf_norm(cl.A, B, C, D, rtol=1e-6).value
        else:
            P = scipy.linalg.solve_continuous_lyapunov(cl.A, -B @ B.T)
            norms[c.name] = math.sqrt(max(float(np.trace(C @ P @ C.T)), 0.0))
    return True, norms, poles


def _verified(plant: MultiPlant, K, certificate: float, rtol: float) -> tuple[bool, dict, Any]:
    """Independent check: stable, every norm within its level, poles in the region."""
    stable, norms, poles = channel_norms(plant, K)
    if not stable:
        return False, norms, poles
    ok = plant.region.contains(poles, rtol=1e-6)
    for c in plant.channels:
        lim = certificate if c.level is None else c.level
        ok = ok and norms[c.name] <= lim * (1 + rtol)
    return ok, norms, poles


def _balance(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """T with T^T X T = T^-1 Y T^-T diagonal (contragredient balancing of X and Y^-1)."""
    Lx = np.linalg.cholesky(X)
    Ly = np.linalg.cholesky(Y)
    _, sv, Vt = np.linalg.svd(Lx.T @ Ly)
    return Ly @ Vt.T / np.sqrt(sv)[None, :]


def _candidate(plant, s, b, scale, opts) -> dict[str, Any]:
    """The pass's controller (physical frequency) and its independent check."""
    try:
        Ak, Bk, Ck, Dk = reconstruct({k: b[k] for k in ("A", "B2", "C2")}, s)
    except (SynthesisError, np.linalg.LinAlgError):
        return {"K": None, "ok": False, "norms": {}, "poles": np.zeros(0)}
    K = (Ak * scale, Bk * scale, Ck, Dk)
    ok, norms, poles = _verified(plant, K, s["certificate"], opts.verify_rtol)
    return {"K": K, "ok": ok, "norms": norms, "poles": poles}


def solve_multi(
    plant: MultiPlant,
    opts: LmiOptions,
    cp: Any,
    T0: np.ndarray,
    scale: float,
    warm: MultiSolution | None = None,
) -> MultiSolution:
    """Minimise the objective channel over re-balanced passes; return the best verified one.

    Each pass solves the SDP in state coordinates x = T x~ with X, Y <= t I, t <= bound, then
    re-balances the coordinates with the X and Y found (T^T X T = T^-1 Y T^-T diagonal). The
    bound is held for ``warmup_passes`` and then grows by ``pass_growth`` per pass; a failed
    solve shrinks it. Stops after ``passes`` passes or, once a candidate is verified, three
    passes without improvement. With ``warm`` (a solve of the same states without the
    constraints, or extended to more) the passes start from its
    coordinates and bound, without warm-up, for at most ``constrained_passes``.

    Raises
    ------
    SynthesisError
        When no pass gives a candidate that passes the independent check.
    """
    T, bound = T0, opts.bound
    n_pass, warmup = opts.passes, opts.warmup_passes
    if warm is not None:
        T, bound, n_pass, warmup = warm.coordinates, warm.bound, opts.constrained_passes, 0
    best: dict[str, Any] | None = None
    passes: list[dict[str, float]] = []
    starts: list[tuple[np.ndarray, float]] = []
    stalls = 0
    for it in range(n_pass):
        if stalls >= 3:
            break
        b = _pass_blocks(plant, T, scale)
        s = _solve_pass(plant, b, scale, bound, opts, cp)
        if "certificate" not in s:
            passes.append({"bound": bound, "certificate": math.nan, "verified": 0.0})
            bound = max(bound / opts.pass_growth, 10.0)
            stalls += best is not None
            continue
        cand = _candidate(plant, s, b, scale, opts)
        passes.append(
            {"bound": bound, "certificate": s["certificate"], "verified": float(cand["ok"])}
        )
        if cand["ok"] and (
            best is None or s["certificate"] < best["certificate"] * (1 - opts.rescale_rtol)
        ):
            best = {**cand, "certificate": s["certificate"], "X": s["X"], "Y": s["Y"]}
            stalls = 0
        elif best is not None:
            stalls += 1
        if s["status"] == "optimal" or cand["ok"]:
            # an inaccurate solution whose controller fails the check is no guide to the next
            # coordinates
            T = T @ _balance(s["X"], s["Y"])
        if it + 1 >= warmup:
            bound = min(bound * opts.pass_growth, opts.bound_max)
        if cand["ok"]:
            starts.insert(0, (T, bound))
    if best is None:
        raise _no_candidate(passes)
    cond = {
        "lmi_X_cond": float(np.linalg.cond(best["X"])),
        "lmi_Y_cond": float(np.linalg.cond(best["Y"])),
        "lmi_passes": float(len(passes)),
        "lmi_coordinates_cond": float(np.linalg.cond(T)),
    }
    return MultiSolution(
        best["K"],
        best["certificate"],
        best["norms"],
        best["poles"],
        passes,
        cond,
        T,
        bound,
        tuple(starts),
    )


def _no_candidate(passes: list[dict[str, float]]) -> SynthesisError:
    return SynthesisError(
        f"LMI (general): no pass of {len(passes)} gave a controller that passes the "
        f"independent check (last {passes[-1] if passes else 'none'}); the LMIs are "
        f"infeasible (a pole region, gamma_max or channel bound too tight) or too badly "
        f"conditioned. Relax the constraints, or try another frequency_scale"
    )


def solve_from_starts(
    plant: MultiPlant,
    opts: LmiOptions,
    cp: Any,
    warm: MultiSolution,
    scale: float,
    extend: Any = None,
    tries: int = 3,
) -> MultiSolution:
    """:func:`solve_multi` warm-started from ``warm``'s latest verified passes in turn.

    Parameters
    ----------
    extend : callable, optional
        Maps a start's coordinates to the plant's (for states ``plant`` adds).
    tries : int
        How many of the latest starts to try before giving up.

    Raises
    ------
    SynthesisError
        The last start's error when none gives a verified controller.
    """
    starts = [(warm.coordinates, warm.bound), *warm.starts][:tries]
    err: SynthesisError | None = None
    for T, bound in starts:
        T = T if extend is None else extend(T)
        try:
            return solve_multi(plant, opts, cp, T, scale, warm=_at(warm, T, bound))
        except SynthesisError as exc:
            err = exc
    raise err if err is not None else SynthesisError("LMI (general): no warm start to try")


def _at(sol: MultiSolution, T: np.ndarray, bound: float) -> MultiSolution:
    import dataclasses

    return dataclasses.replace(sol, coordinates=T, bound=bound)
