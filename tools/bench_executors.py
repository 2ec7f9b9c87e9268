"""Benchmark the executors on one evaluation: serial, a local pool of 2 processes, a Dask
LocalCluster of 2 workers as ``--cluster local:2`` starts it and one with Dask's own worker
defaults (``executors.LOCAL_WORKER_CONFIG`` not applied), in one run; throughput (trials/s) and
its ratio to serial, the cluster's start-up and teardown, and the SHA-256 of each executor's
trials.csv (equal: same rows).

The evaluation's scene jobs are run in chunks of ``--chunk`` scenes, every chunk by every
executor, the order rotating from chunk to chunk: on a shared (virtual) machine whose speed drifts
over an hour, each executor meets the same drift. Each executor appends its chunks to its own
trials.csv exactly as ``run_evaluation`` does. Runs the default evaluation's conditions (every
mode, the three operator models) on the first ``--scenes`` scenes of ``--split`` (default 20
development scenes; the whole default evaluation is ``--split test --scenes 200``, about an hour
on 2 cores). Prints JSON.

    python tools/bench_executors.py [--scenes 20] [--split dev] [--chunk 10]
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
from typing import Any

from mjassist.experiment import results_file
from mjassist.experiment.evaluation import COLUMNS, EvaluationConfig, _scene_job
from mjassist.experiment.executors import ClusterSpec, PoolExecutor, SerialExecutor, dask_executor
from mjassist.provenance import versions


def _chunk(executor: object, jobs: list, path: Path) -> float:
    t0 = time.perf_counter()
    results_file.append_rows(
        path, COLUMNS, _scene_job, jobs, executor, finished=0, total=1, show_progress=False
    )
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--split", choices=("dev", "test"), default="dev")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--chunk", type=int, default=10, help="scenes per chunk (default 10)")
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
    jobs = [
        (config, k, tuple((o, c) for o in config.operators for c in config.conditions))
        for k in range(args.scenes)
    ]
    chunks = [jobs[i : i + args.chunk] for i in range(0, len(jobs), args.chunk)]
    w = args.workers
    names = ["serial", f"pool_x{w}", f"dask_x{w}", f"dask_x{w}_dask_defaults"]
    wall = dict.fromkeys(names, 0.0)
    local = ClusterSpec(n_local=w)
    try:
        t0 = time.perf_counter()
        with dask_executor(local) as dask:
            startup = time.perf_counter() - t0
            with dask_executor(local, local_config={}) as dask_defaults:
                executors = dict(
                    zip(names, (SerialExecutor(), PoolExecutor(w), dask, dask_defaults), strict=True)
                )
                for c, chunk in enumerate(chunks):
                    k = c % len(names)
                    for name in names[k:] + names[:k]:  # rotate who goes first
                        wall[name] += _chunk(executors[name], chunk, root / f"{name}.csv")
            t1 = time.perf_counter()
        teardown = time.perf_counter() - t1
        runs: dict[str, dict[str, Any]] = {}
        for name in names:
            rows = (root / f"{name}.csv").read_bytes()
            n = rows.count(b"\n") - 1
            runs[name] = {
                "wall_s": wall[name],
                "trials": n,
                "trials_per_s": n / wall[name],
                "sha256": hashlib.sha256(rows).hexdigest(),
            }
        runs[names[2]] |= {"cluster_startup_s": startup, "cluster_teardown_s": teardown}
        import distributed

        result["versions"] |= {"distributed": distributed.__version__}  # type: ignore[operator]
        result["chunks"] = len(chunks)
    finally:
        shutil.rmtree(root)
    serial = runs[names[0]]["trials_per_s"]
    for r in runs.values():
        r["throughput_vs_serial"] = r["trials_per_s"] / serial
    on_dask = runs[names[2]]
    spent = on_dask["wall_s"] + on_dask["cluster_startup_s"] + on_dask["cluster_teardown_s"]
    on_dask["throughput_vs_serial_with_startup"] = on_dask["trials"] / spent / serial
    result["runs"] = runs
    result["identical_rows"] = len({r["sha256"] for r in runs.values()}) == 1
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
