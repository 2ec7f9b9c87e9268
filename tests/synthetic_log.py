"""A small, deterministic TrialLog for tests of what reads logs (video, rerun, metrics): the
gripper follows candidate 0's trajectory kinematically (joint values set, no dynamics)."""

from __future__ import annotations

import functools

import mujoco
import numpy as np

import mjassist as mja
from mjassist.experiment.trial_log import Event, TrialLog


@functools.cache
def synthetic_log(seed: int = 0, n_objects: int = 5, mode: str = "greedy") -> TrialLog:
    scene = mja.Scene.generate(seed, n_objects)
    features = mja.scan(scene)
    grasps = mja.generate_grasps(scene, features, mja.ContactModel.from_demo("pinch"), seed=seed)
    plan = mja.plan_assistance(scene, grasps.candidates[:6], merge=False)  # the goldens' six
    bank = plan.bank
    # Without the approach guide: the fixture replays the trajectory's own velocities and ends
    # with its last waypoint, where the guide (slowing the last 12 mm) would not yet have closed.
    assistant = plan.assistant(mode, guide=False)
    data = scene.new_data()
    pose = scene.gripper.tcp_pose(data)
    assistant.reset(pose, scene.gripper.aperture(data))
    k, n = 0, int(bank.lengths[0])
    rows: dict[str, list] = {
        key: [] for key in ("qpos", "tcp", "ap", "key", "u", "cmd", "sel", "w", "c", "b")
    }
    events: list[Event] = []
    for i in range(n):
        u = bank.velocities[k, i]
        command, info = assistant.step(pose, u)
        events += [Event(i * bank.dt_s, e) for e in info.events]
        scene.gripper.set_pose(
            data,
            np.array([*(pose[:2] + command.velocity * bank.dt_s), command.theta_rad]),
            command.aperture_m,
        )
        mujoco.mj_kinematics(scene.model, data)
        rows["qpos"].append(data.qpos.copy())
        pose = scene.gripper.tcp_pose(data)
        rows["tcp"].append(pose)
        rows["ap"].append(scene.gripper.aperture(data))
        rows["key"].append(5 if np.hypot(*u) == 0 else 2)
        rows["u"].append(u)
        rows["cmd"].append(command.ctrl)
        rows["sel"].append(info.selected)
        rows["w"].append(info.weight)
        rows["c"].append(info.costs)
        rows["b"].append(info.belief)
    events.append(Event((n - 1) * bank.dt_s, "success", "synthetic"))
    return TrialLog(
        scene=scene,
        features=features,
        plan=plan,
        mode=mode,
        operator="scripted",
        target_object=bank.grasps[k].object_id,
        intended=k,
        intended_pose=bank.grasps[k].pose.copy(),
        dt_s=bank.dt_s,
        time_s=np.arange(n, dtype=np.float64) * bank.dt_s,
        qpos=np.array(rows["qpos"]),
        tcp_pose=np.array(rows["tcp"]),
        aperture_m=np.array(rows["ap"]),
        key=np.array(rows["key"], np.int64),
        user_velocity=np.array(rows["u"]),
        command=np.array(rows["cmd"]),
        selected=np.array(rows["sel"], np.int64),
        weight=np.array(rows["w"]),
        costs=np.array(rows["c"]),
        belief=np.array(rows["b"]),
        events=tuple(events),
    )
