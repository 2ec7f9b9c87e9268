"""Differential inverse kinematics of the Jaco arm through mink: one QP per control step.

``ArmIK`` holds a mink ``Configuration`` on the kinematic model (``jaco_model.jaco_ik_spec``) and
the problem: a frame task on the TCP site, a low-cost posture task toward the home posture (the
arm's redundancy about the TCP is resolved toward it), the joint limits, joint velocity limits
and collision avoidance between the arm's links and the table. ``step`` is one tick (velocity
over ``dt``); ``solve`` iterates it to a pose and says whether the pose was reached, and if not,
whether the joint limits or the reach stood in the way.

The IK is a scratch computation: every call starts from the joint angles it is given, so one
``ArmIK`` serves any number of ``MjData`` (a lock keeps threads from sharing the scratch at once).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import mink
import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError
from mjassist.hands.jaco_model import ARM_JOINTS, HOME_Q_RAD, jaco_ik_spec

SOLVER = "daqp"  # a dense active-set QP solver: 0.1-0.3 ms on the arm's 6 joints
TCP_SITE = "tcp"
# Joint speed limits, rad/s: above what the command law asks (0.25 m/s at the TCP is at most 0.5
# rad/s on the shoulder; the hand's 1 rad/s turn at most 1 rad/s on the wrist).
MAX_JOINT_SPEED_RAD_S = 1.5
POSTURE_COST = 1e-3  # per rad, against the frame task's 1 per m: redundancy only
ORIENTATION_COST = 0.3  # per rad: a 1 degree error weighs as 5 mm of position
LM_DAMPING = 1e-6
# The arm's links keep 2 cm from the table (mink starts pushing back within 10 cm).
TABLE_CLEARANCE_M = 0.02
TABLE_DETECTION_M = 0.10
# A pose counts as reached within these (``solve``); a tick's shortfall beyond them is reported
# by the embodiment as an unreachable target.
REACH_TOL_M = 0.002
REACH_TOL_RAD = math.radians(2.0)
SOLVE_DT_S = 0.1  # the pseudo time step of ``solve``'s iterations
SOLVE_ITERATIONS = 200
STALL_ITERATIONS = 10  # ``solve`` gives up after this many iterations without
STALL_PROGRESS_M = 1e-4  # this much progress (position plus ORIENTATION_COST * angle)


@dataclass(frozen=True)
class IKResult:
    """The outcome of ``ArmIK.solve``: ``q_rad`` (6,) the joint angles reached, the remaining
    ``position_error_m`` and ``angle_error_rad`` to the goal, ``reached`` within the tolerances,
    and ``reason`` if not: "joint limits" (reached once the limits are lifted) or "out of reach"."""

    q_rad: FloatArray
    position_error_m: float
    angle_error_rad: float
    reached: bool
    reason: str = ""


class ArmIK:
    """The arm's IK for one scene's table (``table_pos_m`` (3,), ``table_half_size_m`` (3,))."""

    def __init__(self, table_pos_m: ArrayLike, table_half_size_m: ArrayLike) -> None:
        self.model = jaco_ik_spec(
            np.asarray(table_pos_m, float), np.asarray(table_half_size_m, float)
        ).compile()
        if self.model.nq != len(ARM_JOINTS):
            raise InvalidArgumentError(f"the IK model must hold the 6 arm joints only; nq = {self.model.nq}")
        self.configuration = mink.Configuration(self.model)
        self.frame = mink.FrameTask(
            TCP_SITE, "site", position_cost=1.0, orientation_cost=ORIENTATION_COST, lm_damping=LM_DAMPING
        )
        self.home_q = np.array(HOME_Q_RAD)
        self.posture = mink.PostureTask(self.model, cost=POSTURE_COST)
        self.posture.set_target(self.home_q)
        links = [
            self.model.geom(i).name
            for i in range(self.model.ngeom)
            if self.model.geom(i).name.startswith("jaco/link")
        ]
        self.limits: list[mink.Limit] = [
            mink.ConfigurationLimit(self.model),
            mink.VelocityLimit(self.model, {name: MAX_JOINT_SPEED_RAD_S for name in ARM_JOINTS}),
            mink.CollisionAvoidanceLimit(
                self.model,
                [(links, ["table"])],
                minimum_distance_from_collisions=TABLE_CLEARANCE_M,
                collision_detection_distance=TABLE_DETECTION_M,
            ),
        ]
        self._unlimited: list[mink.Limit] = [
            mink.VelocityLimit(self.model, {name: MAX_JOINT_SPEED_RAD_S for name in ARM_JOINTS})
        ]
        self.lower = np.where(self.model.jnt_limited, self.model.jnt_range[:, 0], -np.inf)
        self.upper = np.where(self.model.jnt_limited, self.model.jnt_range[:, 1], np.inf)
        self._tcp = self.model.site(TCP_SITE).id
        self._lock = threading.Lock()

    def tcp_pose(self, q_rad: ArrayLike) -> FloatArray:
        """(7,) the TCP pose (x, y, z, qw, qx, qy, qz; w >= 0) at joint angles ``q_rad`` (6,)."""
        with self._lock:
            self.configuration.update(np.asarray(q_rad, dtype=np.float64))
            return self._pose()

    def _pose(self) -> FloatArray:
        data = self.configuration.data
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[self._tcp])
        if quat[0] < 0.0:
            quat = -quat
        return np.concatenate([data.site_xpos[self._tcp], quat])

    def step(self, q_rad: ArrayLike, target_pose: ArrayLike, dt_s: float) -> tuple[FloatArray, FloatArray]:
        """One tick from ``q_rad`` (6,) toward ``target_pose`` (7,) over ``dt_s``: the joint
        angles (6,) after it and the joint velocity (6,, rad/s) that gets there."""
        with self._lock:
            return self._step(np.asarray(q_rad, dtype=np.float64), np.asarray(target_pose, float), dt_s)

    def _step(
        self, q: FloatArray, target: FloatArray, dt_s: float, limits: list[mink.Limit] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        cfg = self.configuration
        # Inside the limits when they apply (mink refuses a start outside them).
        cfg.update(np.clip(q, self.lower, self.upper) if limits is None else q)
        self.frame.set_target(mink.SE3(np.concatenate([target[3:], target[:3]])))  # (wxyz, xyz)
        tasks = [self.frame, self.posture]
        qd = mink.solve_ik(
            cfg, tasks, dt_s, SOLVER, damping=LM_DAMPING, limits=self.limits if limits is None else limits
        )
        cfg.integrate_inplace(qd, dt_s)
        return cfg.q.copy(), qd

    def error(self, q_rad: ArrayLike, target_pose: ArrayLike) -> tuple[float, float]:
        """(position m, angle rad) from the TCP at ``q_rad`` to ``target_pose``."""
        pose = self.tcp_pose(q_rad)
        return _pose_error(pose, np.asarray(target_pose, float))

    def solve(
        self, target_pose: ArrayLike, q_start_rad: ArrayLike | None = None, *, diagnose: bool = True
    ) -> IKResult:
        """Iterate ticks from ``q_start_rad`` (default home) toward ``target_pose`` (7,) until it
        is reached or the descent stalls; with ``diagnose``, an unreached pose is tried once more
        without the joint limits to tell a joint-limit problem from one of reach."""
        target = np.asarray(target_pose, dtype=np.float64)
        if target.shape != (7,) or not np.all(np.isfinite(target)):
            raise InvalidArgumentError(
                f"target_pose must be 7 finite numbers (x, y, z, qw, qx, qy, qz); got {target}"
            )
        start = self.home_q if q_start_rad is None else np.asarray(q_start_rad, dtype=np.float64)
        with self._lock:
            q, err = self._iterate(start, target, None)
            if err[0] <= REACH_TOL_M and err[1] <= REACH_TOL_RAD:
                return IKResult(q, err[0], err[1], True)
            if not diagnose:
                return IKResult(q, err[0], err[1], False, "unreached")
            _, free = self._iterate(start, target, self._unlimited)
        why = "joint limits" if free[0] <= REACH_TOL_M and free[1] <= REACH_TOL_RAD else "out of reach"
        return IKResult(q, err[0], err[1], False, why)

    def _iterate(
        self, q: FloatArray, target: FloatArray, limits: list[mink.Limit] | None
    ) -> tuple[FloatArray, tuple[float, float]]:
        err, best, since = (math.inf, math.inf), math.inf, 0
        for _ in range(SOLVE_ITERATIONS):
            q, _ = self._step(q, target, SOLVE_DT_S, limits)
            err = _pose_error(self._pose(), target)
            if err[0] <= 0.1 * REACH_TOL_M and err[1] <= 0.1 * REACH_TOL_RAD:
                break
            # A stalled descent (a limit or the reach in the way) ends the attempt early.
            score = err[0] + err[1] * ORIENTATION_COST
            if score < best - STALL_PROGRESS_M:
                best, since = score, 0
            else:
                since += 1
                if since >= STALL_ITERATIONS:
                    break
        return q, err


def _pose_error(pose: FloatArray, target: FloatArray) -> tuple[float, float]:
    dq = abs(float(np.clip(pose[3:] @ target[3:] / np.linalg.norm(target[3:]), -1.0, 1.0)))
    return float(np.linalg.norm(pose[:3] - target[:3])), 2.0 * math.acos(min(1.0, dq))
