"""Benchmark one spatial assistance step beside mj_step of a 10-object spatial scene.

A synthetic bank of --candidates straight SE(3) reaches of --waypoints waypoints each (random
grasp positions over the table, random tilted orientations slerped from the start's); a user
moving along one of them. Prints one JSON object: medians in microseconds per mode and their
ratio to mj_step of ``SpatialScene.generate(0, 10)`` (development seed 0), with the clearance
guard on that scene's sensed points (``step_us``) and without it; mj_step is measured again just
before each mode's steps and each ratio is to that measurement. Runs on one core.

    python tools/bench_spatial_assist.py --candidates 100 --waypoints 200
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mjassist.assistance.spatial_assist import SpatialAssistant  # noqa: E402
from mjassist.assistance.spatial_clearance import ClearanceGuard, HandBoxes  # noqa: E402
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank  # noqa: E402
from mjassist.assistance.trajectory import CONTROL_DT_S  # noqa: E402
from mjassist.geometry import se3  # noqa: E402
from mjassist.grasping.grasps import Method  # noqa: E402
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate  # noqa: E402
from mjassist.names import Mode  # noqa: E402
from mjassist.perception.sense import sense_spatial  # noqa: E402
from mjassist.provenance import versions  # noqa: E402
from mjassist.scene.spatial_scene import SpatialScene  # noqa: E402


def synthetic_spatial_bank(m: int, t: int, rng: np.random.Generator) -> SpatialTrajectoryBank:
    """m straight lines from a home pose to random grasps, t waypoints each, orientation slerped."""
    start = np.array([0.0, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0])
    goals_p = np.column_stack(
        [rng.uniform(-0.25, 0.25, m), rng.uniform(-0.2, 0.2, m), rng.uniform(0.02, 0.1, m)]
    )
    goals_q = se3.quat_exp(rng.normal(scale=0.4, size=(m, 3)))
    s = np.linspace(0.0, 1.0, t)
    poses = np.zeros((m, t, 7))
    poses[..., :3] = start[:3] + s[None, :, None] * (goals_p - start[:3])[:, None, :]
    for k in range(m):
        poses[k, :, 3:] = se3.slerp(start[3:], goals_q[k], s)
    velocities = np.zeros((m, t, 3))
    velocities[:, :-1] = np.diff(poses[..., :3], axis=1) / CONTROL_DT_S
    grasps = tuple(
        SpatialGraspCandidate(np.concatenate([p, q]), 0.04, np.stack([p, p]), 0.0, Method.KDE, k)
        for k, (p, q) in enumerate(zip(goals_p, goals_q, strict=True))
    )
    return SpatialTrajectoryBank(
        poses, velocities, np.full((m, t), 0.06), np.full(m, t), CONTROL_DT_S, np.arange(m), grasps
    )


def median_us(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=100)
    parser.add_argument("--waypoints", type=int, default=200)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    bank = synthetic_spatial_bank(args.candidates, args.waypoints, np.random.default_rng(0))
    scene = SpatialScene.generate(0, 10)
    # The clearance guard on the scene's own sensed points, as a trial's assistant has it: the
    # synthetic reaches run through the clutter, so the guard's fall-backs are exercised too.
    features = sense_spatial(scene)
    guard = ClearanceGuard(features.points, HandBoxes(scene.model, scene.floating))
    data = scene.new_data()

    # This virtual machine's speed drifts within a minute: the reference is measured again just
    # before every mode's steps, and each ratio is to that measurement.
    def reference_us() -> float:
        return median_us(lambda: mujoco.mj_step(scene.model, data), 1000)

    with_guard, means, refs = _steps(bank, guard, args, reference_us)
    without, _, refs_without = _steps(bank, None, args, reference_us)
    every_ref = [*refs.values(), *refs_without.values()]
    result: dict[str, object] = {
        "world": "spatial",
        "candidates": args.candidates,
        "waypoints": args.waypoints,
        "scene": "SpatialScene.generate(0, 10), development seed",
        "sensed_points": len(features.points),
        "mj_step_us": float(np.median(every_ref)),
        "mj_step_us_range": [min(every_ref), max(every_ref)],
        "step_us": with_guard,
        # the guard's tree query and box tests run only near the clutter: a heavier tail
        "step_us_mean": means,
        "step_us_without_clearance": without,
        "step_in_mj_steps": {k: v / refs[k] for k, v in with_guard.items()},
        "step_in_mj_steps_without_clearance": {k: v / refs_without[k] for k, v in without.items()},
        "versions": versions(),
    }
    print(json.dumps(result, indent=2))


def _steps(
    bank: SpatialTrajectoryBank,
    guard: ClearanceGuard | None,
    args: argparse.Namespace,
    reference_us: Callable[[], float],
) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
    """Median and mean step time (us) per mode, a user moving along trajectory 0 and back to its
    start, and the mj_step (us) measured just before each mode's steps."""
    steps: dict[str, float] = {}
    means: dict[str, float] = {}
    refs: dict[str, float] = {}
    for mode in Mode:
        assistant = SpatialAssistant(bank, mode, clearance=guard)
        k = 0
        pose = bank.poses[k, 0].copy()
        assistant.reset(pose, 0.06)
        refs[mode.value] = reference_us()
        times = []
        for i in range(args.steps):
            user = bank.velocities[k, min(i % (args.waypoints - 1), args.waypoints - 2)]
            t0 = time.perf_counter()
            command, _ = assistant.step(pose, user)
            times.append(time.perf_counter() - t0)
            pose = np.concatenate([pose[:3] + command.velocity * bank.dt_s, command.quaternion])
            if i % (args.waypoints - 1) == args.waypoints - 2:
                pose = bank.poses[k, 0].copy()
                assistant.reset(pose, 0.06)
        steps[mode.value] = 1e6 * float(np.median(times))
        means[mode.value] = 1e6 * float(np.mean(times))
    return steps, means, refs


if __name__ == "__main__":
    main()
