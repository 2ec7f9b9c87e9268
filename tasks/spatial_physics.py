"""The ``spatial_grasp`` domain's physics: named accessors, so rewards read like prose (the planar
``planar_physics`` in SE(3)). An episode's setup is a
``mjassist.experiment.spatial_setup.SpatialTrialSetup``. ``Physics.empty(robot)`` is the table
without clutter, its gripper free-floating or on the Jaco arm (at home), so that an environment's
specs (the manual task's angular bound) are its embodiment's before the first episode.

Poses are (7,) = (x, y, z, qw, qx, qy, qz) in the world (m, unit quaternion with qw >= 0).
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.mujoco import wrapper
from numpy.typing import ArrayLike, NDArray

from mjassist.arrays import FloatArray
from mjassist.assistance.spatial_command import apply_targets
from mjassist.geometry import se3
from mjassist.geometry.space import SE3
from mjassist.hands.spatial import SpatialGripperIndex
from mjassist.hands.spatial_hand import SpatialHand
from mjassist.names import Robot
from mjassist.resources import SPATIAL_SCENE, model_file
from mjassist.scene.spatial_scene import SpatialScene

from .planar_physics import TARGET_RGBA, TIP_SUCCESS_RGBA

if TYPE_CHECKING:
    from mjassist.hands.jaco import JacoIndex

__all__ = ["PAD_MATERIAL", "TARGET_RGBA", "TIP_SUCCESS_RGBA", "Physics"]

PAD_MATERIAL = "spatial_pad_mat"  # visualize_reward tints the pads (models/spatial_gripper/gripper.xml)


class Physics(mujoco.Physics):
    """Physics of one spatial clutter scene with named accessors for the gripper and the objects."""

    @classmethod
    def empty(cls, robot: Robot | str = Robot.FLOATING) -> Physics:
        """The shipped spatial scene without clutter, the gripper carried by ``robot`` ("floating"
        or "jaco": the arm at its home posture, the fingers open); the first ``load_scene`` replaces it."""
        robot = Robot.parse(robot)
        path = str(model_file(SPATIAL_SCENE))
        if robot is Robot.FLOATING:
            return cls.from_xml_path(path)
        # mink and the arm's model only when an arm is asked for
        from mjassist.hands.arm_ik import ArmIK
        from mjassist.hands.jaco import JacoIndex
        from mjassist.hands.jaco_model import HOME_Q_RAD, add_jaco, strip_floating_gripper
        from mjassist.scene.arm_scene import table_box

        spec = mj.MjSpec.from_file(path)
        for key in list(spec.keys):  # the floating gripper's home key: its sizes go with the gripper
            spec.delete(key)
        strip_floating_gripper(spec)
        add_jaco(spec)
        physics = cls.from_model(wrapper.MjModel(spec.compile()))
        model, data = physics.model.ptr, physics.data.ptr
        grip = JacoIndex.from_model(model, ArmIK(*table_box(model)))
        grip.set_joint_angles(data, HOME_Q_RAD, grip.aperture_range_m[1])
        mj.mj_forward(model, data)
        physics._gripper = grip
        return physics

    def load_scene(self, scene: SpatialScene) -> None:
        """Swap in a copy of ``scene``'s compiled model at its settled state (the mocap target
        included), as the planar ``Physics.load_scene`` (which says why not from XML)."""
        self._reload_from_model(wrapper.MjModel(copy.copy(scene.model)))
        data = self.data
        data.qpos[:], data.qvel[:], data.ctrl[:] = scene.qpos, scene.qvel, scene.ctrl
        data.mocap_pos[:], data.mocap_quat[:] = scene.mocap_pos, scene.mocap_quat
        self._gripper, self._hand = scene.gripper, scene.hand  # a copy of the scene's: the same ids
        self.after_reset()

    @property
    def gripper(self) -> SpatialGripperIndex | JacoIndex:
        """The gripper's addresses in the loaded model (read from it before any scene is loaded)."""
        if getattr(self, "_gripper", None) is None:
            self._gripper = SpatialGripperIndex.from_model(self.model.ptr)
        return self._gripper

    @property
    def hand(self) -> SpatialHand:
        """The gripper's description (sizes, aperture range) in the loaded model."""
        if getattr(self, "_hand", None) is None:
            self._hand = SpatialHand.from_model(self.model.ptr)
        return self._hand

    def tcp_pose(self) -> FloatArray:
        """(7,) the TCP's world pose (x, y, z, qw, qx, qy, qz), qw >= 0."""
        return self.gripper.tcp_pose(self.data.ptr)

    def tcp_velocity(self) -> FloatArray:
        """(6,) the TCP's linear (m/s) and angular (rad/s) velocity, both in the world frame."""
        grip = self.gripper
        if not isinstance(grip, SpatialGripperIndex):  # on the arm: the TCP site's velocity
            out = np.zeros(6)
            mj.mj_objectVelocity(self.model.ptr, self.data.ptr, mj.mjtObj.mjOBJ_SITE, grip.tcp_site, out, 0)
            return np.concatenate([out[3:], out[:3]])  # MuJoCo gives (angular, linear)
        adr = grip.free_dof_adr
        qvel = np.array(self.data.qvel[adr : adr + 6], dtype=np.float64)
        # A free joint's angular velocity is in the body frame: turn it into the world's.
        qvel[3:] = se3.quat_rotate(self.tcp_pose()[3:], qvel[3:])
        return qvel

    def aperture(self) -> float:
        """Distance between the pads' inner faces, m."""
        return self.gripper.aperture(self.data.ptr)

    def target_quaternion(self) -> FloatArray:
        """(4,) the orientation the gripper's mocap target holds now (the commanded one)."""
        return self.gripper.target_pose(self.data.ptr)[3:]

    def apply_targets(self, targets: ArrayLike, dt_s: float) -> bool:
        """Command the gripper for the next ``dt_s`` s from (8,) targets (vx, vy, vz m/s, qw, qx,
        qy, qz, aperture m): its embodiment's command law, as trials do; False if an arm fell short."""
        return apply_targets(self.gripper, self.model.ptr, self.data.ptr, targets, dt_s)

    def object_poses(self, names: list[str]) -> FloatArray:
        """(n, 7) world poses of the named objects' bodies, qw >= 0."""
        ids = [self.model.name2id(n, "body") for n in names]
        poses = np.concatenate([self.data.xpos[ids], self.data.xquat[ids]], axis=1).reshape(len(names), 7)
        return SE3.normalize(poses)

    def object_velocities(self, names: list[str]) -> FloatArray:
        """(n, 3) world linear velocities (m/s) of the named objects' bodies."""
        out, v = np.zeros((len(names), 3)), np.zeros(6)
        for i, name in enumerate(names):
            body = self.model.name2id(name, "body")
            mj.mj_objectVelocity(self.model.ptr, self.data.ptr, mj.mjtObj.mjOBJ_BODY, body, v, 0)
            out[i] = v[3:]  # MuJoCo gives (angular, linear)
        return out

    def object_heights(self, names: list[str]) -> FloatArray:
        """(n,) world z of the named objects' body origins, m."""
        return np.array(self.named.data.xpos[names, "z"], dtype=np.float64).reshape(len(names))

    def fingertip_contacts(self, names: list[str]) -> NDArray[np.bool_]:
        """(2, n) whether the left / right pad touches each named object."""
        model, data = self.model, self.data
        bodies = np.array([model.name2id(n, "body") for n in names], dtype=np.int64)
        pairs = np.stack([data.contact.geom1[: data.ncon], data.contact.geom2[: data.ncon]], axis=1)
        root = model.body_rootid[model.geom_bodyid]
        out = np.zeros((2, len(names)), dtype=bool)
        for j, g in enumerate(self.gripper.pad_geom_ids):
            other = np.concatenate([pairs[pairs[:, 0] == g, 1], pairs[pairs[:, 1] == g, 0]])
            out[j] = np.isin(bodies, root[other])
        return out

    def grasping(self, names: list[str]) -> NDArray[np.bool_]:
        """(n,) whether both pads touch each named object."""
        return np.all(self.fingertip_contacts(names), axis=0)

    def paint_object(self, name: str, rgba: NDArray[np.float64]) -> None:
        """Colour every geom of the named object ``rgba`` (4,) in renders; the physics is
        untouched, and the next ``load_scene`` brings back the scene's colours."""
        model = self.model
        body = model.name2id(name, "body")
        model.geom_rgba[model.body_rootid[model.geom_bodyid] == body] = rgba

    def show_reward(self, reward: float) -> None:
        """Tint the pads from their own colour to green as ``reward`` (in [0, 1]) rises."""
        rgba = self.named.model.mat_rgba
        default = getattr(self, "_pad_default", None)
        if default is None:
            default = self._pad_default = rgba[PAD_MATERIAL].copy()
        blend = float(np.clip(reward, 0.0, 1.0)) ** 4
        rgba[PAD_MATERIAL] = blend * TIP_SUCCESS_RGBA + (1.0 - blend) * default
