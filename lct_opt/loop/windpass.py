"""The wind pre-pass of the batched simulator: seeded gusts to torque in compiled code.

Owns the C source of the gust recursion (several runs per vector instruction), its build and
its driver: NumPy still draws every run's white noise (:func:`lct_opt.model.wind.draw_noise`
on :func:`lct_opt.model.wind.run_rng`), then the state recursion, the Eq. 35 scale and the
torque run in C, in the order :class:`lct_opt.model.wind.GustPlan` states, so the torque is
:func:`lct_opt.model.wind.realize_batch`'s bit for bit. Must not simulate the loop.
"""

from __future__ import annotations

import ctypes
import hashlib
import threading
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np

from lct_opt.loop.compiled import compile_source
from lct_opt.loop.lanes import VECTOR_LANES, LaneTorque, lane_groups
from lct_opt.model.params import WindParams
from lct_opt.model.scenario import Scenario
from lct_opt.model.wind.realization import GustPlan

BLOCK = 64
"""Steps of noise regrouped lane by lane at a time (a 22 kB buffer for 11 states)."""

_TEMPLATE = """
int lct_wind_@L@(long N, const double *restrict Lp, const double *restrict Lq,
    const long *restrict act, long nact, const double *restrict Ad,
    const double *restrict C, const long *restrict cnz, long ncnz,
    const double *restrict Ce, const long *restrict cenz, long ncenz,
    const double *restrict z0, const double *const *restrict E, double vbar, double k_T,
    double target, const double *restrict fixed, double *restrict T, double *restrict scale)
{
  enum { L = @L@ };
  double x[NS][L], xn[NS][L], mx[L], mn[L], blk[BLOCK][NS][L];
  for (int i = 0; i < NS; ++i) for (int l = 0; l < L; ++l) {
    double v = Lp[i*NS] * z0[l*NS];
    for (int j = 1; j < NS; ++j) v = v + Lp[i*NS+j] * z0[l*NS+j];
    x[i][l] = v;
  }
  for (int l = 0; l < L; ++l) { mx[l] = -INFINITY; mn[l] = INFINITY; }
  for (long kb = 0; kb < N; kb += BLOCK) {
    long nb = N - 1 - kb; if (nb > BLOCK) nb = BLOCK;
    for (long t = 0; t < nb; ++t) for (int j = 0; j < NS; ++j) for (int l = 0; l < L; ++l)
      blk[t][j][l] = E[l][(kb+t)*NS + j];
    long ne = N - kb; if (ne > BLOCK) ne = BLOCK;
    for (long t = 0; t < ne; ++t) {
      const long k = kb + t;
      double dv[L], dve[L];
      for (int l = 0; l < L; ++l) dv[l] = C[cnz[0]] * x[cnz[0]][l];
      for (long q = 1; q < ncnz; ++q) {
        const double c = C[cnz[q]]; const long j = cnz[q];
        for (int l = 0; l < L; ++l) dv[l] = dv[l] + c * x[j][l];
      }
      for (int l = 0; l < L; ++l) dve[l] = Ce[cenz[0]] * x[cenz[0]][l];
      for (long q = 1; q < ncenz; ++q) {
        const double c = Ce[cenz[q]]; const long j = cenz[q];
        for (int l = 0; l < L; ++l) dve[l] = dve[l] + c * x[j][l];
      }
      for (int l = 0; l < L; ++l) {
        mx[l] = dv[l] > mx[l] ? dv[l] : mx[l];
        mn[l] = dv[l] < mn[l] ? dv[l] : mn[l];
        T[k*L + l] = dve[l];
      }
      if (k == N - 1) break;
      for (int i = 0; i < NS; ++i) {
        double acc[L];
        { const double c = Lq[i*NS + act[0]];
          for (int l = 0; l < L; ++l) acc[l] = c * blk[t][act[0]][l]; }
        for (long q = 1; q < nact; ++q) {
          const double c = Lq[i*NS + act[q]]; const long j = act[q];
          for (int l = 0; l < L; ++l) acc[l] = acc[l] + c * blk[t][j][l];
        }
        if (i > 0) {
          double cpl[L];
          for (int l = 0; l < L; ++l) cpl[l] = Ad[i*NS] * x[0][l];
          for (int j = 1; j < i; ++j) {
            const double c = Ad[i*NS+j];
            for (int l = 0; l < L; ++l) cpl[l] = cpl[l] + c * x[j][l];
          }
          for (int l = 0; l < L; ++l) acc[l] = acc[l] + cpl[l];
        }
        for (int l = 0; l < L; ++l) xn[i][l] = Ad[i*NS+i] * x[i][l] + acc[l];
      }
      for (int i = 0; i < NS; ++i) for (int l = 0; l < L; ++l) x[i][l] = xn[i][l];
    }
  }
  for (int l = 0; l < L; ++l)
    scale[l] = fixed ? fixed[l] : target / (0.5 * (mx[l] - mn[l]));
  for (long k = 0; k < N; ++k) for (int l = 0; l < L; ++l) {
    const double v = vbar + T[k*L + l] * scale[l];
    T[k*L + l] = (k_T * v) * fabs(v);
  }
  return 0;
}
"""
"""One lane count's function. Each sum runs in increasing j like NumPy's: the terms it
leaves out (zero columns of L_q, zero entries of C and C_e) add a signed zero there."""


def wind_source(n_states: int, lanes: Sequence[int]) -> str:
    """C source of ``lct_wind_<L>`` for each lane count, for a filter of ``n_states``."""
    head = f"#include <math.h>\n#define NS {n_states}\n#define BLOCK {BLOCK}\n"
    return head + "".join(_TEMPLATE.replace("@L@", str(L)) for L in lanes)


def _source_key() -> str:
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]


@lru_cache(maxsize=8)
def _library(n_states: int) -> ctypes.CDLL | None:
    """The compiled pre-pass for a filter of ``n_states`` (vector and scalar lanes); None
    without a compiler."""
    lanes = (VECTOR_LANES, 1)
    built = compile_source(
        f"windpass|n{n_states}|L{lanes}|{_source_key()}", lambda: wind_source(n_states, lanes)
    )
    return None if built is None else ctypes.CDLL(str(built.so))


def prepare(scenario: Scenario, wind_params: WindParams) -> bool:
    """Build (or load) the pre-pass a scenario's wind needs; False without a compiler.

    A sweep calls it once before its workers start, so that they load the cached object.
    """
    from lct_opt.model import wind

    plan = wind.gust_plan(scenario, wind_params)
    return plan is None or _library(plan.filter.Ad.shape[0]) is not None


def _ptr(a: np.ndarray | None) -> ctypes.c_void_p:
    return ctypes.c_void_p(0 if a is None else a.ctypes.data)


def torque_lanes(
    scenario: Scenario,
    wind_params: WindParams,
    seeds: Sequence[int],
    k_T: float | None = None,
) -> LaneTorque | None:
    """The torque of the runs, in the kernels' lane layout; None without a C compiler.

    Row r of ``.rows()`` equals ``realize_batch(scenario, wind_params, seeds)[:, r]`` bit
    for bit.

    Raises
    ------
    ConfigError
        For a negative seed, or a wind :func:`lct_opt.model.wind.gust_plan` refuses.
    """
    from lct_opt.model import wind

    rngs = [wind.run_rng(scenario, s) for s in seeds]  # validates the seeds
    plan = wind.gust_plan(scenario, wind_params, k_T)
    out = LaneTorque.empty(len(rngs), scenario.n_steps)
    if plan is None:
        kT = wind_params.k_T if k_T is None else float(k_T)
        for b in out.blocks:
            b[...] = wind.wind_torque(scenario.mean_speed + np.zeros(1), kT)[0]
        return out
    lib = _library(plan.filter.Ad.shape[0])
    if lib is None or not _fill(lib, plan, rngs, out):
        return None
    return out


_scratch = threading.local()


def _buffers(n_lanes: int, n_steps: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-thread noise buffers (lanes, n) and (lanes, n_steps - 1, n), reused across calls
    so that a small batch does not pay for fresh pages."""
    key = (n_lanes, n_steps, n)
    if getattr(_scratch, "key", None) != key:
        _scratch.key = key
        _scratch.z0 = np.empty((n_lanes, n))
        _scratch.noise = np.empty((n_lanes, n_steps - 1, n))
    return _scratch.z0, _scratch.noise


def _fill(
    lib: ctypes.CDLL, plan: GustPlan, rngs: list[np.random.Generator], out: LaneTorque
) -> bool:
    """Draw and realise every run into ``out``; False for a filter without noise or output."""
    from lct_opt.model import wind

    d = plan.filter
    n, N = d.Ad.shape[0], out.n_steps
    Lq = np.ascontiguousarray(plan.Lq)
    act = np.flatnonzero(np.any(Lq != 0.0, axis=0)).astype(np.int64)
    C, Ce = (np.ascontiguousarray(M[0], dtype=float) for M in (d.C, d.C_e))
    cnz, cenz = (np.flatnonzero(v).astype(np.int64) for v in (C, Ce))
    if act.size == 0 or cnz.size == 0 or cenz.size == 0:
        return False
    Lp, Ad = np.ascontiguousarray(plan.Lp), np.ascontiguousarray(d.Ad)
    groups = lane_groups(len(rngs))
    n_lanes = max(L for L, _, _ in groups)
    z0, noise = _buffers(n_lanes, N, n)
    ptrs = (ctypes.c_void_p * n_lanes)(*[noise[lane].ctypes.data for lane in range(n_lanes)])
    fixed = None if plan.fixed_scale is None else np.full(n_lanes, plan.fixed_scale)
    scale = np.empty(n_lanes)
    head = [_ptr(Lp), _ptr(Lq), _ptr(act), ctypes.c_long(act.size), _ptr(Ad)]
    head += [_ptr(C), _ptr(cnz), ctypes.c_long(cnz.size), _ptr(Ce), _ptr(cenz)]
    head += [ctypes.c_long(cenz.size), _ptr(z0), ptrs, ctypes.c_double(plan.mean_speed)]
    head += [ctypes.c_double(plan.k_T), ctypes.c_double(plan.amplitude), _ptr(fixed)]
    for block, (L, nc, r0) in zip(out.blocks, groups, strict=True):
        fn = getattr(lib, f"lct_wind_{L}")
        for ch in range(nc):
            for lane in range(L):
                wind.draw_noise(rngs[r0 + ch * L + lane], z0[lane], noise[lane])
            fn(ctypes.c_long(N), *head, _ptr(block[ch]), _ptr(scale))
    return True
