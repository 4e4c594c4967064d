"""Executors for batches of independent work: serial, a local process pool, or Dask.

Owns where work runs, not what it computes. Every executor returns results in the order of
the inputs, so the same work gives the same numbers whichever runs it. Dask is an optional
extra (``pip install -e .[dask]``), imported only when asked for.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

from lct_opt.io.errors import ClusterError, LctOptError
from lct_opt.parallel import allocator

EXECUTORS = ("serial", "local", "dask")

DEFAULT_CONNECT_TIMEOUT_S = 10.0
"""How long a connection to ``--cluster`` may take before it is refused, s."""

NO_HTTP_ROUTES: dict[str, list[str]] = {
    "distributed.scheduler.http.routes": [],
    "distributed.worker.http.routes": [],
}
"""Dask configuration of a LocalCluster: its scheduler and workers serve no HTTP route (no
dashboard, no /health, no /metrics, no /info); Dask still opens its HTTP port, on loopback
and on a random port, where everything answers 404."""


@dataclass(frozen=True)
class TlsFiles:
    """TLS certificates for a connection to a Dask scheduler (PEM files).

    Attributes
    ----------
    ca_file : str
        The certificate authority that signed the scheduler's and workers' certificates.
    cert : str
        This client's certificate.
    key : str or None
        Its private key (None when it is inside ``cert``).
    """

    ca_file: str
    cert: str
    key: str | None = None

    def security(self):
        from distributed.security import Security

        return Security(
            tls_ca_file=self.ca_file,
            tls_client_cert=self.cert,
            tls_client_key=self.key,
            require_encryption=True,
        )


class MissingExtraError(LctOptError, ImportError):
    """An optional dependency is not installed; the message names the extra."""


@dataclass(frozen=True)
class ExecutorOptions:
    """Where to run.

    Attributes
    ----------
    kind : str
        ``"serial"``, ``"local"`` (process pool, the default) or ``"dask"``.
    workers : int
        Worker processes (0: one per core).
    cluster : str or None
        Dask scheduler address (``tcp://host:8786``); None starts a LocalCluster bound to
        loopback.
    tune_allocator : bool
        Fix glibc's malloc thresholds in every process that simulates (the workers, or this
        process when serial); see :mod:`lct_opt.parallel.allocator`. Speed only, never results.
    insecure : bool
        Start the LocalCluster without TLS (by default it uses TLS with throw-away
        certificates, so no other local user can connect to it and run code in its workers).
    tls : TlsFiles or None
        Certificates for ``cluster`` (None: Dask's own configuration, ``distributed.comm.tls``).
    connect_timeout : float
        How long connecting to ``cluster`` may take, s.
    """

    kind: str = "local"
    workers: int = 0
    cluster: str | None = None
    tune_allocator: bool = True
    insecure: bool = False
    tls: TlsFiles | None = None
    connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ValueError(f"executor must be one of {EXECUTORS}, got {self.kind!r}")
        if self.workers < 0:
            raise ValueError("workers must be >= 0")
        if not 0 < self.connect_timeout < float("inf"):
            raise ValueError("connect_timeout must be a positive, finite number of seconds")

    @property
    def n_workers(self) -> int:
        return self.workers or (os.cpu_count() or 1)


class Executor:
    """Maps a picklable function over items in this process; results in input order.

    Parameters
    ----------
    tune_allocator : bool
        Apply :func:`lct_opt.parallel.allocator.configure` to this process.
    """

    kind = "serial"

    def __init__(self, tune_allocator: bool = True) -> None:
        if tune_allocator:
            allocator.configure()

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        return list(self.imap(fn, items))

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """Yield results in input order as they become available."""
        for it in items:
            yield fn(it)

    def close(self) -> None:
        pass

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalExecutor(Executor):
    """A process pool on this machine (spawned workers: no inherited state)."""

    kind = "local"

    def __init__(self, workers: int, tune_allocator: bool = True) -> None:
        import multiprocessing

        self._pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=allocator.configure if tune_allocator else None,
        )

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        futures = [self._pool.submit(fn, it) for it in items]
        for f in futures:
            yield f.result()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor(Executor):
    """Dask distributed: an existing scheduler, or a LocalCluster on loopback.

    Tasks are retried on another worker if one dies (``retries``), so a lost worker does
    not lose the work; results are gathered in input order. With ``tune_allocator`` a
    worker plugin fixes the malloc thresholds of every worker, present and future (Dask's
    nanny sets ``MALLOC_TRIM_THRESHOLD_``, which costs a third or more of the simulation
    speed; see :mod:`lct_opt.parallel.allocator`).
    """

    kind = "dask"

    def __init__(
        self,
        workers: int,
        cluster: str | None = None,
        retries: int = 3,
        tune_allocator: bool = True,
        insecure: bool = False,
        tls: TlsFiles | None = None,
        connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S,
    ) -> None:
        try:
            from dask.distributed import Client

            from lct_opt.parallel.dask_plugin import AllocatorPlugin
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise MissingExtraError(
                "the dask executor needs the optional extra: pip install -e '.[dask]'"
            ) from exc
        self._cluster = None
        if cluster is None:
            self._cluster, security = local_cluster(workers, insecure)
            self.client = Client(self._cluster, security=security)
        else:
            self.client = connect(cluster, tls, connect_timeout)
        if tune_allocator:
            self.client.register_plugin(AllocatorPlugin(), name=AllocatorPlugin.name)
        self.retries = retries

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        futures = self.client.map(fn, list(items), pure=False, retries=self.retries)
        for f in futures:
            yield f.result()

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def local_cluster(workers: int, insecure: bool = False):
    """A LocalCluster on loopback with no HTTP routes; with TLS unless ``insecure``.

    Returns
    -------
    (LocalCluster, Security or None)
        The cluster and the credentials a client needs to join it (None when insecure).
        The certificates are made for this cluster alone and live in this process's memory.
    """
    import dask
    from dask.distributed import LocalCluster

    security = None
    kw: dict[str, Any] = {}
    if not insecure:
        from distributed.security import Security

        security = Security.temporary()
        kw = {"security": security, "protocol": "tls://"}
    with dask.config.set(NO_HTTP_ROUTES):
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            worker_dashboard_address=None,
            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
            **kw,
        )
    return cluster, security


def connect(address: str, tls: TlsFiles | None, timeout: float):
    """A Dask client of the scheduler at ``address``, within ``timeout`` seconds.

    Raises
    ------
    ClusterError
        When the scheduler cannot be reached in time, or refuses the credentials.
    """
    from dask.distributed import Client

    security = tls.security() if tls is not None else None
    try:
        return Client(address, timeout=timeout, security=security)
    except (OSError, TimeoutError, ValueError, TypeError, AssertionError) as exc:
        hint = (
            "give the certificates with --tls-ca-file, --tls-cert and --tls-key"
            if address.startswith("tls://")
            else "check the address and that the scheduler is running"
        )
        raise ClusterError(
            f"--cluster {address}: cannot connect within {timeout:g} s "
            f"({type(exc).__name__}: {str(exc)[:200]}). Fix: {hint}, or raise "
            "--connect-timeout"
        ) from exc


def make_executor(options: ExecutorOptions) -> Executor:
    """The executor ``options`` asks for."""
    tune = options.tune_allocator
    if options.kind == "serial":
        return Executor(tune)
    if options.kind == "local":
        return LocalExecutor(options.n_workers, tune)
    return DaskExecutor(
        options.n_workers,
        options.cluster,
        tune_allocator=tune,
        insecure=options.insecure,
        tls=options.tls,
        connect_timeout=options.connect_timeout,
    )
