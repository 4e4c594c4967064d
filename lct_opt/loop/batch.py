"""The batched loop kernel: many runs per compiled call, scored as they run.

Owns building, loading and calling the kernel that :mod:`lct_opt.loop.codegen` writes, and
its outputs per run (window error, events, final state, traces on request). Must not
generate wind or judge a run (:mod:`lct_opt.loop.simulator` turns the events into scores).
"""

from __future__ import annotations

import ctypes
import hashlib
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from lct_opt.loop.codegen import LANE_LOOP_MARK, SCORE_NAMES, kernel_source
from lct_opt.loop.compiled import compile_source
from lct_opt.loop.inputs import LoopInputs
from lct_opt.loop.lanes import VECTOR_LANES, LaneTorque, lane_groups
from lct_opt.loop.structure import CI, MAT_NAMES, Y_NAMES, LoopStructure

_LOOP_DIR = Path(__file__).resolve().parent
_SOURCES = [
    *(_LOOP_DIR / f"{m}.py" for m in ("structure", "step", "codegen", "batch")),
    *sorted((_LOOP_DIR.parent / "controllers").glob("*.py")),
]


def _source_hash() -> str:
    h = hashlib.sha256()
    for p in _SOURCES:
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class KernelOutput:
    """What the kernel returns for a batch, one row per run.

    Attributes
    ----------
    ew : ndarray, (n_runs, n_window)
        Error over the window ``k0 <= k < k1``, arcsec (rows contiguous).
    events : ndarray, (n_runs, len(SCORE_NAMES))
        The :data:`lct_opt.loop.codegen.SCORE_NAMES` of each run.
    s_end : ndarray, (n_runs, n_state)
        The state after the last step.
    Y : ndarray or None, (n_runs, len(Y_NAMES), N)
        The traces of :data:`Y_NAMES`, when asked for.
    """

    ew: np.ndarray
    events: np.ndarray
    s_end: np.ndarray
    Y: np.ndarray | None


class BatchKernel:
    """The compiled batched kernel of one loop structure and step.

    Parameters
    ----------
    structure : LoopStructure
    dt : float
        Plant step, s.

    Attributes
    ----------
    vectorized : bool
        gcc reported the vector kernel's lane loops vectorised (``-fopt-info-vec``).
    vector_report : str
        gcc's report for the build.
    """

    def __init__(self, structure: LoopStructure, dt: float) -> None:
        lib = _library(structure, dt)
        if lib is None:
            raise RuntimeError("no C compiler: the batched kernel is not available")
        self.structure = structure
        self.dt = dt
        self._lib, self.vector_report, self._lane_lines = lib
        self.vectorized = _vectorized(self.vector_report, self._lane_lines)

    @staticmethod
    def available(structure: LoopStructure, dt: float) -> bool:
        """Whether the kernel can be built here (a C compiler is found)."""
        return _library(structure, dt) is not None

    def run(
        self,
        inputs: LoopInputs,
        torque: LaneTorque,
        window: tuple[int, int],
        bound_deg: float,
        traces: bool = False,
    ) -> KernelOutput:
        """Run every lane of ``torque`` on the loop ``inputs``.

        Parameters
        ----------
        inputs : LoopInputs
            Fits the structure (checked by the caller).
        torque : LaneTorque
            N m, one run per lane.
        window : tuple of int
            Scoring steps ``[k0, k1)``.
        bound_deg : float
            Divergence bound on |e|, deg.
        traces : bool
            Also return the traces.
        """
        k0, k1 = window
        N, R, st = torque.n_steps, torque.n_runs, self.structure
        P = np.concatenate(
            [np.asarray(inputs.mats[n], dtype=float).ravel(order="F") for n in MAT_NAMES]
            + [np.asarray(inputs.c, dtype=float)]
        )
        s0 = np.ascontiguousarray(inputs.s0, dtype=float)
        band = float(inputs.c[CI["delta_h"]] + inputs.c[CI["hysteresis"]])
        n_sc, n_y = len(SCORE_NAMES), len(Y_NAMES)
        ew = np.empty((R, k1 - k0))
        ev = np.empty((R, n_sc))
        se = np.empty((R, st.n_state))
        Y = np.empty((R, n_y, N)) if traces else None
        for block, (L, nc, r0) in zip(torque.blocks, lane_groups(R), strict=True):
            EW = np.empty((nc, k1 - k0, L))
            SC = np.empty((nc, n_sc, L))
            SE = np.empty((nc, st.n_state, L))
            YL = np.empty((nc, N, n_y, L)) if traces else None
            rc = getattr(self._lib, f"lct_batch_{L}")(
                ctypes.c_long(nc),
                ctypes.c_long(N),
                ctypes.c_long(k0),
                ctypes.c_long(k1),
                _ptr(P),
                _ptr(s0),
                _ptr(np.ascontiguousarray(block)),
                _ptr(EW),
                _ptr(SC),
                _ptr(YL),
                _ptr(SE),
                ctypes.c_double(bound_deg),
                ctypes.c_double(band),
            )
            if rc != 0:  # pragma: no cover - the kernel always returns 0
                raise RuntimeError(f"lct_batch_{L} returned {rc}")
            rows = slice(r0, r0 + nc * L)
            ew[rows] = EW.transpose(0, 2, 1).reshape(nc * L, k1 - k0)
            ev[rows] = SC.transpose(0, 2, 1).reshape(nc * L, n_sc)
            se[rows] = SE.transpose(0, 2, 1).reshape(nc * L, st.n_state)
            if Y is not None and YL is not None:
                Y[rows] = YL.transpose(0, 3, 2, 1).reshape(nc * L, n_y, N)
        return KernelOutput(ew, ev, se, Y)


def _ptr(a: np.ndarray | None) -> ctypes.c_void_p:
    return ctypes.c_void_p(0 if a is None else a.ctypes.data)


@lru_cache(maxsize=32)
def _library(structure: LoopStructure, dt: float) -> tuple[ctypes.CDLL, str, list[int]] | None:
    """The loaded kernel, gcc's vectorisation report and the vector kernel's lane-loop lines;
    None without a compiler."""
    lanes = (VECTOR_LANES, 1)
    key = f"batch|{structure.key}|dt{dt!r}|L{lanes}|{_source_hash()}"
    built = compile_source(key, lambda: kernel_source(structure, dt, lanes))
    if built is None:
        return None
    lines = _lane_lines(built.source.read_text(), VECTOR_LANES)
    return ctypes.CDLL(str(built.so)), built.vector_report, lines


def _lane_lines(source: str, lanes: int) -> list[int]:
    """1-based lines of the lane loops of ``lct_batch_<lanes>`` in ``source``."""
    lines, inside = [], False
    for i, ln in enumerate(source.splitlines(), start=1):
        if ln.startswith("int lct_batch_"):
            inside = ln.startswith(f"int lct_batch_{lanes}(")
        elif inside and LANE_LOOP_MARK in ln:
            lines.append(i)
    return lines


def _vectorized(report: str, lines: list[int]) -> bool:
    """Whether gcc's report says every given loop line was vectorised."""
    done = {int(m.group(1)) for m in re.finditer(r":(\d+):\d+: optimized: loop vectorized", report)}
    return bool(lines) and all(ln in done for ln in lines)
