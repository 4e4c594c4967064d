"""Memory-allocator settings for the processes that run batches of closed-loop simulations.

A 20 s run at 1 kHz handles arrays of 20 001 samples (160 kB for one signal, 1.6 MB for
the simulator's outputs) that live for one run. glibc serves blocks above its *mmap
threshold* with fresh pages from the kernel and returns them on ``free``; by default the
threshold rises after the first such block is freed, so later runs reuse heap memory that
is already mapped. Setting ``MALLOC_TRIM_THRESHOLD_`` in the environment switches that
adaptation off and leaves the threshold at 128 KiB. Dask's nanny does exactly that for
every worker (``distributed.nanny.pre-spawn-environ``, 64 KiB), and then each run pays
page faults on every array (256 per MiB; ``tests/test_allocator.py`` counts them): a sweep
on two Dask workers reached 54-67 % parallel efficiency instead of 94 %
(``benchmarks/bench_sweep.py``, rows ``dask-env`` and ``dask``).

:func:`configure` fixes both thresholds explicitly, so a worker behaves the same whatever
its environment says. Only speed changes: the arithmetic, and so every result, is the
same. Elsewhere than glibc it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import platform

MMAP_THRESHOLD = 32 * 2**20
"""Blocks below this many bytes come from the heap (glibc's largest adaptive value)."""

TRIM_THRESHOLD = 64 * 2**20
"""Free memory at the top of the heap, bytes, kept before it is returned to the system."""

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter numbers (malloc.h)


def configure() -> bool:
    """Set this process's glibc malloc thresholds for batch simulation.

    Returns
    -------
    bool
        True when both were set; False where the C library is not glibc or refuses.
    """
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    name = ctypes.util.find_library("c")
    if name is None:  # pragma: no cover - glibc always has one
        return False
    mallopt = ctypes.CDLL(name).mallopt
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    ok_mmap = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    ok_trim = mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    return ok_mmap and ok_trim


def reuse_faults(nbytes: int = 2**20, repeats: int = 8) -> float:
    """Minor page faults per allocation when a block is allocated, filled and freed repeatedly.

    A diagnostic of the setting above: near 0 when freed blocks are reused from the heap,
    about ``nbytes / 4096`` when each comes fresh from the kernel. Call it in a worker
    (``client.run(reuse_faults)``) to see which a cluster does.

    Parameters
    ----------
    nbytes : int
        Block size, bytes.
    repeats : int
        Allocations timed after one untimed warm-up.

    Returns
    -------
    float
        Mean minor page faults per allocation.
    """
    import resource

    import numpy as np

    def once() -> None:
        a = np.empty(nbytes // 8)
        a.fill(1.0)
        del a

    once()
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(repeats):
        once()
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / repeats
