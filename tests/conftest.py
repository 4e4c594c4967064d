"""Shared fixtures: real Dask LocalClusters (skipped where the dask extra is missing)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest


def _local_cluster():
    """Two worker processes, one thread each, on loopback; no dashboard."""
    distributed = pytest.importorskip("distributed")
    return distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )


@pytest.fixture(scope="module")
def cluster() -> Iterator[object]:
    """A LocalCluster shared by a module's tests."""
    c = _local_cluster()
    yield c
    c.close()


@pytest.fixture
def fresh_cluster() -> Iterator[object]:
    """A LocalCluster of its own, for a test that needs workers nobody configured yet."""
    c = _local_cluster()
    yield c
    c.close()
