"""The Dask worker plugin that applies :func:`lct_opt.parallel.allocator.configure` on each worker.

Imported only by the Dask executor (the ``dask`` extra). The scheduler keeps the plugin and
runs it on every worker that joins later, so a restarted worker is configured too.
"""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

from lct_opt.parallel import allocator


class AllocatorPlugin(WorkerPlugin):
    """Fixes the worker's malloc thresholds when it starts (speed only)."""

    name = "lct-opt-allocator"

    def setup(self, worker: object) -> None:
        allocator.configure()
