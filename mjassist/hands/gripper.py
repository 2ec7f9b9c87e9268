"""Named access to the planar gripper inside any compiled scene model.

The gripper's interface is fixed by ``models/planar_gripper/gripper.xml``: joints ``gripper_x``,
``gripper_z``, ``gripper_theta`` on the body ``gripper`` whose origin is the TCP, finger slides
``finger_left`` and ``finger_right`` holding half the aperture each, actuators ``vx``, ``vz``,
``theta``, ``aperture``, and the site ``tcp``. Its dimensions and actuator ranges are the
``Hand``'s (``mjassist.hands.hand``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.errors import SceneError
from mjassist.geometry.space import SE2

GRIPPER_BODIES = ("gripper", "finger_left", "finger_right")
GRIPPER_JOINTS = ("gripper_x", "gripper_z", "gripper_theta", "finger_left", "finger_right")
ACTUATORS = ("vx", "vz", "theta", "aperture")
FINGERTIP_GEOMS = ("fingertip_left", "fingertip_right")


@dataclass(frozen=True)
class GripperIndex:
    """Indices of the gripper's joints, actuators, site, bodies and geoms in one model."""

    qpos_adr: NDArray[np.int64]  # (5,) gripper_x, gripper_z, gripper_theta, finger_left, finger_right
    dof_adr: NDArray[np.int64]  # (5,) same order
    actuator_ids: NDArray[np.int64]  # (4,) vx, vz, theta, aperture
    tcp_site: int
    body_ids: NDArray[np.int64]  # (3,) gripper, finger_left, finger_right
    geom_ids: NDArray[np.int64]  # every geom on the gripper's bodies

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> GripperIndex:
        def need(kind: mujoco.mjtObj, name: str) -> int:
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise SceneError(f"model has no gripper {kind.name[6:].lower()} named {name!r}")
            return i

        joints = [need(mujoco.mjtObj.mjOBJ_JOINT, n) for n in GRIPPER_JOINTS]
        bodies = np.array([need(mujoco.mjtObj.mjOBJ_BODY, n) for n in GRIPPER_BODIES])
        return cls(
            qpos_adr=np.array([model.jnt_qposadr[j] for j in joints]),
            dof_adr=np.array([model.jnt_dofadr[j] for j in joints]),
            actuator_ids=np.array([need(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ACTUATORS]),
            tcp_site=need(mujoco.mjtObj.mjOBJ_SITE, "tcp"),
            body_ids=bodies,
            geom_ids=np.flatnonzero(np.isin(model.geom_bodyid, bodies)),
        )

    def tcp_pose(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """(3,) TCP pose (x, z, theta) in the world: the gripper's joint values, copied."""
        return data.qpos[self.qpos_adr[:3]].copy()

    def aperture(self, data: mujoco.MjData) -> float:
        """Distance between the fingertip centres, m."""
        return float(data.qpos[self.qpos_adr[3]] + data.qpos[self.qpos_adr[4]])

    def set_pose(self, data: mujoco.MjData, pose: NDArray[np.float64], aperture: float) -> None:
        """Place the gripper (joint values and matching position targets); call mj_forward after."""
        data.qpos[self.qpos_adr[:3]] = pose
        data.qpos[self.qpos_adr[3:]] = aperture / 2.0
        data.ctrl[self.actuator_ids] = [0.0, 0.0, float(SE2.angle(pose)), aperture]
