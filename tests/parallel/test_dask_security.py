"""Dask secured by default: the LocalCluster speaks TLS with its own throw-away certificates,
refuses clients without them, serves no HTTP route, and --cluster fails fast and clearly."""

from __future__ import annotations

import socket
import ssl
import urllib.error
import urllib.request

import pytest

from lct_opt.io.errors import ClusterError
from lct_opt.parallel.executors import DaskExecutor, connect, local_cluster

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def secured():
    cluster, security = local_cluster(1)
    yield cluster, security
    cluster.close()


def _add(x: int) -> int:
    return x + 1


def test_local_cluster_uses_tls_and_its_own_client_works(secured):
    cluster, security = secured
    assert cluster.scheduler_address.startswith("tls://127.0.0.1:")
    with distributed.Client(cluster, security=security) as c:
        assert c.submit(_add, 1).result() == 2


def test_client_with_other_credentials_is_refused(secured):
    """Another user's client, even with valid TLS certificates of its own CA, cannot join."""
    cluster, _ = secured
    other = distributed.security.Security.temporary()
    with pytest.raises((OSError, TimeoutError)):
        distributed.Client(cluster.scheduler_address, security=other, timeout=3)


def test_tls_handshake_without_a_client_certificate_is_refused(secured):
    """A raw TLS connection that presents no certificate is closed by the scheduler."""
    cluster, _ = secured
    host, port = cluster.scheduler_address.removeprefix("tls://").rsplit(":", 1)
    ctx = ssl.create_default_context()
    ctx.check_hostname = False
    ctx.verify_mode = ssl.CERT_NONE
    with socket.create_connection((host, int(port)), timeout=5) as raw:
        with pytest.raises((ssl.SSLError, ConnectionError, OSError)):
            with ctx.wrap_socket(raw, server_hostname=host) as tls:
                tls.sendall(b"\x00" * 8)
                if not tls.recv(1):  # TLS 1.3: the refusal arrives on the first read
                    raise ConnectionError("closed by the scheduler")


def test_plain_tcp_client_is_refused(secured):
    cluster, _ = secured
    plain = cluster.scheduler_address.replace("tls://", "tcp://")
    with pytest.raises((OSError, TimeoutError, AssertionError, TypeError, ValueError)):
        distributed.Client(plain, timeout=3)


def test_no_http_route_is_served(secured):
    """The dashboard is off and the scheduler's HTTP port (Dask always opens one) answers 404
    to everything, /health and /info included; nothing listens on 8787 for this cluster."""
    cluster, _ = secured
    ports = [s.getsockname()[1] for s in cluster.scheduler.http_server._sockets.values()]
    assert ports and 8787 not in ports
    for path in ("/", "/health", "/info/main/workers.html", "/metrics", "/status"):
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"http://127.0.0.1:{ports[0]}{path}", timeout=5)
        assert err.value.code == 404, path


def test_unreachable_cluster_fails_fast_with_a_clear_error():
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ClusterError, match=r"tcp://127.0.0.1:\d+: cannot connect within 1 s.*Fix:"):
        connect(f"tcp://127.0.0.1:{port}", None, 1.0)  # the configured timeout, not Dask's 30 s


def test_executor_starts_a_tls_local_cluster_by_default():
    ex = DaskExecutor(1, tune_allocator=False)  # a LocalCluster of its own, with TLS
    try:
        assert ex.client.scheduler.address.startswith("tls://")
        assert ex.map(_add, [1, 2, 3]) == [2, 3, 4]
    finally:
        ex.close()
