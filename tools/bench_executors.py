"""Benchmark the executors on one evaluation: serial, a local pool of 2 processes and a Dask
LocalCluster of 2 workers, in one run; throughput (trials/s) and its ratio to serial, the
cluster's start-up and teardown, and the SHA-256 of each run's trials.csv (equal: same rows).

Runs the default evaluation's conditions (every mode, the three operator models) on the first
``--scenes`` scenes of ``--split`` (default: 20 development scenes; the default evaluation is 200
held-out scenes: ``--split test --scenes 200``, about 45 min for the three runs). Prints JSON.

    python tools/bench_executors.py [--scenes 20] [--split dev]
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import argparse
import hashlib
import json
import platform
import shutil
import tempfile
import time
from pathlib import Path

from mjassist.experiment.evaluation import EvaluationConfig, run_evaluation
from mjassist.experiment.executors import ClusterSpec, PoolExecutor, SerialExecutor, dask_executor
from mjassist.provenance import versions


def _run(config: EvaluationConfig, executor: object, root: Path, name: str) -> dict[str, object]:
    out = root / name
    t0 = time.perf_counter()
    run_evaluation(config, out, executor=executor, progress=False)  # type: ignore[arg-type]
    wall = time.perf_counter() - t0
    rows = (out / "trials.csv").read_bytes()
    n = rows.count(b"\n") - 1
    return {"wall_s": wall, "trials": n, "trials_per_s": n / wall, "sha256": hashlib.sha256(rows).hexdigest()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--split", choices=("dev", "test"), default="dev")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    config = EvaluationConfig(scenes=args.scenes, split=args.split)
    root = Path(tempfile.mkdtemp())
    result: dict[str, object] = {
        "scenes": args.scenes,
        "split": args.split,
        "trials": args.scenes * len(config.operators) * len(config.conditions),
        "cpu_count": os.cpu_count(),
        "machine": platform.processor() or platform.machine(),
        "versions": versions(),
    }
    try:
        runs = {"serial": _run(config, SerialExecutor(), root, "serial")}
        runs[f"pool_x{args.workers}"] = _run(config, PoolExecutor(args.workers), root, "pool")
        t0 = time.perf_counter()
        with dask_executor(ClusterSpec(n_local=args.workers)) as executor:
            startup = time.perf_counter() - t0
            runs[f"dask_x{args.workers}"] = _run(config, executor, root, "dask")
            t1 = time.perf_counter()
        teardown = time.perf_counter() - t1
        runs[f"dask_x{args.workers}"] |= {"cluster_startup_s": startup, "cluster_teardown_s": teardown}
        import distributed

        result["versions"] |= {"distributed": distributed.__version__}  # type: ignore[operator]
    finally:
        shutil.rmtree(root)
    serial = runs["serial"]["trials_per_s"]
    for r in runs.values():
        r["throughput_vs_serial"] = r["trials_per_s"] / serial  # type: ignore[operator]
    dask = runs[f"dask_x{args.workers}"]
    dask["throughput_vs_serial_with_startup"] = (
        dask["trials"] / (dask["wall_s"] + dask["cluster_startup_s"] + dask["cluster_teardown_s"]) / serial  # type: ignore[operator]
    )
    result["runs"] = runs
    result["identical_rows"] = len({r["sha256"] for r in runs.values()}) == 1
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
