"""Batched runs judged and assembled: the kernel's events to RunScores and a SimResult.

Owns turning :class:`lct_opt.loop.batch.KernelOutput` into the scores and the result the
reference path (:meth:`lct_opt.loop.simulator.Simulator.run_reference`) gives, by the same
rules and the same NumPy reductions of the window error. Must not run the kernel's code or
generate wind.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from lct_opt.loop.batch import BatchKernel, KernelOutput
from lct_opt.loop.codegen import SI
from lct_opt.loop.inputs import LoopInputs
from lct_opt.loop.lanes import LaneTorque
from lct_opt.loop.result import RunScore, SimOptions, SimResult
from lct_opt.loop.structure import CI, YI, LoopStructure
from lct_opt.model.plant import RAD2ARCSEC, RAD2DEG


def window_steps(weights: np.ndarray) -> tuple[int, int]:
    """``[k0, k1)`` of a 0/1 window mask (contiguous by construction)."""
    idx = np.flatnonzero(weights > 0)
    if idx.size == 0:
        return 0, 0
    return int(idx[0]), int(idx[-1]) + 1


def kernel_outputs(
    kernel: BatchKernel,
    per_run: Sequence[LoopInputs],
    torque: LaneTorque,
    window: tuple[int, int],
    options: SimOptions,
    rows: np.ndarray | None = None,
) -> KernelOutput:
    """Run the kernel on each group of runs sharing one :class:`LoopInputs`, in run order."""
    bound, traces = options.divergence_bound_deg, options.keep_traces
    groups: dict[int, list[int]] = {}
    for i, inp in enumerate(per_run):
        groups.setdefault(id(inp), []).append(i)
    if len(groups) == 1:
        return kernel.run(per_run[0], torque, window, bound, traces)
    T = torque.rows() if rows is None else rows
    parts = [
        (idx, kernel.run(per_run[idx[0]], LaneTorque.from_rows(T[idx]), window, bound, traces))
        for idx in groups.values()
    ]
    first = parts[0][1]
    R = torque.n_runs
    ew = np.empty((R, first.ew.shape[1]))
    ev = np.empty((R, first.events.shape[1]))
    se = np.empty((R, first.s_end.shape[1]))
    Y = np.empty((R, *first.Y.shape[1:])) if first.Y is not None else None
    for idx, out in parts:
        ew[idx], ev[idx], se[idx] = out.ew, out.events, out.s_end
        if Y is not None and out.Y is not None:
            Y[idx] = out.Y
    return KernelOutput(ew, ev, se, Y)


def judge(
    structure: LoopStructure,
    t: np.ndarray,
    out: KernelOutput,
    per_run: Sequence[LoopInputs],
    rho: Sequence[float],
    bound_deg: float,
) -> list[RunScore]:
    """The runs' scores, by the rules of the reference path.

    A run is diverged when an output became non-finite or |e| exceeded ``bound_deg`` (at
    that step); else, when its loop is linearly unstable (``rho >= 1``), at the first
    saturation or band exit after tracking started (the end of the horizon if none). The
    window's RMS, mean and max |e| are NumPy's reductions of the window error, as there.
    """
    ev, n_w = out.events, out.ew.shape[1]
    verdicts = [
        _verdict(structure, t, ev[i], inp, r, bound_deg)
        for i, (inp, r) in enumerate(zip(per_run, rho, strict=True))
    ]
    ok = np.array([v[0] is None for v in verdicts], dtype=bool)
    e_ok = out.ew[ok]
    rms = np.sqrt(np.mean(e_ok**2, axis=1)) if e_ok.size else np.empty(0)
    mean = np.mean(e_ok, axis=1) if e_ok.size else np.empty(0)
    mx = np.max(np.abs(e_ok), axis=1) if e_ok.size else np.empty(0)
    scores, j = [], 0
    nan = float("nan")
    for i, (t_div, reason) in enumerate(verdicts):
        k_sw = int(ev[i, SI["k_switch"]])
        t_switch = float(t[k_sw]) if structure.csp and k_sw >= 0 else None
        sat_fraction = float(ev[i, SI["n_sat"]] / n_w) if n_w else nan
        if t_div is not None:
            scores.append(RunScore(nan, nan, nan, True, t_div, reason, t_switch, sat_fraction, nan))
            continue
        scores.append(
            RunScore(
                rms_arcsec=float(rms[j]),
                mean_arcsec=float(mean[j]),
                max_abs_arcsec=float(mx[j]),
                diverged=False,
                t_diverged=None,
                reason="",
                t_switch=t_switch,
                sat_fraction=sat_fraction,
                peak_u=float(ev[i, SI["peak_u"]]),
            )
        )
        j += 1
    return scores


def _verdict(
    structure: LoopStructure,
    t: np.ndarray,
    ev: np.ndarray,
    inp: LoopInputs,
    rho: float,
    bound_deg: float,
) -> tuple[float | None, str]:
    """``(t_diverged, reason)`` of one run; ``(None, "")`` when it did not diverge."""
    k_bad = int(ev[SI["k_bad"]])
    if k_bad >= 0:
        return float(t[k_bad]), (f"|e| exceeded {bound_deg:g} deg or a state became non-finite")
    if rho < 1.0:
        return None, ""
    k_start, k_after = int(ev[SI["k_started"]]), int(ev[SI["k_after"]])
    if k_start >= 0:
        t_div = float(t[k_after]) if k_after >= 0 else float(t[-1])
    else:
        t_div = float(t[-1])
    return t_div, f"closed loop linearly unstable (spectral radius {rho:.6g} >= 1)"


def assemble(
    structure: LoopStructure,
    t: np.ndarray,
    out: KernelOutput,
    per_run: Sequence[LoopInputs],
    torque: LaneTorque,
    window: tuple[float, float],
    labels: list[str] | None,
    options: SimOptions,
    spectral_radius: Callable[[LoopInputs], float],
    kernel_s: float,
) -> SimResult:
    """The :class:`SimResult` of a batched run, as the reference path builds it."""
    t0 = time.perf_counter()
    rho_of: dict[int, float] = {}
    for inp in per_run:
        if id(inp) not in rho_of:
            rho_of[id(inp)] = spectral_radius(inp)
    rho = [rho_of[id(inp)] for inp in per_run]
    scores = judge(structure, t, out, per_run, rho, options.divergence_bound_deg)
    R = torque.n_runs
    keep = options.keep_traces and out.Y is not None
    empty = np.empty((R, 0))

    def trace(name: str) -> np.ndarray:
        return out.Y[:, YI[name]] if keep and out.Y is not None else empty

    theta = trace("theta_A")
    r_all = np.array([inp.c[CI["r"]] for inp in per_run])[:, None]
    e_arcsec = (r_all - theta) * RAD2ARCSEC if keep else theta
    signals = {n: trace(n) for n in ("d_hat", "T_do", "u_d", "u_b")}
    T_d = torque.rows() if keep else empty
    scoring_s = time.perf_counter() - t0
    return SimResult(
        t=t,
        theta_A_deg=theta * RAD2DEG,
        e_arcsec=e_arcsec,
        u_c=trace("u_c"),
        T_d=T_d,
        sat=trace("sat"),
        fine=trace("fine"),
        signals=signals,
        scores=scores,
        window=window,
        labels=labels or [f"run{i}" for i in range(R)],
        linear_spectral_radius=max(rho_of.values()),
        wall_s=kernel_s + scoring_s,
        compiled=True,
        wall_breakdown={"kernel": kernel_s, "scoring": scoring_s},
    )
