"""The ``planar_grasp`` domain's physics: named accessors, so rewards read like prose. (An
episode's setup is a ``mjassist.experiment.setup.TrialSetup``.)"""

from __future__ import annotations

import copy

import numpy as np
from dm_control import mujoco
from dm_control.mujoco import wrapper
from numpy.typing import NDArray

from mjassist.arrays import FloatArray
from mjassist.geometry.space import SE2
from mjassist.hands.hand import Hand, shipped_hand
from mjassist.scene.scene import Scene

TIP_SUCCESS_RGBA = np.array([0.2, 0.9, 0.3, 1.0])  # visualize_reward: fingertips turn green
# The target object in renders: magenta, as its outline in trial videos (mjassist.viz.video), and in
# no prop's palette (mjassist.scene.objects.PALETTE).
TARGET_RGBA = np.array([1.0, 0.0, 1.0, 1.0])
_TCP_JOINTS = ["gripper_x", "gripper_z", "gripper_theta"]


class Physics(mujoco.Physics):
    """Physics of one clutter scene with named accessors for the gripper and the objects."""

    def load_scene(self, scene: Scene) -> None:
        """Swap in a copy of ``scene``'s compiled model at its settled state.

        ``reload_from_xml_string(scene.spec.to_xml())`` works too, but recompiles from printed
        numbers (mesh vertices and masses differ by ~1e-7), so the settled state would no longer
        be exactly the scene's; the compiled model is the one the plan was checked against.
        """
        self._reload_from_model(wrapper.MjModel(copy.copy(scene.model)))
        self.data.qpos[:], self.data.qvel[:], self.data.ctrl[:] = scene.qpos, scene.qvel, scene.ctrl
        self.hand = scene.hand  # the model is a copy of the scene's: the same ids
        self.after_reset()

    @property
    def hand(self) -> Hand:
        """The gripper of the loaded scene (the shipped one before any scene is loaded)."""
        return getattr(self, "_hand", None) or shipped_hand()

    @hand.setter
    def hand(self, hand: Hand) -> None:
        self._hand = hand

    def tcp_pose(self) -> FloatArray:
        """(3,) the TCP's world pose (x, z, theta)."""
        return np.array(self.named.data.qpos[_TCP_JOINTS], dtype=np.float64)

    def tcp_velocity(self) -> FloatArray:
        """(3,) the TCP's velocity (m/s, m/s, rad/s)."""
        return np.array(self.named.data.qvel[_TCP_JOINTS], dtype=np.float64)

    def aperture(self) -> float:
        """Distance between the fingertip centres, m."""
        return float(np.sum(self.named.data.qpos[["finger_left", "finger_right"]]))

    def object_poses(self, names: list[str]) -> FloatArray:
        """(n, 3) world poses (x, z, theta) of the named objects, theta wrapped to (-pi, pi]."""
        joints = [f"{n}_{axis}" for n in names for axis in ("x", "z", "theta")]
        poses = np.array(self.named.data.qpos[joints], dtype=np.float64).reshape(len(names), 3)
        return SE2.normalize(poses)

    def object_heights(self, names: list[str]) -> FloatArray:
        """(n,) world z of the named objects' body origins, m."""
        return np.array(self.named.data.xpos[names, "z"], dtype=np.float64).reshape(len(names))

    def fingertip_contacts(self, names: list[str]) -> NDArray[np.bool_]:
        """(2, n) whether the left / right fingertip touches each named object."""
        model, data = self.model, self.data
        bodies = np.array([model.name2id(n, "body") for n in names], dtype=np.int64)
        pairs = np.stack([data.contact.geom1[: data.ncon], data.contact.geom2[: data.ncon]], axis=1)
        root = model.body_rootid[model.geom_bodyid]
        out = np.zeros((2, len(names)), dtype=bool)
        for j, g in enumerate(self.hand.fingertip_geom_ids):
            other = np.concatenate([pairs[pairs[:, 0] == g, 1], pairs[pairs[:, 1] == g, 0]])
            out[j] = np.isin(bodies, root[other])
        return out

    def grasping(self, names: list[str]) -> NDArray[np.bool_]:
        """(n,) whether both fingertips touch each named object."""
        return np.all(self.fingertip_contacts(names), axis=0)

    def paint_object(self, name: str, rgba: NDArray[np.float64]) -> None:
        """Colour every geom of the named object (a top-level body) ``rgba`` (4,) in renders; the
        physics is untouched, and the next ``load_scene`` brings back the scene's colours."""
        model = self.model
        body = model.name2id(name, "body")
        model.geom_rgba[model.body_rootid[model.geom_bodyid] == body] = rgba

    def show_reward(self, reward: float) -> None:
        """Tint the fingertips from their own colour to green as ``reward`` (in [0, 1]) rises."""
        rgba = self.named.model.mat_rgba
        default = getattr(self, "_tip_default", None)
        if default is None:
            default = self._tip_default = rgba["tip_mat"].copy()
        blend = float(np.clip(reward, 0.0, 1.0)) ** 4
        rgba["tip_mat"] = blend * TIP_SUCCESS_RGBA + (1.0 - blend) * default
