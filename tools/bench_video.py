"""Benchmark trial videos: frames/s rendered serially and by worker processes, in both worlds.

For each world it runs the trial ``mjassist trial`` runs by default (development seed 0, 8
objects, the participant model drawn with participant seed 0, bayes) and writes its MP4 at
640x480 (``write_trial_video``) with ``workers=1`` (this process renders every frame: the
reference, measured in the same run) and with one process per core, ``--repeats`` times in
turn; then the same for a long trial, the log's steps ``--long`` times over (a long teleop
trial's length; the hand jumps back at each repeat). Prints one JSON object: per case the
frames, the median seconds and frames/s of each (start-up, rendering and encoding, as a caller
waits for them), their ratio and the workers the default (``auto_workers``) picks; the machine
(cores, CPU, OpenGL renderer, load averages before and after: other work on the machine slows
both) and the versions.

    MUJOCO_GL=egl python tools/bench_video.py --repeats 3
    MUJOCO_GL=egl python tools/bench_video.py --shadows   # the spatial world's real shadows too
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; before mujoco is first imported

import argparse
import dataclasses
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from mjassist.experiment.operators import ParticipantParams
from mjassist.experiment.study import make_operator
from mjassist.experiment.trial_log import TrialLog
from mjassist.experiment.trial_worlds import trial_world
from mjassist.provenance import versions
from mjassist.viz.frame_workers import auto_workers, available_cores
from mjassist.viz.trial_media import write_trial_video


def trial(world: str, seed: int, objects: int) -> TrialLog:
    """The CLI's default trial of ``world`` on development seed ``seed``."""
    stages = trial_world(world)
    setup = stages.prepare(seed, objects)
    params = ParticipantParams.draw(np.random.default_rng([0, 0]))
    operator = make_operator("participant", setup, "bayes", params, np.random.default_rng(0), world)
    return stages.run(setup, "bayes", operator)  # type: ignore[no-any-return]


def tiled(log: TrialLog, times: int) -> TrialLog:
    """``log`` with its steps ``times`` over, time running on."""
    n = len(log)
    per_step: dict[str, Any] = {
        f.name: np.concatenate([getattr(log, f.name)] * times)
        for f in dataclasses.fields(log)
        if isinstance(getattr(log, f.name), np.ndarray) and len(getattr(log, f.name)) == n
    }
    per_step["time_s"] = np.arange(n * times) * log.dt_s
    return dataclasses.replace(log, **per_step)


def seconds(log: TrialLog, out: Path, **options: Any) -> float:
    start = time.perf_counter()
    write_trial_video(log, out / "trial.mp4", **options)
    return time.perf_counter() - start


def gl_renderer() -> str | None:
    """The OpenGL renderer string of an offscreen context (Mesa's llvmpipe on a CPU)."""
    try:
        import mujoco
        from OpenGL import GL

        renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16)
        name = GL.glGetString(GL.GL_RENDERER).decode()
        renderer.close()
        return str(name)
    except Exception:  # informational only
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2, help="renders of each kind (default 2)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--seed", type=int, default=0, help="development scene seed (default 0)")
    parser.add_argument("--objects", type=int, default=8)
    parser.add_argument("--long", type=int, default=4, help="the long trial: steps times over (default 4)")
    parser.add_argument("--shadows", action="store_true", help="also the spatial world with shadows=True")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    logs = {world: trial(world, args.seed, args.objects) for world in ("planar", "spatial")}
    cases: list[tuple[str, TrialLog, dict[str, Any]]] = []
    for world, log in logs.items():
        cases += [(world, log, {}), (f"{world}_long", tiled(log, args.long), {})]
    if args.shadows:
        cases.append(("spatial_shadows", logs["spatial"], {"shadows": True}))
    parallel_workers = max(2, available_cores())
    report: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, log, extra in cases:
            size = {"width": args.width, "height": args.height, **extra}
            times: dict[int, list[float]] = {1: [], parallel_workers: []}
            for _ in range(args.repeats):
                for w in times:
                    times[w].append(seconds(log, Path(tmp), workers=w, **size))
            serial, parallel = statistics.median(times[1]), statistics.median(times[parallel_workers])
            report[name] = {
                "frames": len(log),
                "serial_s": round(serial, 3),
                "serial_fps": round(len(log) / serial, 2),
                "workers": parallel_workers,
                "parallel_s": round(parallel, 3),
                "parallel_fps": round(len(log) / parallel, 2),
                "parallel_to_serial": round(serial / parallel, 3),
                "default_workers": auto_workers(len(log), args.width, args.height),
                "runs_s": {str(w): [round(t, 3) for t in ts] for w, ts in times.items()},
            }
    result = {
        "benchmark": "trial video (write_trial_video, MP4 H.264)",
        "size": [args.width, args.height],
        "scene": {"split": "dev", "seed": args.seed, "objects": args.objects, "mode": "bayes"},
        "repeats": args.repeats,
        "worlds": report,
        "machine": {
            "cores": available_cores(),
            "cpu": platform.processor() or platform.machine(),
            "gl_renderer": gl_renderer(),
            "load_before": [round(x, 2) for x in load_before],
            "load_after": [round(x, 2) for x in os.getloadavg()],
        },
        "versions": versions(),
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
