"""The malloc setting of simulating processes: its premise and its effect, by page faults.

Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_`` set, which freezes glibc's mmap
threshold at 128 KiB: each freed 1 MiB block is returned to the kernel and the next one
comes with fresh pages, 1 MiB / 4 KiB = 256 minor faults. ``lct_opt.parallel.allocator.configure``
must bring that to (almost) nothing. Counting faults is exact, unlike timing.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from lct_opt.parallel import allocator

pytestmark = pytest.mark.skipif(
    platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only"
)

PAGES_PER_MIB = 2**20 // 4096
"""Minor faults of a 1 MiB block served with fresh pages (4 KiB pages on x86-64 Linux)."""


def test_configure_stops_fresh_pages_per_block():
    code = (
        "from lct_opt.parallel import allocator\n"
        "b = allocator.reuse_faults()\n"
        "ok = allocator.configure()\n"
        "print(b, ok, allocator.reuse_faults())\n"
    )
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    ).stdout.split()
    before, ok, after = float(out[0]), out[1], float(out[2])
    assert before >= 0.9 * PAGES_PER_MIB  # the premise: every block costs fresh pages
    assert ok == "True"
    assert after <= 2


def test_dask_workers_are_configured_by_the_executor(fresh_cluster):
    from lct_opt.parallel.executors import DaskExecutor

    distributed = pytest.importorskip("distributed")
    with distributed.Client(fresh_cluster) as c:  # no plugin yet
        env = c.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_"))
        before = c.run(allocator.reuse_faults)
    ex = DaskExecutor(2, fresh_cluster.scheduler_address)
    try:
        after = ex.client.run(allocator.reuse_faults)
    finally:
        ex.close()
    assert len(after) == 2
    if all(env.values()):  # Dask's default nanny environment: the slow case exists
        assert all(f >= 0.9 * PAGES_PER_MIB for f in before.values()), before
    assert all(f <= 2 for f in after.values()), after
