"""Run a random or scripted policy on a task of the mjassist suite and write an MP4 of it.

    python tools/run_task.py --task assisted --policy scripted --episodes 2
    python tools/run_task.py --task manual --policy random --seed 3 --time-limit 5

Renders ``env.physics.render`` offscreen (the domain's ``DEFAULT_CAMERA`` by default: ``front``
planar, ``overview`` spatial) every control step into
``<out>/<domain>_<task>_<policy>.mp4`` (default ``out/run_task/``) at real time, and prints one
JSON line per episode (steps, return, success and the step it came at, setup time) and a summary.
Success is absorbing (the episode runs on to its time limit, paying 1 a step). Bad settings print
one line and exit with 2.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; before mujoco is first imported

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

import mjassist.tasks as tasks
from mjassist.errors import InvalidArgumentError, MjassistError
from mjassist.viz.video import Mp4Writer

log = logging.getLogger("run_task")


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--domain", default="planar_grasp", choices=sorted(tasks.TASKS_BY_DOMAIN))
    p.add_argument("--task", default="assisted", choices=[t for _, t in tasks.ALL_TASKS])
    p.add_argument("--policy", default="scripted", choices=["scripted", "random"])
    p.add_argument("--seed", type=int, default=0, help="the task's random seed (scenes, targets)")
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--time-limit", type=float, default=None, help="seconds per episode (task default: 20)")
    p.add_argument("--objects", type=int, default=None, help="objects per scene (task default: 5)")
    p.add_argument("--mode", default=None, help="assistant mode of the assisted tasks (default: bayes)")
    p.add_argument("--samples", type=int, default=None, help="grasp samples per scene (task default: 2000)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--camera", default=None, help="camera name (default: the domain's DEFAULT_CAMERA)")
    p.add_argument("--out", type=Path, default=Path("out/run_task"))
    return p.parse_args()


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    args = parse_args()
    task_kwargs: dict[str, object] = {"random": args.seed}
    for key, value in (
        ("time_limit", args.time_limit),
        ("n_objects", args.objects),
        ("mode", args.mode),
        ("n_samples", args.samples),
    ):
        if value is not None:
            task_kwargs[key] = value
    try:
        if args.episodes < 1:
            raise InvalidArgumentError(f"--episodes must be >= 1; got {args.episodes}")
        env = tasks.load(args.domain, args.task, task_kwargs=task_kwargs, visualize_reward=True)
    except MjassistError as err:
        print(f"run_task: error: {err}", file=sys.stderr)
        sys.exit(2)
    pg = getattr(tasks, args.domain)
    camera = args.camera if args.camera is not None else getattr(pg, "DEFAULT_CAMERA", "front")
    scripted = pg.ScriptedPolicy
    if "pick_place" in args.task:  # the grasp's script, then the carry's
        scripted = tasks.spatial_pick_place.PickPlaceScriptedPolicy
    policy = scripted(env) if args.policy == "scripted" else pg.RandomPolicy(env.action_spec(), args.seed)
    path = args.out / f"{args.domain}_{args.task}_{args.policy}.mp4"
    fps = 1.0 / env.control_timestep()
    episodes = []
    t0 = time.perf_counter()
    with Mp4Writer(path, width=args.width, height=args.height, fps=fps) as video:
        for i in range(args.episodes):
            time_step, ret, steps, success_step = env.reset(), 0.0, 0, None
            video.write(env.physics.render(args.height, args.width, camera_id=camera))
            while not time_step.last():
                time_step = env.step(policy(time_step))
                ret, steps = ret + float(time_step.reward), steps + 1
                if success_step is None and env.task.succeeded:
                    success_step = steps
                video.write(env.physics.render(args.height, args.width, camera_id=camera))
            ep = env.task.episode
            record = {
                "episode": i,
                "scene_seed": ep.seed,
                "candidates": len(ep.plan.bank),
                "steps": steps,
                "return": round(ret, 3),
                "success": success_step is not None,
                "success_step": success_step,
                "setup_s": round(ep.setup_time_s, 3),
            }
            episodes.append(record)
            print(json.dumps(record))
    summary = {
        "video": str(path),
        "frames": video.count,
        "episodes": len(episodes),
        "success_rate": float(np.mean([e["success"] for e in episodes])),
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
