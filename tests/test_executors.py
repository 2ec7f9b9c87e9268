"""Executors on a real Dask LocalCluster (2 worker processes on the loopback address): the rows of
serial, local-pool and Dask runs are byte-identical; a worker killed mid-run loses no row and
duplicates none; an interrupted client resumes; and the refusals say what to do. Development
scenes only (the spawned Dask workers do not inherit conftest's held-out guard, so the configs
here name the dev split)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import pytest

from mjassist.errors import ClusterError, InvalidArgumentError
from mjassist.experiment.evaluation import EvaluationConfig, read_rows, run_evaluation
from mjassist.experiment.executors import (
    ClusterSpec,
    DaskExecutor,
    PoolExecutor,
    SerialExecutor,
    TlsFiles,
    dask_executor,
    open_executor,
    worker_settings,
    worker_versions,
)
from mjassist.experiment.study import StudyConfig, run_study

distributed = pytest.importorskip("distributed")  # the test extra installs it: CI runs these

# Four scenes of one operator in two modes: four jobs, so both workers stay busy.
EVAL = EvaluationConfig(scenes=4, split="dev", modes=("manual", "greedy"), operators=("participant",))
STUDY = StudyConfig(participants=2, trials=2, modes=("manual", "bayes"), n_objects=5)


@pytest.fixture(scope="module")
def dask() -> Iterator[DaskExecutor]:
    with dask_executor(ClusterSpec(n_local=2)) as executor:
        yield executor


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory) -> bytes:
    out = tmp_path_factory.mktemp("serial")
    run_evaluation(EVAL, out, executor=SerialExecutor(), progress=False)
    return (out / "trials.csv").read_bytes()


def test_serial_pool_and_dask_write_the_same_bytes(dask, serial_rows, tmp_path) -> None:
    run_evaluation(EVAL, tmp_path / "pool", executor=PoolExecutor(2), progress=False)
    run_evaluation(EVAL, tmp_path / "dask", executor=dask, progress=False)
    assert (tmp_path / "pool" / "trials.csv").read_bytes() == serial_rows
    assert (tmp_path / "dask" / "trials.csv").read_bytes() == serial_rows
    rows = read_rows(tmp_path / "dask" / "trials.csv", EVAL)
    assert [(r["scene"], r["mode"]) for r in rows] == [(str(k), m) for k in range(4) for m in EVAL.modes]
    assert {r["versions"] for r in rows} == {worker_versions()}
    assert "mujoco=" in worker_versions() and "numpy=" in worker_versions()


def test_a_study_on_dask_is_the_serial_study(dask, tmp_path) -> None:
    run_study(STUDY, tmp_path / "serial", progress=False)
    summary = run_study(STUDY, tmp_path / "dask", executor=dask, progress=False)
    assert (tmp_path / "dask" / "trials.csv").read_bytes() == (
        tmp_path / "serial" / "trials.csv"
    ).read_bytes()
    assert summary["row_versions"] == [worker_versions()]


def test_the_local_cluster_listens_on_loopback_only(dask) -> None:
    assert dask.client.scheduler.address.startswith("tcp://127.0.0.1:")
    threads = dask.client.nthreads()
    assert dask.n_workers == len(threads) == 2 and all(a.startswith("tcp://127.0.0.1:") for a in threads)
    assert set(threads.values()) == {1}
    # Workers run with single-threaded BLAS (Nanny environment, then threadpoolctl).
    env = dask.client.run(lambda: os.environ.get("OPENBLAS_NUM_THREADS"))
    assert set(env.values()) == {"1"}
    # Every socket the cluster listens on (scheduler and nannies here, the workers' processes)
    # is on the loopback address: nothing off this machine can reach it.
    psutil = pytest.importorskip("psutil")
    pids = {os.getpid(), *dask.client.run(os.getpid).values()}
    listening = [c.laddr.ip for c in psutil.net_connections("tcp") if c.pid in pids and c.status == "LISTEN"]
    assert len(listening) >= 3 and all(ip.startswith("127.") for ip in listening), listening


class _Wrapped:
    """A DaskExecutor with a hook after the first result: the tests' way to act mid-run."""

    name = "dask"

    def __init__(self, inner: DaskExecutor, after_first: Callable[[DaskExecutor], None], stop_at: int = -1):
        self.inner, self.after_first, self.stop_at = inner, after_first, stop_at

    @property
    def n_workers(self) -> int:
        return self.inner.n_workers

    def map(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[Any]:
        for i, result in enumerate(self.inner.map(fn, jobs)):
            if i == self.stop_at:
                raise KeyboardInterrupt  # Ctrl-C in the client
            yield result
            if i == 0:
                self.after_first(self.inner)


def test_a_worker_killed_mid_run_loses_no_row_and_duplicates_none(dask, serial_rows, tmp_path) -> None:
    killed: list[tuple[str, tuple]] = []

    def kill_a_busy_worker(ex: DaskExecutor) -> None:
        busy = {a: keys for a, keys in ex.client.processing().items() if keys}
        victim = sorted(busy)[0]
        pid = ex.client.run(os.getpid, workers=[victim])[victim]
        os.kill(pid, signal.SIGKILL)  # the process dies with its task: Dask must run it again
        killed.append((victim, tuple(busy[victim])))

    run_evaluation(EVAL, tmp_path / "killed", executor=_Wrapped(dask, kill_a_busy_worker), progress=False)
    assert killed and killed[0][1], "no worker was busy when one was killed"
    assert (tmp_path / "killed" / "trials.csv").read_bytes() == serial_rows
    dask.client.wait_for_workers(2, timeout=60)  # the nanny restarted it, for the next tests


def test_an_interrupted_client_resumes_on_dask(dask, serial_rows, tmp_path) -> None:
    out = tmp_path / "interrupted"
    with pytest.raises(KeyboardInterrupt):
        run_evaluation(EVAL, out, executor=_Wrapped(dask, lambda _: None, stop_at=2), progress=False)
    kept = read_rows(out / "trials.csv", EVAL)
    assert len(kept) == 2 * len(EVAL.modes)  # the two scenes finished before the interrupt
    assert serial_rows.startswith((out / "trials.csv").read_bytes())
    run_evaluation(EVAL, out, executor=dask, resume=True, progress=False)
    assert (out / "trials.csv").read_bytes() == serial_rows


def test_the_cluster_spec_and_its_refusals(tmp_path) -> None:
    assert ClusterSpec.parse("local:2") == ClusterSpec(n_local=2)
    assert ClusterSpec.parse("tcp://10.1.2.3:8786").address == "tcp://10.1.2.3:8786"
    assert ClusterSpec.parse("sched.lab:8786").address == "tcp://sched.lab:8786"
    assert ClusterSpec.parse("tls://sched:8786").tls
    for bad in ("local:0", "local:x", "http://h:1", "tcp://h", "tcp://:80", "h:0", ""):
        with pytest.raises(InvalidArgumentError, match="cluster"):
            ClusterSpec.parse(bad)
    tls = TlsFiles(ca_file=tmp_path / "ca.pem")
    with (
        pytest.raises(InvalidArgumentError, match="tls://"),
        open_executor(cluster="tcp://127.0.0.1:1", tls=tls),
    ):
        pass
    with pytest.raises(InvalidArgumentError, match="need --cluster"), open_executor(tls=tls):
        pass
    with pytest.raises(InvalidArgumentError, match="is not a file"):
        TlsFiles(ca_file=tmp_path / "missing.pem", cert=tmp_path / "c.pem").security()


def test_without_dask_the_cluster_says_how_to_install_it(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    with (
        pytest.raises(ClusterError, match=r"pip install 'mjassist\[cluster\]'"),
        open_executor(cluster="local:2"),
    ):
        pass


def test_an_unreachable_scheduler_is_one_error(monkeypatch) -> None:
    monkeypatch.setattr("mjassist.experiment.executors.CONNECT_TIMEOUT_S", 1.0)
    unreachable = open_executor(cluster="tcp://127.0.0.1:1")
    with (
        pytest.raises(ClusterError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:1 "),
        unreachable,
    ):
        pass


def _certificates(folder: Path) -> dict[str, Path]:
    """A CA and a certificate it signed for 127.0.0.1 (used by scheduler, workers and client)."""
    ca_key, ca, key, csr, cert = (
        folder / n for n in ("ca.key", "ca.pem", "node.key", "node.csr", "node.pem")
    )
    run = lambda *a: subprocess.run(["openssl", *a], check=True, capture_output=True)  # noqa: E731
    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=mjassist-test-ca",
        "-keyout", str(ca_key), "-out", str(ca))  # fmt: skip
    run(
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-subj",
        "/CN=127.0.0.1",
        "-keyout",
        str(key),
        "-out",
        str(csr),
    )
    ext = folder / "ext.cnf"
    ext.write_text("subjectAltName=IP:127.0.0.1\n")
    run("x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key), "-CAcreateserial",
        "-days", "2", "-extfile", str(ext), "-out", str(cert))  # fmt: skip
    return {"ca": ca, "cert": cert, "key": key}


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command (.ci/run installs it)")
def test_a_tls_scheduler_takes_only_clients_with_certificates(tmp_path, monkeypatch) -> None:
    from distributed import LocalCluster
    from distributed.security import Security

    files = _certificates(tmp_path)
    security = Security(
        tls_ca_file=str(files["ca"]),
        tls_scheduler_cert=str(files["cert"]),
        tls_scheduler_key=str(files["key"]),
        tls_worker_cert=str(files["cert"]),
        tls_worker_key=str(files["key"]),
        tls_client_cert=str(files["cert"]),
        tls_client_key=str(files["key"]),
        require_encryption=True,
    )
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, protocol="tls://", host="127.0.0.1",
        dashboard_address=None, security=security,
    ) as cluster:  # fmt: skip
        address = cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:")
        tls = TlsFiles(ca_file=files["ca"], cert=files["cert"], key=files["key"])
        with open_executor(cluster=address, tls=tls) as executor:
            assert list(executor.map(abs, [-3, 2, -1])) == [3, 2, 1]
        monkeypatch.setattr("mjassist.experiment.executors.CONNECT_TIMEOUT_S", 2.0)
        plain = address.replace("tls://", "tcp://")
        with (
            pytest.raises(ClusterError, match="cannot reach"),
            open_executor(cluster=plain),
        ):  # no certificates
            pass


LEAN = {"MALLOC_TRIM_THRESHOLD_": None, "profile": False}  # the local cluster's worker settings


class _StubClient:
    """What ``_check_workers`` asks of a client: ``run(fn)`` on every worker."""

    def __init__(self, found: dict[str, str], settings: dict[str, dict] | None = None) -> None:
        self.found = found
        self.settings = settings or dict.fromkeys(found, LEAN)
        self.ran: list[str] = []

    def run(self, fn: Callable[[], Any]) -> dict[str, Any]:
        self.ran.append(fn.__name__)
        if fn is worker_versions:
            return dict(self.found)
        if fn is worker_settings:
            return dict(self.settings)
        return {a: None for a in self.found}


def test_workers_with_other_versions_are_named(caplog) -> None:
    from mjassist.experiment.executors import _check_workers
    from mjassist.provenance import row_versions

    mine = worker_versions()
    other = mine.replace("numpy=", "numpy=0.0.")
    client = _StubClient({"tcp://10.0.0.2:1": mine, "tcp://10.0.0.3:1": other})
    with caplog.at_level("WARNING"):
        _check_workers(client)
    warned = [r.getMessage() for r in caplog.records]
    assert len(warned) == 1 and "tcp://10.0.0.3:1" in warned[0] and other in warned[0]
    assert client.ran == ["worker_versions", "single_threaded_blas", "worker_settings"]
    rows = [{"versions": mine}, {"versions": other}, {"versions": mine}]
    assert row_versions(rows) == sorted({mine, other})


def test_workers_with_dasks_slow_defaults_get_a_hint(caplog) -> None:
    from mjassist.experiment.executors import _check_workers

    mine = worker_versions()
    dask_default = {"MALLOC_TRIM_THRESHOLD_": "65536", "profile": True}
    client = _StubClient(
        {"tcp://10.0.0.2:1": mine, "tcp://10.0.0.3:1": mine},
        {"tcp://10.0.0.2:1": LEAN, "tcp://10.0.0.3:1": dask_default},
    )
    with caplog.at_level("INFO", logger="mjassist"):
        _check_workers(client)
    hints = [r.getMessage() for r in caplog.records]
    assert len(hints) == 1 and hints[0].startswith("1 of 2 workers") and "docs/cluster.md" in hints[0]
    caplog.clear()
    with caplog.at_level("INFO", logger="mjassist"):
        _check_workers(_StubClient({"tcp://10.0.0.2:1": mine}))
    assert not caplog.records


def test_local_workers_run_lean_and_this_environment_is_left_as_it_was() -> None:
    before = dict(os.environ)
    with dask_executor(ClusterSpec(n_local=1)) as executor:
        assert dict(os.environ) == before  # the nanny's variables were taken back out
        settings = list(executor.client.run(worker_settings).values())
        blas = list(executor.client.run(lambda: os.environ.get("OPENBLAS_NUM_THREADS")).values())
    assert dict(os.environ) == before
    assert settings == [LEAN]
    assert blas == ["1"]


def test_a_worker_without_mjassist_is_one_error() -> None:
    from mjassist.experiment.executors import _check_workers

    class Missing(_StubClient):
        def run(self, fn: Callable[[], Any]) -> dict[str, Any]:
            raise ModuleNotFoundError("No module named 'mjassist'")

    with pytest.raises(ClusterError, match=r"cannot import mjassist.*same constraints\.txt"):
        _check_workers(Missing({}))


def test_tls_without_certificates_is_refused_before_connecting() -> None:
    with (
        pytest.raises(InvalidArgumentError, match="needs certificates"),
        open_executor(cluster="tls://127.0.0.1:1"),
    ):
        pass
