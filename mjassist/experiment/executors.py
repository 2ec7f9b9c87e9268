"""Where the jobs of a study, an evaluation or a sweep run: in this process, in a local pool of
forked processes, or on a Dask cluster. Every executor yields each job's result once, in job
order, so the rows a run writes come out in key order and byte-identical whichever ran them.

Dask is optional (``pip install 'mjassist[cluster]'``); it is imported only when a cluster is
asked for. A local cluster listens on the loopback address only and has no dashboard; a remote
scheduler is reached over TCP or, with certificates, TLS (``distributed.Security``).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Protocol, TypeVar

from mjassist.errors import ClusterError, InvalidArgumentError
from mjassist.provenance import RESULT_VERSIONS, versions

log = logging.getLogger(__name__)

Job = TypeVar("Job")

# Dask's own default for the workers a nanny starts; set explicitly so a user's Dask
# configuration cannot make a local cluster's BLAS multi-threaded.
SINGLE_THREADED_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
# Dask's worker defaults suit memory-heavy dataframe work; these trials are small and CPU-bound.
# The nanny's MALLOC_TRIM_THRESHOLD_=65536 also freezes glibc's mmap threshold at 128 kB, so
# numpy's many larger temporaries are mapped, zeroed and unmapped on every allocation; the
# statistical profiler samples the task thread's stack every 10 ms for a dashboard a local cluster
# does not have. Together they cost these trials about a sixth of their throughput (docs/cluster.md).
LOCAL_WORKER_CONFIG = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
}
# How ``worker_settings`` reports a worker started with LOCAL_WORKER_CONFIG.
_LEAN_SETTINGS = {"MALLOC_TRIM_THRESHOLD_": None, "profile": False}
CONNECT_TIMEOUT_S = 10.0
SCHEMES = ("tcp", "tls")
INSTALL_HINT = "install it with: pip install 'mjassist[cluster]' (dask[distributed])"


def max_workers() -> int:
    """The most worker processes a local run takes: four per core."""
    return 4 * (os.cpu_count() or 1)


@functools.cache
def worker_versions() -> str:
    """This process's result-moving versions, as a row records them:
    ``"mjassist=0.2.0 mujoco=4.1.0 ..."`` (the same on every worker of a uniform cluster)."""
    found = versions()
    return " ".join(f"{k}={found.get(k)}" for k in RESULT_VERSIONS)


def single_threaded_blas() -> None:
    """Limit this process's BLAS to one thread: workers share the cores among themselves."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")


class Executor(Protocol):
    """Runs ``fn`` over jobs; ``map`` yields every result once, in job order."""

    name: str

    @property
    def n_workers(self) -> int: ...

    def map(self, fn: Callable[[Job], Any], jobs: Iterable[Job]) -> Iterator[Any]: ...


@dataclass
class SerialExecutor:
    """Every job in this process, one after another."""

    name: str = "serial"
    n_workers: int = 1

    def map(self, fn: Callable[[Job], Any], jobs: Iterable[Job]) -> Iterator[Any]:
        yield from map(fn, jobs)


START_METHODS = ("fork", "spawn")


@dataclass
class PoolExecutor:
    """A pool of ``n_workers`` processes on this machine (serial for one job), BLAS
    single-threaded. ``start_method`` "fork" (the default) lets workers inherit the loaded
    libraries, and suits work that opens no renderer in this process; "spawn" starts them fresh,
    for work that renders with OpenGL (the spatial world's depth cameras): a process forked after
    its parent made an EGL context hangs in its first render."""

    n_workers: int
    name: str = "pool"
    start_method: str = "fork"

    def __post_init__(self) -> None:
        n = self.n_workers
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= max_workers():
            raise InvalidArgumentError(f"workers must be between 1 and {max_workers()}; got {n!r}")
        if self.start_method not in START_METHODS:
            raise InvalidArgumentError(
                f"start_method must be one of {list(START_METHODS)}; got {self.start_method!r}"
            )

    def map(self, fn: Callable[[Job], Any], jobs: Iterable[Job]) -> Iterator[Any]:
        jobs = list(jobs)
        if self.n_workers == 1 or len(jobs) <= 1:
            yield from map(fn, jobs)
            return
        with get_context(self.start_method).Pool(self.n_workers, initializer=single_threaded_blas) as pool:
            yield from pool.imap(fn, jobs)


def executor_for(workers: int) -> SerialExecutor | PoolExecutor:
    """The local executor of ``--workers N``: serial for 1, a process pool otherwise."""
    pool = PoolExecutor(workers)
    return SerialExecutor() if pool.n_workers == 1 else pool


class DaskExecutor:
    """Jobs as tasks on a Dask cluster through ``client`` (a ``distributed.Client``). Results are
    buffered until every earlier job's has arrived, then yielded in order; a task whose worker
    dies is re-run by Dask's scheduler (up to its ``allowed-failures``), so each comes back once.
    Closing the iterator early (an error, Ctrl-C) cancels the tasks not yet done."""

    name = "dask"

    def __init__(self, client: Any) -> None:
        self.client = client

    @property
    def n_workers(self) -> int:
        return len(self.client.nthreads())  # every worker (scheduler_info lists only a few)

    def map(self, fn: Callable[[Job], Any], jobs: Iterable[Job]) -> Iterator[Any]:
        from distributed import as_completed

        jobs = list(jobs)
        if not jobs:
            return
        # Keys name the job kind (the dashboard's task names: block, scene_job, point_job) and are
        # new each run, so a resumed run's tasks are never taken for an earlier run's.
        token = uuid.uuid4().hex[:12]
        name = getattr(fn, "__name__", "job").strip("_") or "job"
        keys = [f"{name}-{token}-{i}" for i in range(len(jobs))]
        futures = self.client.map(_in_worker, [fn] * len(jobs), jobs, key=keys)
        index = {f.key: i for i, f in enumerate(futures)}
        ready: dict[int, Any] = {}
        next_i = 0
        try:
            for future in as_completed(futures):
                ready[index[future.key]] = _result(future)
                future.release()
                while next_i in ready:
                    yield ready.pop(next_i)
                    next_i += 1
        finally:
            left = [f for f in futures if not f.done()]
            if left:
                self.client.cancel(left)


def _in_worker(fn: Callable[[Job], Any], job: Job) -> Any:
    """``fn(job)`` on a Dask worker, its BLAS single-threaded first (workers that joined after
    the client connected were not reached by ``_check_workers``)."""
    _blas_once()
    return fn(job)


@functools.cache
def _blas_once() -> None:
    single_threaded_blas()


def _result(future: Any) -> Any:
    from distributed import KilledWorker

    try:
        return future.result()
    except KilledWorker as err:
        raise ClusterError(
            f"a task was lost with every worker it ran on ({err}); the rows written so far are kept: "
            "check the workers' memory and logs, then run again with --resume"
        ) from None
    except ImportError as err:  # raised on a worker, re-raised here
        raise ClusterError(_NOT_ON_WORKER.format(err=err)) from None


_NOT_ON_WORKER = (
    "a Dask worker cannot import mjassist or its stack ({err}); install mjassist from the same "
    "constraints.txt on every worker and start `dask worker` from that environment"
)


@dataclass(frozen=True)
class ClusterSpec:
    """``--cluster``: ``local:N`` (a LocalCluster of N single-threaded worker processes on the
    loopback address) or the address of a running scheduler (``tcp://host:8786``,
    ``tls://host:8786``; a bare ``host:port`` is TCP)."""

    n_local: int | None = None
    address: str | None = None

    @classmethod
    def parse(cls, text: str) -> ClusterSpec:
        if not isinstance(text, str) or not text.strip():
            raise InvalidArgumentError(f"--cluster must be local:N or a scheduler address; got {text!r}")
        text = text.strip()
        if text.startswith("local:"):
            n = text.removeprefix("local:")
            if not n.isdigit() or not 1 <= int(n) <= max_workers():
                raise InvalidArgumentError(
                    f"--cluster {text}: give local:N with N workers in 1..{max_workers()}"
                )
            return cls(n_local=int(n))
        scheme, sep, rest = text.partition("://")
        if not sep:
            scheme, rest = "tcp", text
        host, colon, port = rest.rpartition(":")
        if scheme not in SCHEMES or not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise InvalidArgumentError(
                f"--cluster {text!r} is not local:N or a scheduler address "
                f"({' or '.join(s + '://HOST:PORT' for s in SCHEMES)})"
            )
        return cls(address=f"{scheme}://{host}:{int(port)}")

    @property
    def tls(self) -> bool:
        return self.address is not None and self.address.startswith("tls://")


@dataclass(frozen=True)
class TlsFiles:
    """Certificates for a TLS scheduler (``--tls-ca-file``, ``--tls-cert``, ``--tls-key``); with
    none given, Dask's configuration (``distributed.comm.tls.*``) is used."""

    ca_file: Path | None = None
    cert: Path | None = None
    key: Path | None = None

    @property
    def given(self) -> bool:
        return any(p is not None for p in (self.ca_file, self.cert, self.key))

    def security(self) -> Any:
        from distributed.security import Security

        for flag, path in (
            ("--tls-ca-file", self.ca_file),
            ("--tls-cert", self.cert),
            ("--tls-key", self.key),
        ):
            if path is not None and not Path(path).is_file():
                raise InvalidArgumentError(f"{flag} {path} is not a file")
        if self.ca_file is None or self.cert is None:
            raise InvalidArgumentError(
                "TLS needs --tls-ca-file and --tls-cert (and --tls-key unless the certificate holds it)"
            )
        return Security(
            tls_ca_file=str(self.ca_file),
            tls_client_cert=str(self.cert),
            tls_client_key=None if self.key is None else str(self.key),
            require_encryption=True,
        )


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ClusterError(
            f"--cluster needs Dask distributed, which is not installed; {INSTALL_HINT}"
        ) from None
    return distributed


@contextlib.contextmanager
def dask_executor(
    spec: ClusterSpec, tls: TlsFiles = TlsFiles(), *, local_config: Mapping[str, Any] = LOCAL_WORKER_CONFIG
) -> Iterator[DaskExecutor]:
    """A DaskExecutor on ``spec``; a local cluster is started here, with the Dask configuration
    ``local_config`` for its workers (``{}``: Dask's defaults), and closed on exit; a remote one
    is only connected to (its workers stay up). Workers whose result-moving versions differ from
    this process's are named in a warning: each row records its worker's."""
    distributed = _import_distributed()
    if tls.given and not spec.tls:
        raise InvalidArgumentError(
            f"TLS certificates were given but --cluster is {spec.address or 'local'}; give a tls:// address"
        )
    with contextlib.ExitStack() as stack:
        if spec.n_local is not None:
            import dask

            # A nanny writes its workers' variables (BLAS threads, PYTHONHASHSEED) into this
            # process's environment before it spawns them; put it back, so that nothing this
            # process starts later inherits them.
            environ_before = dict(os.environ)
            stack.callback(_restore_environ, environ_before)
            with dask.config.set(dict(local_config)):  # each nanny keeps a copy, for restarts
                cluster = distributed.LocalCluster(
                    n_workers=spec.n_local,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",  # loopback only: nothing off this machine can submit code
                    dashboard_address=None,
                    # The scheduler still serves its read-only HTTP routes (health, metrics):
                    # on loopback and a free port, so two local clusters do not collide on 8787.
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                    env=SINGLE_THREADED_ENV,
                    silence_logs=logging.ERROR,
                )
            stack.enter_context(cluster)
            _restore_environ(environ_before)
            client = stack.enter_context(distributed.Client(cluster))
        else:
            if spec.tls and not tls.given and not _tls_configured():
                raise InvalidArgumentError(
                    f"--cluster {spec.address} needs certificates: give --tls-ca-file and --tls-cert "
                    "(and --tls-key), or set Dask's distributed.comm.tls configuration"
                )
            security = tls.security() if tls.given else None
            try:
                client = stack.enter_context(
                    distributed.Client(spec.address, security=security, timeout=CONNECT_TIMEOUT_S)
                )
            except (OSError, TimeoutError) as err:
                raise ClusterError(
                    f"cannot reach the Dask scheduler at {spec.address} within {CONNECT_TIMEOUT_S:g} s "
                    f"({' '.join(str(err).split())[:200]}); is `dask scheduler` running there, and "
                    "for tls:// are the certificates right?"
                ) from None
        _check_workers(client)
        yield DaskExecutor(client)


def _restore_environ(before: dict[str, str]) -> None:
    """Set this process's environment back to ``before``."""
    for key in set(os.environ) - set(before):
        del os.environ[key]
    for key, value in before.items():
        if os.environ.get(key) != value:
            os.environ[key] = value


def _tls_configured() -> bool:
    """Whether Dask's configuration holds a CA and a client certificate for TLS."""
    import dask

    ca = dask.config.get("distributed.comm.tls.ca-file", default=None)
    return ca is not None and dask.config.get("distributed.comm.tls.client.cert", default=None) is not None


def _check_workers(client: Any) -> None:
    mine = worker_versions()
    try:
        theirs = client.run(worker_versions)
    except ImportError as err:  # a worker without mjassist cannot unpickle the function
        raise ClusterError(_NOT_ON_WORKER.format(err=err)) from None
    if not theirs:
        log.warning("the Dask cluster has no workers yet: tasks wait until one connects")
    for address, found in sorted(theirs.items()):
        if found != mine:
            log.warning("worker %s has %s (here: %s): its rows record it", address, found, mine)
    # Dask's nanny starts remote workers with single-threaded BLAS; make sure of it.
    client.run(single_threaded_blas)
    slowed = sum(s != _LEAN_SETTINGS for s in client.run(worker_settings).values())
    if slowed:
        log.info(
            "%d of %d workers run with Dask's MALLOC_TRIM_THRESHOLD_ or its profiler, which slow "
            "these trials by about a sixth: docs/cluster.md, 'Worker settings', says how to turn them off",
            slowed,
            len(theirs),
        )


def worker_settings() -> dict[str, Any]:
    """The two Dask worker settings that slow these trials (``LOCAL_WORKER_CONFIG``), as this
    process has them: ``{"MALLOC_TRIM_THRESHOLD_": "65536" | None, "profile": bool}``."""
    import dask

    return {
        "MALLOC_TRIM_THRESHOLD_": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
        "profile": bool(dask.config.get("distributed.worker.profile.enabled", default=True)),
    }


def for_rendering(executor: Executor) -> Executor:
    """``executor``, or for a forking local pool the same pool started by spawning: for work that
    renders with OpenGL in its workers (``PoolExecutor``)."""
    if isinstance(executor, PoolExecutor) and executor.start_method == "fork":
        return PoolExecutor(executor.n_workers, executor.name, "spawn")
    return executor


@contextlib.contextmanager
def open_executor(
    workers: int = 1, cluster: str | ClusterSpec | None = None, tls: TlsFiles = TlsFiles()
) -> Iterator[Executor]:
    """The executor of ``--workers N`` (local) or ``--cluster SPEC`` (Dask), closed on exit."""
    if cluster is None:
        if tls.given:
            raise InvalidArgumentError("TLS certificates need --cluster tls://HOST:PORT")
        yield executor_for(workers)
        return
    spec = cluster if isinstance(cluster, ClusterSpec) else ClusterSpec.parse(cluster)
    with dask_executor(spec, tls) as executor:
        yield executor
