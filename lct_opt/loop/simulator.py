"""The compiled fixed-step closed-loop simulator, batch runs and their typed results.

Owns running the compiled horizon function, divergence detection and the SimResult.
Must not synthesise controllers or generate wind (it takes the torque sequences).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from lct_opt.loop.compiled import Interpreted, compile_functions
from lct_opt.loop.horizon import horizon_functions
from lct_opt.loop.inputs import LoopInputs
from lct_opt.loop.step import block_length, step_expr, step_function
from lct_opt.loop.structure import CI, MAT_NAMES, Y_NAMES, YI, LoopStructure
from lct_opt.model.plant import RAD2ARCSEC, RAD2DEG

_LOOP_DIR = Path(__file__).resolve().parent
_SOURCES = [
    *(_LOOP_DIR / f"{m}.py" for m in ("structure", "inputs", "step", "horizon")),
    *sorted((_LOOP_DIR.parent / "controllers").glob("*.py")),
]


def _source_hash() -> str:
    h = hashlib.sha256()
    for p in _SOURCES:
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class SimOptions:
    """Options of the simulator.

    Attributes
    ----------
    divergence_bound_deg : float
        A run whose |e| exceeds this is diverged, deg.
    compile : bool
        Compile with gcc (cached); False forces the interpreted Function.
    keep_traces : bool
        Keep the full traces in the result (False keeps only the scores).
    """

    divergence_bound_deg: float = 30.0
    compile: bool = True
    keep_traces: bool = True

    def __post_init__(self) -> None:
        if self.divergence_bound_deg <= 0:
            raise ValueError("divergence_bound_deg must be > 0 deg")


@dataclass(frozen=True)
class RunScore:
    """Scores of one run over the scoring window.

    Attributes
    ----------
    rms_arcsec, mean_arcsec, max_abs_arcsec : float
        RMS, mean and max |e| over the window, arcsec (NaN when diverged).
    diverged : bool
    t_diverged : float or None
        When the run left its bounds, s.
    reason : str
        Why it diverged ("" when it did not).
    t_switch : float or None
        First time fine tracking was active, s.
    sat_fraction : float
        Fraction of the window with the command saturated.
    peak_u : float
        Max |u_c| over the window, V.
    """

    rms_arcsec: float
    mean_arcsec: float
    max_abs_arcsec: float
    diverged: bool
    t_diverged: float | None
    reason: str
    t_switch: float | None
    sat_fraction: float
    peak_u: float


@dataclass(frozen=True)
class SimResult:
    """A batch of closed-loop runs on one time grid.

    Attributes
    ----------
    t : ndarray, (N,)
        Time grid t_k = k dt, s; values are those at t_k, inputs are held over [t_k, t_k+dt).
    theta_A_deg, e_arcsec, u_c, T_d, sat, fine : ndarray, (n_runs, N)
        Pointing angle (deg), error r - theta_A (arcsec), command (V), wind torque (N m),
        saturation flag, fine-tracking weight. Empty arrays when traces were not kept.
    signals : dict
        Other traces (``d_hat``, ``T_do`` in N m; ``u_d``, ``u_b`` in V), (n_runs, N).
    scores : list of RunScore
    window : tuple of float
        Scoring window, s.
    labels : list of str
        One label per run (scenario and seed).
    linear_spectral_radius : float
        Largest |eig| of the discrete fine-tracking loop (no saturation); < 1 is stable.
        For a batch with per-run inputs, the largest over the runs (each run is scored
        with its own).
    wall_s : float
        Time spent in the compiled function, s.
    compiled : bool
    """

    t: np.ndarray
    theta_A_deg: np.ndarray
    e_arcsec: np.ndarray
    u_c: np.ndarray
    T_d: np.ndarray
    sat: np.ndarray
    fine: np.ndarray
    signals: dict[str, np.ndarray]
    scores: list[RunScore]
    window: tuple[float, float]
    labels: list[str]
    linear_spectral_radius: float
    wall_s: float
    compiled: bool = True
    meta: dict = field(default_factory=dict)

    @property
    def rms_arcsec(self) -> np.ndarray:
        return np.array([s.rms_arcsec for s in self.scores])

    @property
    def diverged(self) -> np.ndarray:
        return np.array([s.diverged for s in self.scores])

    def summary(self) -> dict:
        """JSON-ready summary; per-run lists when there is more than one run."""

        def agg(vals: list[float]) -> float | None:
            arr = np.array(vals, dtype=float)
            return None if np.any(np.isnan(arr)) else float(np.mean(arr))

        out: dict = {
            "rms_arcsec": agg([s.rms_arcsec for s in self.scores]),
            "mean_arcsec": agg([s.mean_arcsec for s in self.scores]),
            "max_abs_arcsec": agg([s.max_abs_arcsec for s in self.scores]),
            "diverged": bool(any(s.diverged for s in self.scores)),
            "wall_s": self.wall_s,
            "compiled": self.compiled,
            "linear_spectral_radius": self.linear_spectral_radius,
            "window_s": list(self.window),
        }
        if any(s.diverged for s in self.scores):
            first = next(s for s in self.scores if s.diverged)
            out["t_diverged"] = first.t_diverged
            out["diverge_reason"] = first.reason
        out["runs"] = [
            {"label": lab, **{k: getattr(s, k) for k in RunScore.__dataclass_fields__}}
            for lab, s in zip(self.labels, self.scores, strict=True)
        ]
        out.update(self.meta)
        return out


@lru_cache(maxsize=32)
def _functions(structure: LoopStructure, dt: float, n_steps: int, compile: bool):
    M = block_length(n_steps, every=structure.sampling.every)
    key = f"{structure.key}|dt{dt!r}|N{n_steps}|M{M}|{_source_hash()}"
    if not compile:
        return {f.name(): Interpreted(f) for f in horizon_functions(structure, dt, n_steps)}, False
    return compile_functions(
        key, lambda: horizon_functions(structure, dt, n_steps), ["lct_sim", "lct_obj"]
    )


@lru_cache(maxsize=32)
def _linear_jacobian(structure: LoopStructure, dt: float) -> ca.Function:
    """Jacobian of the loop over one controller period (fine tracking held, saturation off),
    as a function of the loop's inputs.

    ``lct_lin(s, y, *mats, c) -> (J_s, J_y)``: the state Jacobian with the controller's
    measurement ``y = Cy x`` (taken once, at the tick) held as its own input, and the
    Jacobian with respect to that measurement; the loop's is ``J_s + J_y [Cy, 0]``.
    """
    f = step_function(structure, dt, "linear")
    s = ca.SX.sym("s", structure.n_state)
    y = ca.SX.sym("y", 3)
    ins = f.sx_in()[2:]
    m = dict(zip(MAT_NAMES, ins[:-1], strict=True))
    sk = s
    for k in range(structure.sampling.every):
        yk = y if k == 0 else None
        sk, _ = step_expr(structure, sk, 0.0, m, ins[-1], dt, "linear", k == 0, yk)
    return ca.Function("lct_lin", [s, y, *ins], [ca.jacobian(sk, s), ca.jacobian(sk, y)])


def linear_jacobian(structure: LoopStructure, inputs: LoopInputs, dt: float) -> np.ndarray:
    """Jacobian of the simulator's loop over one controller period, (n_state, n_state).

    Fine tracking held, saturation off, encoders ideal: the exact linear map of the loop's
    state (the mode flag's row and column are zero). The plant enters with
    ``structure.n_plant`` states, measured through ``inputs.mats["Cy"]``.

    Raises
    ------
    ValueError
        When ``inputs`` do not fit ``structure`` (see :meth:`LoopInputs.check`).
    """
    inputs.check(structure)
    n_p = structure.n_plant
    Js, Jy = (
        np.array(M)
        for M in _linear_jacobian(structure, dt)(
            np.zeros(structure.n_state), np.zeros(3), *inputs.args()
        )
    )
    A = Js.copy()
    A[:, :n_p] += Jy @ np.asarray(inputs.mats["Cy"], dtype=float)
    return A


def linear_spectral_radius(structure: LoopStructure, inputs: LoopInputs, dt: float) -> float:
    """Spectral radius of the fine-tracking loop over one controller period (switch held,
    saturation off, encoders ideal); < 1 is stable.

    The loop is the simulator's own step on its true plant (``structure.n_plant`` states,
    measured through ``inputs.mats["Cy"]``).

    Raises
    ------
    ValueError
        When ``inputs`` do not fit ``structure`` (see :meth:`LoopInputs.check`).
    """
    A = linear_jacobian(structure, inputs, dt)
    idx = structure.active_states(sampling=True)
    return float(np.max(np.abs(np.linalg.eigvals(A[np.ix_(idx, idx)]))))


class Simulator:
    """Compiled closed-loop simulator for one loop structure and time grid.

    Parameters
    ----------
    structure : LoopStructure
        Fixes the compiled code, including the true plant's state count
        (``structure.n_plant``); every :class:`LoopInputs` run on it must match it.
    dt : float
        Step, s.
    n_steps : int
        Horizon in steps.
    options : SimOptions
    """

    def __init__(
        self, structure: LoopStructure, dt: float, n_steps: int, options: SimOptions | None = None
    ) -> None:
        self.structure = structure
        self.dt = dt
        self.n_steps = n_steps
        self.options = options or SimOptions()
        funcs, self.compiled = _functions(structure, dt, n_steps, self.options.compile)
        self._sim = funcs["lct_sim"]
        self._obj = funcs["lct_obj"]

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.n_steps) * self.dt

    def window_weights(self, window: tuple[float, float]) -> np.ndarray:
        """1 on samples with t0 <= t_k < t1, else 0."""
        t = self.t
        eps = 1e-9 * self.dt
        return ((t >= window[0] - eps) & (t < window[1] - eps)).astype(float)

    def raw(self, inputs: LoopInputs, T_d: np.ndarray) -> np.ndarray:
        """Run once; returns Y, (ny, N).

        Raises
        ------
        ValueError
            When ``inputs`` do not fit the structure (see :meth:`LoopInputs.check`).
        """
        inputs.check(self.structure)
        W = np.asarray(T_d, dtype=float).reshape(1, self.n_steps)
        Y, _ = self._sim(inputs.s0, W, *inputs.args())
        return np.array(Y)

    def objective(self, inputs: LoopInputs, T_d: np.ndarray, window: tuple[float, float]):
        """Mean square error over the window (arcsec^2) and its gradients (w.r.t. c and K1)."""
        if not inputs.c[CI["smooth_eps"]] > 0:
            raise ValueError(
                "the gradient needs a smoothed switch: build the inputs with smooth_eps > 0 (deg)"
            )
        inputs.check(self.structure)
        W = np.asarray(T_d, dtype=float).reshape(1, self.n_steps)
        J, dc, dK1 = self._obj(inputs.s0, W, *inputs.args(), self.window_weights(window))
        return float(J.ravel()[0]), dc.ravel(), dK1.ravel()

    def run(
        self,
        inputs: LoopInputs | list[LoopInputs],
        T_d: np.ndarray,
        window: tuple[float, float],
        labels: list[str] | None = None,
    ) -> SimResult:
        """Run a batch: one row of ``T_d`` per run.

        Parameters
        ----------
        inputs : LoopInputs or list of LoopInputs
            The same loop for every run, or one per run; each must fit the structure (its
            plant matrices ``structure.n_plant`` states, its state ``structure.n_state``).
        T_d : ndarray, (n_runs, N)
            Wind torque per run, N m.
        window : tuple of float
            Scoring window, s.
        labels : list of str, optional

        Raises
        ------
        ValueError
            When the batch sizes differ or an input does not fit the structure.
        """
        T_d = np.atleast_2d(np.asarray(T_d, dtype=float))
        n_runs = T_d.shape[0]
        per_run = inputs if isinstance(inputs, list) else [inputs] * n_runs
        if len(per_run) != n_runs:
            raise ValueError("need one LoopInputs per run")
        for inp in per_run:
            inp.check(self.structure)
        t0 = time.perf_counter()
        Ys = [self.raw(inp, T_d[i]) for i, inp in enumerate(per_run)]
        wall = time.perf_counter() - t0
        # One spectral radius per distinct LoopInputs: runs of a batch may differ in gains.
        rho_of: dict[int, float] = {}
        for inp in per_run:
            if id(inp) not in rho_of:
                rho_of[id(inp)] = linear_spectral_radius(self.structure, inp, self.dt)
        rho = max(rho_of.values())
        wmask = self.window_weights(window) > 0
        scores: list[RunScore] = []
        traces: dict[str, list[np.ndarray]] = {n: [] for n in Y_NAMES}
        for inp, Y in zip(per_run, Ys, strict=True):
            r = inp.c[CI["r"]]
            scores.append(self._score(Y, r, wmask, rho_of[id(inp)], inp))
            if self.options.keep_traces:
                for n in Y_NAMES:
                    traces[n].append(Y[YI[n]])
        keep = self.options.keep_traces

        def stack(name: str, scale: float = 1.0, offset: float | None = None) -> np.ndarray:
            if not keep:
                return np.empty((n_runs, 0))
            arr = np.array(traces[name])
            return (arr if offset is None else offset - arr) * scale

        r_all = np.array([inp.c[CI["r"]] for inp in per_run])[:, None]
        theta = stack("theta_A")
        return SimResult(
            t=self.t,
            theta_A_deg=theta * RAD2DEG,
            e_arcsec=(r_all - theta) * RAD2ARCSEC if keep else theta,
            u_c=stack("u_c"),
            T_d=T_d if keep else np.empty((n_runs, 0)),
            sat=stack("sat"),
            fine=stack("fine"),
            signals={n: stack(n) for n in ("d_hat", "T_do", "u_d", "u_b")},
            scores=scores,
            window=window,
            labels=labels or [f"run{i}" for i in range(n_runs)],
            linear_spectral_radius=rho,
            wall_s=wall,
            compiled=self.compiled,
        )

    def _score(
        self, Y: np.ndarray, r: float, wmask: np.ndarray, rho: float, inp: LoopInputs
    ) -> RunScore:
        t = self.t
        theta = Y[YI["theta_A"]]
        e_deg = (r - theta) * RAD2DEG
        fine = Y[YI["fine"]] > 0.5
        sat = Y[YI["sat"]] > 0.5
        t_switch = float(t[np.argmax(fine)]) if self.structure.csp and fine.any() else None
        bad = ~np.isfinite(Y).all(axis=0) | (np.abs(e_deg) > self.options.divergence_bound_deg)
        t_div: float | None = None
        reason = ""
        if bad.any():
            t_div = float(t[np.argmax(bad)])
            reason = (
                f"|e| exceeded {self.options.divergence_bound_deg:g} deg or a state "
                "became non-finite"
            )
        elif rho >= 1.0:
            # Linearly unstable tracking loop: bounded only by saturation. It leaves its
            # bounds when, after tracking starts, the command saturates again or |e| leaves
            # the fine-tracking band.
            if self.structure.csp:
                band = inp.c[CI["delta_h"]] + inp.c[CI["hysteresis"]]
                started = fine
                out = np.abs(e_deg) > band
            else:
                started = ~sat
                out = np.zeros_like(sat)
            if started.any():
                k0 = int(np.argmax(started))
                after = (sat | out) & (np.arange(t.size) > k0)
                t_div = float(t[np.argmax(after)]) if after.any() else float(t[-1])
            else:
                t_div = float(t[-1])
            reason = f"closed loop linearly unstable (spectral radius {rho:.6g} >= 1)"
        e_w = e_deg[wmask] * 3600.0
        if t_div is not None:
            nan = float("nan")
            return RunScore(
                nan, nan, nan, True, t_div, reason, t_switch, float(np.mean(sat[wmask])), nan
            )
        return RunScore(
            rms_arcsec=float(np.sqrt(np.mean(e_w**2))),
            mean_arcsec=float(np.mean(e_w)),
            max_abs_arcsec=float(np.max(np.abs(e_w))),
            diverged=False,
            t_diverged=None,
            reason="",
            t_switch=t_switch,
            sat_fraction=float(np.mean(sat[wmask])),
            peak_u=float(np.max(np.abs(Y[YI["u_c"]][wmask]))),
        )
