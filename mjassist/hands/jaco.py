"""The spatial gripper on the Jaco arm: named access in a compiled model, and the arm's command law.

``JacoIndex`` has the interface of ``spatial.SpatialGripperIndex`` that trials, tasks and viewers
use (``tcp_pose``, ``aperture``, ``set_pose``, ``command``, ``pad_geom_ids``, ``geom_ids``,
``body_ids``, ``max_speed_mps``), so either embodiment carries the same assistant:

- ``command`` takes the TCP twist (a world velocity and an orientation target) and the aperture of
  one control step. The TCP target moves as the floating gripper's mocap target does (velocity by
  dt, orientation turned at a bounded rate, the lead on the measured TCP bounded so that a blocked
  hand presses with a bounded force); ``ArmIK.step`` turns it into joint angles (mink: frame task,
  posture task, joint and velocity limits, the links kept off the table), and the joint servos
  track them with the IK's joint velocity fed forward (ctrl = q + kv / kp * qdot, so a position
  servo tracks a moving target without the lag kv / kp * qdot). It returns whether the target
  was reached: where the arm cannot follow (reach, joint limits, the table), the target stays
  where the IK stops and the shortfall is reported, never silently clipped.
- The commanded joint angles live in ``data.userdata`` (with a flag), so an ``MjData`` carries the
  whole controller state: a reset data (userdata zero) resyncs from its joint angles.

Poses are ``(7,) = (x, y, z, qw, qx, qy, qz)`` in the world (m, canonical unit quaternion).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray, IntArray
from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.hands.arm_ik import REACH_TOL_M, REACH_TOL_RAD, ArmIK, IKResult
from mjassist.hands.jaco_model import ARM_JOINTS, ARM_PREFIX, PEDESTAL, USERDATA_SIZE
from mjassist.hands.spatial import (
    APERTURE_ACTUATOR,
    FINGER_JOINTS,
    MAX_SPEED,
    PAD_GEOMS,
    TCP_SITE,
    _finite,
    _numeric,
    _unit,
    command_inputs,
    need,
    turn_toward,
)

# The hand turns at 1 rad/s on the arm (the floating gripper's law allows 2): the wrist's speed
# limit (arm_ik.MAX_JOINT_SPEED_RAD_S) with room for the other joints' share.
ARM_MAX_ANGULAR_SPEED_RAD_S = 1.0
# The servos track the IK within 2.4 mm at 0.1 m/s (tools/bench_arm.py): the TCP target may lead
# the measured TCP by that plus a 2 mm margin, so a blocked hand presses with the arm's stiffness
# (about 8 kN/m at the TCP) times 5 mm at most.
ARM_LEAD_M = 0.005
ARM_MAX_LEAD_RAD = 0.12
FLAG = USERDATA_SIZE - 1  # userdata[FLAG] = 1 once userdata[:6] holds the commanded angles


@dataclass(frozen=True, eq=False)
class JacoIndex:
    """Addresses of the arm's joints and servos and of the gripper in one model, with the IK."""

    arm_qpos_adr: IntArray  # (6,)
    arm_dof_adr: IntArray  # (6,)
    arm_actuators: IntArray  # (6,)
    servo_kp: FloatArray  # (6,) N m / rad
    servo_kv: FloatArray  # (6,) N m s / rad
    finger_qpos_adr: IntArray  # (2,)
    finger_dof_adr: IntArray  # (2,)
    aperture_actuator: int
    aperture_range_m: tuple[float, float]
    tcp_site: int
    body_ids: IntArray  # the arm's and the gripper's bodies
    geom_ids: IntArray  # every geom on them, and the pedestal
    hand_geom_ids: IntArray  # the gripper's geoms only
    pad_geom_ids: IntArray  # (2,)
    max_speed_mps: float
    max_angular_speed_radps: float
    ik: ArmIK = field(repr=False)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, ik: ArmIK) -> JacoIndex:
        """The arm's and the gripper's addresses in ``model`` (built by ``jaco_model.add_jaco``);
        SceneError names whatever is missing."""
        obj = mujoco.mjtObj
        joints = [need(model, obj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
        acts = [need(model, obj.mjOBJ_ACTUATOR, n) for n in ARM_JOINTS]
        for a, j in zip(acts, joints, strict=True):
            if model.actuator_trnid[a, 0] != j or model.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_AFFINE:
                raise SceneError(f"actuator {model.actuator(a).name!r} must be a position servo on its joint")
        if model.nuserdata < USERDATA_SIZE:
            raise SceneError(f"an arm model needs nuserdata >= {USERDATA_SIZE}; got {model.nuserdata}")
        fingers = [need(model, obj.mjOBJ_JOINT, n) for n in FINGER_JOINTS]
        hand_root = need(model, obj.mjOBJ_BODY, "gripper")
        arm_root = need(model, obj.mjOBJ_BODY, f"{ARM_PREFIX}b_base")
        bodies = np.flatnonzero(
            (model.body_rootid == model.body_rootid[arm_root]) & (np.arange(model.nbody) > 0)
        )
        hand = _subtree(model, hand_root)
        act = need(model, obj.mjOBJ_ACTUATOR, APERTURE_ACTUATOR)
        lo, hi = (float(v) for v in model.actuator_ctrlrange[act])
        geoms = np.flatnonzero(np.isin(model.geom_bodyid, bodies))
        pedestal = need(model, obj.mjOBJ_GEOM, PEDESTAL)
        return cls(
            arm_qpos_adr=np.array([model.jnt_qposadr[j] for j in joints]),
            arm_dof_adr=np.array([model.jnt_dofadr[j] for j in joints]),
            arm_actuators=np.array(acts),
            servo_kp=model.actuator_gainprm[acts, 0].copy(),
            servo_kv=-model.actuator_biasprm[acts, 2].copy(),
            finger_qpos_adr=np.array([model.jnt_qposadr[j] for j in fingers]),
            finger_dof_adr=np.array([model.jnt_dofadr[j] for j in fingers]),
            aperture_actuator=act,
            aperture_range_m=(lo, hi),
            tcp_site=need(model, obj.mjOBJ_SITE, TCP_SITE),
            body_ids=bodies,
            geom_ids=np.union1d(geoms, [pedestal]),
            hand_geom_ids=np.flatnonzero(np.isin(model.geom_bodyid, hand)),
            pad_geom_ids=np.array([need(model, obj.mjOBJ_GEOM, n) for n in PAD_GEOMS]),
            max_speed_mps=_numeric(model, MAX_SPEED),
            max_angular_speed_radps=ARM_MAX_ANGULAR_SPEED_RAD_S,
            ik=ik,
        )

    # -- state -------------------------------------------------------------------------------

    def joint_angles(self, data: mujoco.MjData) -> FloatArray:
        """(6,) the arm's measured joint angles, rad."""
        return data.qpos[self.arm_qpos_adr].copy()

    def commanded_angles(self, data: mujoco.MjData) -> FloatArray:
        """(6,) the joint angles the IK last commanded (the measured ones before any command)."""
        if data.userdata[FLAG] != 1.0:
            return self.joint_angles(data)
        return data.userdata[:6].copy()

    def tcp_pose(self, data: mujoco.MjData) -> FloatArray:
        """(7,) TCP pose in the world at the measured joint angles (forward kinematics on the IK's
        model, so ``data`` need not be forward-computed and is not touched)."""
        return self.ik.tcp_pose(self.joint_angles(data))

    def target_pose(self, data: mujoco.MjData) -> FloatArray:
        """(7,) the pose the IK last commanded (the TCP at the commanded joint angles)."""
        return self.ik.tcp_pose(self.commanded_angles(data))

    def aperture(self, data: mujoco.MjData) -> float:
        """Distance between the pads' inner faces, m."""
        return float(data.qpos[self.finger_qpos_adr].sum())

    def sync(self, data: mujoco.MjData) -> None:
        """Command the measured joint angles (hold still where the arm is)."""
        q = self.joint_angles(data)
        data.userdata[:6] = q
        data.userdata[FLAG] = 1.0
        data.ctrl[self.arm_actuators] = q

    def set_joint_angles(self, data: mujoco.MjData, q_rad: ArrayLike, aperture_m: float) -> None:
        """Place the arm at rest at ``q_rad`` (6,) with the fingers at ``aperture_m``, commanded to
        stay. Call ``mj_forward`` after."""
        q = _finite(q_rad, "q_rad", 6)
        a = float(np.clip(_finite(aperture_m, "aperture_m", ()), *self.aperture_range_m))
        data.qpos[self.arm_qpos_adr] = q
        data.qvel[self.arm_dof_adr] = 0.0
        data.qpos[self.finger_qpos_adr] = a / 2.0
        data.qvel[self.finger_dof_adr] = 0.0
        data.ctrl[self.aperture_actuator] = a
        self.sync(data)

    def set_pose(self, data: mujoco.MjData, pose: ArrayLike, aperture_m: float) -> IKResult:
        """Place the arm at rest with the TCP at ``pose`` (7,) (IK from the home posture) and the
        fingers at ``aperture_m``; returns the IK's result (``reached`` False: placed as near as
        the arm gets). Call ``mj_forward`` after."""
        p = _finite(pose, "pose", 7)
        goal = np.concatenate([p[:3], _unit(p[3:], "pose's quaternion")])
        result = self.ik.solve(goal)
        self.set_joint_angles(data, result.q_rad, aperture_m)
        return result

    # -- the command law ---------------------------------------------------------------------

    def command(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        velocity_world_mps: ArrayLike,
        quat_target: ArrayLike,
        aperture_m: float,
        dt_s: float,
    ) -> bool:
        """Set the joint servos' targets for the next control step of ``dt_s`` s (call it, then
        step the physics for ``dt_s``): the TCP twist ``velocity_world_mps`` (3,) (capped at
        ``max_speed_mps``) and the turn toward ``quat_target`` (4,) (at ``max_angular_speed_radps``),
        through the IK. Returns False when the step's TCP target is out of the arm's reach (the
        IK, iterated from where this tick left it, stops more than 2 mm or 2 degrees short of
        it: the reach, a joint limit, the table), not when the joints' speed limits only slow the
        arm down. ``aperture_m`` as for
        the floating gripper."""
        if data.qpos.shape[0] != model.nq or data.userdata.shape[0] < USERDATA_SIZE:
            raise InvalidArgumentError("data does not belong to an arm model (nq or nuserdata differ)")
        v, q_goal, a, dt, _ = command_inputs(
            velocity_world_mps, quat_target, aperture_m, dt_s, self.max_speed_mps
        )
        q_cmd = self.commanded_angles(data)
        tcp = self.tcp_pose(data)
        target = self.ik.tcp_pose(q_cmd)
        # The target moves by v dt from where the IK left it (the servos track it with the
        # velocity fed forward, so the TCP may run a little ahead of it as well as behind); the
        # floating gripper's bound on the lead: never more than ARM_LEAD_M from the measured TCP,
        # so a blocked hand presses with a bounded force and leaves at once when the command turns.
        lead = target[:3] + v * dt - tcp[:3]
        distance = float(np.linalg.norm(lead))
        if distance > ARM_LEAD_M:
            lead *= ARM_LEAD_M / distance
        quat = turn_toward(target[3:], q_goal, self.max_angular_speed_radps * dt)
        quat = turn_toward(tcp[3:], quat, ARM_MAX_LEAD_RAD)
        goal = np.concatenate([tcp[:3] + lead, quat])
        q_new, qd = self.ik.step(q_cmd, goal, dt)
        data.userdata[:6] = q_new
        data.userdata[FLAG] = 1.0
        data.ctrl[self.arm_actuators] = q_new + self.servo_kv / self.servo_kp * qd
        data.ctrl[self.aperture_actuator] = float(np.clip(a, *self.aperture_range_m))
        miss_m, miss_rad = self.ik.error(q_new, goal)
        if miss_m <= REACH_TOL_M and miss_rad <= REACH_TOL_RAD:
            return True
        # Short of this step's target: out of reach, or only slowed (the joint speed limits near a
        # wrist singularity)? The IK without the time limit of one tick says.
        return self.ik.solve(goal, q_new, diagnose=False).reached


def _subtree(model: mujoco.MjModel, root: int) -> IntArray:
    """Ids of ``root`` and every body below it."""
    inside = np.zeros(model.nbody, dtype=bool)
    inside[root] = True
    for b in range(root + 1, model.nbody):  # MuJoCo orders bodies parents first
        inside[b] = inside[model.body_parentid[b]]
    return np.flatnonzero(inside)
