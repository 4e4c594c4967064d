"""The compiled fixed-step closed-loop simulator: batch runs, the reference path, gradients.

Owns running a loop structure on a time grid: the batched kernel (:mod:`lct_opt.loop.batch`,
judged by :mod:`lct_opt.loop.scoring`), the reference path (one compiled horizon call per
run, divergence judged in NumPy), the tuning objective's compiled adjoint and the linear
tracking loop's stability. Must not synthesise controllers or generate wind (it takes the
torque sequences).
"""

from __future__ import annotations

import hashlib
import time
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from lct_opt.loop.batch import BatchKernel
from lct_opt.loop.compiled import Interpreted, compile_functions
from lct_opt.loop.horizon import horizon_functions
from lct_opt.loop.inputs import LoopInputs
from lct_opt.loop.lanes import LaneTorque
from lct_opt.loop.result import RunScore, SimOptions, SimResult
from lct_opt.loop.scoring import assemble, kernel_outputs, window_steps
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
def _batch_kernel(structure: LoopStructure, dt: float) -> BatchKernel | None:
    """The batched kernel of a structure and step (None without a compiler)."""
    return BatchKernel(structure, dt) if BatchKernel.available(structure, dt) else None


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
    batched : bool
        Let :meth:`run` use the batched kernel (:mod:`lct_opt.loop.batch`: several runs per
        compiled call, scored inside); False makes it the reference path
        (:meth:`run_reference`: one compiled call per run, scored in NumPy). Both give the
        same numbers; without a compiler, or with ``options.compile`` False, the reference
        path runs either way.

    Notes
    -----
    The horizon functions of the reference path and of the gradient (``lct_sim``,
    ``lct_obj``) are compiled or loaded when first needed (:meth:`raw`, :meth:`objective`,
    :meth:`run_reference`); the batched kernel when :meth:`run` first runs.
    """

    def __init__(
        self,
        structure: LoopStructure,
        dt: float,
        n_steps: int,
        options: SimOptions | None = None,
        batched: bool = True,
    ) -> None:
        self.structure = structure
        self.dt = dt
        self.n_steps = n_steps
        self.options = options or SimOptions()
        self.use_batched = batched
        self._ref: tuple[dict, bool] | None = None

    def _reference(self) -> tuple[dict, bool]:
        """The horizon functions by name, and whether they are compiled (cached per process)."""
        if self._ref is None:
            self._ref = _functions(self.structure, self.dt, self.n_steps, self.options.compile)
        return self._ref

    @property
    def _sim(self):
        return self._reference()[0]["lct_sim"]

    @property
    def _obj(self):
        return self._reference()[0]["lct_obj"]

    @property
    def compiled(self) -> bool:
        """Whether runs execute compiled code (False: the interpreted CasADi Functions)."""
        return self._kernel() is not None or self._reference()[1]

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

    @property
    def batched(self) -> bool:
        """Whether :meth:`run` uses the batched kernel (else the reference path)."""
        return self._kernel() is not None

    def _kernel(self) -> BatchKernel | None:
        if not (self.options.compile and self.use_batched):
            return None
        return _batch_kernel(self.structure, self.dt)

    def _per_run(self, inputs: LoopInputs | list[LoopInputs], n_runs: int) -> list[LoopInputs]:
        per_run = inputs if isinstance(inputs, list) else [inputs] * n_runs
        if len(per_run) != n_runs:
            raise ValueError("need one LoopInputs per run")
        for inp in per_run:
            inp.check(self.structure)
        return per_run

    def run(
        self,
        inputs: LoopInputs | list[LoopInputs],
        T_d: np.ndarray,
        window: tuple[float, float],
        labels: list[str] | None = None,
    ) -> SimResult:
        """Run a batch: one row of ``T_d`` per run.

        On the batched kernel (several runs per compiled call, scored inside) when it can be
        built, else by :meth:`run_reference`; the numbers are the same either way.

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
        if self._kernel() is None:
            return self.run_reference(inputs, T_d, window, labels)
        return self.run_lanes(inputs, LaneTorque.from_rows(T_d), window, labels, rows=T_d)

    def run_lanes(
        self,
        inputs: LoopInputs | list[LoopInputs],
        torque: LaneTorque,
        window: tuple[float, float],
        labels: list[str] | None = None,
        rows: np.ndarray | None = None,
    ) -> SimResult:
        """:meth:`run` on a torque already in the kernels' lane layout (``rows``: the same
        torque one row per run, when the caller has it)."""
        kernel = self._kernel()
        if kernel is None:
            T = torque.rows() if rows is None else rows
            return self.run_reference(inputs, T, window, labels)
        t0 = time.perf_counter()
        per_run = self._per_run(inputs, torque.n_runs)
        steps = window_steps(self.window_weights(window))
        out = kernel_outputs(kernel, per_run, torque, steps, self.options, rows)
        kernel_s = time.perf_counter() - t0
        return assemble(
            self.structure,
            self.t,
            out,
            per_run,
            torque,
            window,
            labels,
            self.options,
            lambda inp: linear_spectral_radius(self.structure, inp, self.dt),
            kernel_s,
        )

    def run_reference(
        self,
        inputs: LoopInputs | list[LoopInputs],
        T_d: np.ndarray,
        window: tuple[float, float],
        labels: list[str] | None = None,
    ) -> SimResult:
        """The reference path of :meth:`run`: one compiled horizon call per run, scored in
        NumPy (``wall_s`` is the time in the compiled calls only).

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
            compiled=self._reference()[1],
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


__all__ = [
    "RunScore",
    "SimOptions",
    "SimResult",
    "Simulator",
    "linear_jacobian",
    "linear_spectral_radius",
]
