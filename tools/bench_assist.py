"""Benchmark one assistance step and the bank's gains beside mj_step of a 10-object scene.

A synthetic bank of --candidates straight reaches of --waypoints waypoints each; a user moving
along one of them. Prints one JSON object: medians in microseconds per mode and their ratio to
mj_step. Runs on one core.

    python tools/bench_assist.py --candidates 100 --waypoints 200
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import mjassist as mja  # noqa: E402
from mjassist.assistance.assist import Assistant, Mode  # noqa: E402
from mjassist.assistance.lqr import PAPER_SCHEDULE, solve_gains  # noqa: E402
from mjassist.assistance.trajectory import CONTROL_DT_S, TrajectoryBank  # noqa: E402
from mjassist.grasping.grasps import GraspCandidate, Method  # noqa: E402
from mjassist.scene.physics import full_dynamics  # noqa: E402


def synthetic_bank(m: int, t: int, rng: np.random.Generator) -> TrajectoryBank:
    """m straight lines from the home pose to random grasps, t waypoints each."""
    start = np.array([0.0, 0.3, 0.0])
    goals = np.column_stack([rng.uniform(-0.3, 0.3, m), rng.uniform(0.02, 0.15, m), rng.uniform(-1, 1, m)])
    s = np.linspace(0.0, 1.0, t)[None, :, None]
    states = start + s * (goals - start)[:, None, :]
    velocities = np.zeros((m, t, 2))
    velocities[:, :-1] = np.diff(states[..., :2], axis=1) / CONTROL_DT_S
    grasps = tuple(GraspCandidate(g, 0.05, np.zeros((2, 2)), 0.0, Method.KDE) for g in goals)
    return TrajectoryBank(
        states=states,
        velocities=velocities,
        apertures=np.full((m, t), 0.06),
        lengths=np.full(m, t),
        dt_s=CONTROL_DT_S,
        candidate_index=np.arange(m),
        grasps=grasps,
    )


def median_us(fn, repeats: int) -> float:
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
    rng = np.random.default_rng(0)
    bank = synthetic_bank(args.candidates, args.waypoints, rng)
    scene = mja.Scene.generate(0, 10)
    data = scene.new_data()
    with full_dynamics(scene.model):  # the reference: every body awake
        step_us = median_us(lambda: mujoco.mj_step(scene.model, data), 2000)
    asleep = scene.new_data()
    asleep_us = median_us(lambda: mujoco.mj_step(scene.model, asleep), 2000)
    gains_us = median_us(lambda: solve_gains(PAPER_SCHEDULE, CONTROL_DT_S, args.waypoints), 50)
    result: dict[str, object] = {
        "candidates": args.candidates,
        "waypoints": args.waypoints,
        "mj_step_us": step_us,
        "mj_step_asleep_us": asleep_us,
        "gains_us": gains_us,
        "gains_in_mj_steps": gains_us / step_us,
    }
    steps: dict[str, float] = {}
    for mode in Mode:
        assistant = Assistant(bank, mode)
        k = 0
        pose = bank.states[k, 0].copy()
        assistant.reset(pose, 0.1)
        times = []
        for i in range(args.steps):
            user = bank.velocities[k, min(i % (args.waypoints - 1), args.waypoints - 2)]
            t0 = time.perf_counter()
            command, _ = assistant.step(pose, user)
            times.append(time.perf_counter() - t0)
            pose = np.array([*(pose[:2] + command.velocity * bank.dt_s), command.theta_rad])
            if i % (args.waypoints - 1) == args.waypoints - 2:
                pose = bank.states[k, 0].copy()
                assistant.reset(pose, 0.1)
        steps[mode.value] = 1e6 * float(np.median(times))
    result["step_us"] = steps
    result["step_in_mj_steps"] = {k: v / step_us for k, v in steps.items()}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
