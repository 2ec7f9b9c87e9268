"""Benchmark the Jaco arm: IK tracking, IK cost per tick, and whole trials, beside mj_step.

On the arm scene of development seed 0 (8 objects, ``SpatialScene.generate(0).with_robot("jaco")``):

- ``mj_step_us``: one physics step of the arm scene (the reference), and of the floating scene;
- tracking: from home, a commanded TCP twist of ``--speed`` m/s (default 0.1) along each of six
  directions for 2 s (the command law of ``JacoIndex.command`` at the 40 ms control rate, the
  servos in physics); the TCP's distance from the commanded path p0 + v t, max over the whole
  run and over the steady part (after the first 0.2 s), and the orientation drift;
- ``ik_tick_ms``: ``JacoIndex.command`` (IK and command law), median and p99 over those ticks,
  and its ratio to the control step's physics (20 mj_steps);
- trials: ``--trials`` trials (participant operator, manual and bayes, development seeds) with the
  arm and with the floating gripper on the same clutter, without video: simulated over wall time.

Prints one JSON object. Runs on one core.

    python tools/bench_arm.py
    python tools/bench_arm.py --solve-home   # the home posture (jaco_model.HOME_Q_RAD), by IK
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mjassist.experiment.spatial_setup import SpatialTrialSetup  # noqa: E402
from mjassist.experiment.spatial_trial import run_spatial_trial  # noqa: E402
from mjassist.experiment.trial_worlds import trial_world  # noqa: E402
from mjassist.hands.jaco import JacoIndex  # noqa: E402
from mjassist.provenance import versions  # noqa: E402
from mjassist.scene.spatial_scene import SpatialScene  # noqa: E402

DIRECTIONS = {
    "+x": (1, 0, 0),
    "-x": (-1, 0, 0),
    "+y": (0, 1, 0),
    "-y": (0, -1, 0),
    "down": (0, 0, -1),
    "diagonal": (1, -1, -1),
}
CONTROL_DT_S = 0.04


def step_us(scene: SpatialScene, n: int = 2000) -> float:
    data = scene.new_data()
    t0 = time.perf_counter()
    mujoco.mj_step(scene.model, data, nstep=n)
    return (time.perf_counter() - t0) / n * 1e6


def track(scene: SpatialScene, direction: np.ndarray, speed: float, duration_s: float) -> dict[str, float]:
    """One twist from home: the TCP's errors from the commanded path, and the ticks' costs."""
    grip = scene.gripper
    assert isinstance(grip, JacoIndex)
    model, data = scene.model, scene.new_data()
    n_sub = round(CONTROL_DT_S / model.opt.timestep)
    v = speed * direction / np.linalg.norm(direction)
    start = grip.tcp_pose(data)
    errors, angles, ticks, reached = [], [], [], True
    for k in range(round(duration_s / CONTROL_DT_S)):
        t0 = time.perf_counter()
        ok = grip.command(
            model, data, velocity_world_mps=v, quat_target=start[3:], aperture_m=0.095, dt_s=CONTROL_DT_S
        )
        ticks.append(time.perf_counter() - t0)
        reached &= ok
        mujoco.mj_step(model, data, nstep=n_sub)
        tcp = grip.tcp_pose(data)
        errors.append(float(np.linalg.norm(tcp[:3] - (start[:3] + v * (k + 1) * CONTROL_DT_S))))
        angles.append(2.0 * math.degrees(math.acos(min(1.0, abs(float(tcp[3:] @ start[3:]))))))
    steady = round(0.2 / CONTROL_DT_S)
    return {
        "max_error_mm": 1e3 * max(errors),
        "steady_max_error_mm": 1e3 * max(errors[steady:]),
        "final_error_mm": 1e3 * errors[-1],
        "max_orientation_drift_deg": max(angles),
        "all_reached": bool(reached),
        "ticks_ms": [1e3 * t for t in ticks],
    }


def trials(n: int) -> dict[str, object]:
    """Trials with the arm and with the floating gripper on the same development scenes."""
    world = trial_world("spatial")
    out: dict[str, object] = {}
    for robot in ("floating", "jaco"):
        sim_s = wall_s = setup_s = 0.0
        outcomes = []
        for seed in range(n):
            t0 = time.perf_counter()
            setup = SpatialTrialSetup.prepare(seed, robot=robot)
            setup_s += time.perf_counter() - t0
            for mode in ("manual", "bayes"):
                rngs = np.random.default_rng([seed, 1]), np.random.default_rng([seed, 2])
                op = world.operator("participant", *rngs, mode == "manual", setup=setup)
                t0 = time.perf_counter()
                log = run_spatial_trial(setup, mode, op)
                wall_s += time.perf_counter() - t0
                sim_s += float(log.time_s[-1]) + setup.plan.bank.dt_s
                outcomes.append(any(e.kind == "success" for e in log.events))
        out[robot] = {
            "trials": len(outcomes),
            "lenient_successes": int(sum(outcomes)),
            "simulated_s": sim_s,
            "wall_s": wall_s,
            "real_time_factor": sim_s / wall_s,
            "setup_s_per_scene": setup_s / n,
        }
    return out


def solve_home() -> None:
    from mjassist.hands.arm_ik import ArmIK
    from mjassist.scene.arm_scene import table_box

    scene = SpatialScene.generate(0, 1)
    ik = ArmIK(*table_box(scene.model))
    goal = scene.floating.tcp_pose(scene.new_data())
    for _ in range(5):  # the posture task pulls toward home: iterate to its fixed point
        result = ik.solve(goal, ik.home_q)
        ik.home_q = result.q_rad
        ik.posture.set_target(result.q_rad)
    print(json.dumps({"goal": goal.round(6).tolist(), "home_q_rad": result.q_rad.round(6).tolist()}))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--speed", type=float, default=0.1, help="commanded TCP speed, m/s (default 0.1)")
    p.add_argument(
        "--trials", type=int, default=3, help="development scenes for the trial timing (default 3)"
    )
    p.add_argument("--solve-home", action="store_true", help="print the home posture solved by IK and exit")
    args = p.parse_args()
    if args.solve_home:
        solve_home()
        return
    floating = SpatialScene.generate(0, 8)
    arm = floating.with_robot("jaco")
    ref_us = step_us(arm)
    tracking = {name: track(arm, np.array(d, float), args.speed, 2.0) for name, d in DIRECTIONS.items()}
    ticks = np.concatenate([t.pop("ticks_ms") for t in tracking.values()])  # type: ignore[misc]
    tick_ms = float(np.median(ticks))
    control_physics_ms = ref_us * round(CONTROL_DT_S / arm.model.opt.timestep) / 1e3
    report = {
        "scene": "dev seed 0, 8 objects, Jaco arm",
        "mj_step_us": ref_us,
        "floating_mj_step_us": step_us(floating),
        "speed_mps": args.speed,
        "tracking": tracking,
        "worst_max_error_mm": max(t["max_error_mm"] for t in tracking.values()),
        "worst_steady_max_error_mm": max(t["steady_max_error_mm"] for t in tracking.values()),
        "ik_tick_ms": {"median": tick_ms, "p99": float(np.percentile(ticks, 99)), "max": float(ticks.max())},
        "ik_tick_over_control_step_physics": tick_ms / control_physics_ms,
        "trials": trials(args.trials),
        "versions": versions(),
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
