"""The lane layout of batched runs: runs in groups of vector lanes, torque step by step.

Owns how the runs of a batch map onto the compiled kernels' lanes (full groups of
:data:`VECTOR_LANES` runs, the rest one lane at a time) and the torque in that layout. Must
not compute a torque or simulate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VECTOR_LANES = 4
"""Runs advanced together by one vector instruction (4 doubles per AVX2 register)."""


def lane_groups(n_runs: int) -> list[tuple[int, int, int]]:
    """``(lanes, n_chunks, first_run)`` of each group: full groups of :data:`VECTOR_LANES`
    runs first, then the remaining runs one lane each (the scalar kernels)."""
    full = n_runs // VECTOR_LANES
    out = []
    if full:
        out.append((VECTOR_LANES, full, 0))
    if n_runs % VECTOR_LANES:
        out.append((1, n_runs % VECTOR_LANES, full * VECTOR_LANES))
    return out


@dataclass(frozen=True, eq=False)
class LaneTorque:
    """The wind torque of a batch in the kernels' layout.

    Attributes
    ----------
    n_runs, n_steps : int
    blocks : tuple of ndarray
        One per :func:`lane_groups` group, ``(n_chunks, n_steps, lanes)``, N m: run
        ``first_run + chunk * lanes + lane`` at step k is ``block[chunk, k, lane]``.
    """

    n_runs: int
    n_steps: int
    blocks: tuple[np.ndarray, ...]

    @classmethod
    def empty(cls, n_runs: int, n_steps: int) -> LaneTorque:
        """Uninitialised blocks for ``n_runs`` runs of ``n_steps`` steps."""
        blocks = tuple(np.empty((nc, n_steps, L)) for L, nc, _ in lane_groups(n_runs))
        return cls(n_runs, n_steps, blocks)

    @classmethod
    def from_rows(cls, T_d: np.ndarray) -> LaneTorque:
        """From one row per run, (n_runs, n_steps), N m."""
        T_d = np.atleast_2d(np.asarray(T_d, dtype=float))
        R, N = T_d.shape
        blocks = []
        for L, nc, r0 in lane_groups(R):
            rows = T_d[r0 : r0 + nc * L].reshape(nc, L, N)
            blocks.append(np.ascontiguousarray(rows.transpose(0, 2, 1)))
        return cls(R, N, tuple(blocks))

    def rows(self) -> np.ndarray:
        """One row per run, (n_runs, n_steps), N m."""
        return np.concatenate([b.transpose(0, 2, 1).reshape(-1, self.n_steps) for b in self.blocks])
