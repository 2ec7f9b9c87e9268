"""Assistance planned for the arm: candidates the arm can reach, along paths its links can take.

The free-floating plan (``plan_spatial_assistance`` on the scene's ``grasp_scene``) checks the hand
alone. ``plan_arm_assistance`` adds what an arm adds, and says what it removed:

1. reach: the inverse kinematics (``ArmIK.solve``, from the home posture) must reach each
   candidate's pre-grasp and then its grasp within 2 mm and 2 degrees; a miss is rejected as
   "arm: out of reach" or "arm: joint limits" (reached once the limits are lifted);
2. the path: the IK follows each planned trajectory from home (every ``PATH_STRIDE``-th waypoint,
   warm-started from the last), and at each the arm's links (not the hand: its contact with the
   target at the end of the approach is the grasp, and the floating plan checked it) must touch
   no object and the table (MuJoCo's collision on the arm scene at its settled state); a miss is
   "arm: path out of reach" or "arm: link hits <geom>".

Rejections keep the ``Rejection`` form, indexed into the grasps given, as the floating plan's.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from mjassist.assistance.spatial_plan import (
    SpatialAssistancePlan,
    merge_spatial_near_duplicates,
    plan_spatial_assistance,
)
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.assistance.trajectory import Rejection
from mjassist.checks import flag as _flag
from mjassist.errors import InvalidArgumentError
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.hands.jaco import JacoIndex
from mjassist.names import Robot
from mjassist.scene.spatial_scene import SpatialScene

PREGRASP_M = 0.05  # the planner's pre-grasp distance (spatial_trajectory.PREGRASP_M)
PATH_STRIDE = 5  # waypoints 4 mm apart: a check every 2 cm of the reach


def reach_rejection(grip: JacoIndex, grasp: SpatialGraspCandidate) -> str:
    """Why the arm cannot take ``grasp`` ("" if it can): its pre-grasp, then the grasp from there."""
    pre = grip.ik.solve(grasp.pregrasp_pose(PREGRASP_M))
    if not pre.reached:
        return f"arm: {pre.reason} at the pre-grasp"
    at = grip.ik.solve(grasp.pose, pre.q_rad)
    return "" if at.reached else f"arm: {at.reason} at the grasp"


class _PathChecker:
    """Follows trajectories with the IK and tests the arm's links against the scene."""

    def __init__(self, scene: SpatialScene) -> None:
        assert isinstance(scene.gripper, JacoIndex)
        self.scene, self.grip = scene, scene.gripper
        self.data = scene.new_data()
        hand = set(self.grip.hand_geom_ids.tolist())
        self.links = np.array(sorted(set(self.grip.geom_ids.tolist()) - hand))
        self._is_link = np.zeros(scene.model.ngeom, dtype=bool)
        self._is_link[self.links] = True
        self._robot = np.zeros(scene.model.ngeom, dtype=bool)
        self._robot[self.grip.geom_ids] = True

    def rejection(self, poses: np.ndarray, apertures: np.ndarray) -> str:
        """Why the arm cannot follow the waypoints ``poses`` (n, 7) ("" if it can)."""
        grip, model, data = self.grip, self.scene.model, self.data
        q = grip.ik.home_q
        picks = sorted(set(range(0, len(poses), PATH_STRIDE)) | {len(poses) - 1})
        for i in picks:
            result = grip.ik.solve(poses[i], q)
            if not result.reached:
                return f"arm: path {result.reason}"
            q = result.q_rad
            grip.set_joint_angles(data, q, float(apertures[i]))
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
            for c in data.contact[: data.ncon]:
                g1, g2 = int(c.geom1), int(c.geom2)
                if c.dist < 0.0 and (self._is_link[g1] or self._is_link[g2]):
                    other = g2 if self._is_link[g1] else g1
                    if not self._robot[other]:
                        return f"arm: link hits {model.geom(other).name or other}"
        return ""


def _subset(bank: SpatialTrajectoryBank, keep: list[int], index_map: np.ndarray) -> SpatialTrajectoryBank:
    """The trajectories ``keep`` of ``bank``, their candidate indices mapped through ``index_map``."""
    k = np.array(keep, dtype=np.int64)
    return dataclasses.replace(
        bank,
        poses=bank.poses[k],
        velocities=bank.velocities[k],
        apertures=bank.apertures[k],
        lengths=bank.lengths[k],
        candidate_index=index_map[bank.candidate_index[k]],
        grasps=tuple(bank.grasps[i] for i in keep),
        schedules=tuple(bank.schedules[i] for i in keep) if bank.schedules else (),
    )


def plan_arm_assistance(
    scene: SpatialScene, grasps: Sequence[SpatialGraspCandidate], **options: Any
) -> SpatialAssistancePlan:
    """The floating plan for ``grasps`` on ``scene.grasp_scene`` (``options`` as for
    ``plan_spatial_assistance``), less what the arm of ``scene`` cannot reach or follow."""
    if not isinstance(scene, SpatialScene) or scene.robot is Robot.FLOATING:
        raise InvalidArgumentError("plan_arm_assistance needs a spatial scene with an arm (robot 'jaco')")
    grip = scene.gripper
    assert isinstance(grip, JacoIndex)
    cands = list(grasps)
    rejected: list[Rejection] = []
    reachable: list[int] = []
    for i, grasp in enumerate(cands):
        why = reach_rejection(grip, grasp)
        if why:
            rejected.append(Rejection(i, why))
        else:
            reachable.append(i)
    index_map = np.array(reachable, dtype=np.int64)
    # Near-duplicates are merged only among what the arm can follow: merged first, a candidate the
    # arm cannot follow would take its followable twins with it. The floating plan's indices are
    # then those of the reachable list, which ``index_map`` maps back.
    merge = _flag("merge", options.pop("merge", True))
    plan = plan_spatial_assistance(scene.grasp_scene, [cands[i] for i in reachable], merge=False, **options)
    rejected += [Rejection(int(index_map[r.candidate_index]), r.reason) for r in plan.rejections]
    checker = _PathChecker(scene)
    keep: list[int] = []
    bank = plan.bank
    for k in range(len(bank)):
        n = int(bank.lengths[k])
        why = checker.rejection(bank.poses[k, :n], bank.apertures[k, :n])
        if why:
            rejected.append(Rejection(int(index_map[bank.candidate_index[k]]), why))
        else:
            keep.append(k)
    if merge:
        kept = {id(g) for g in merge_spatial_near_duplicates([bank.grasps[k] for k in keep])}
        keep = [k for k in keep if id(bank.grasps[k]) in kept]
    rejected.sort(key=lambda r: r.candidate_index)
    return dataclasses.replace(plan, bank=_subset(bank, keep, index_map), rejections=tuple(rejected))


def rejection_counts(plan: SpatialAssistancePlan) -> dict[str, int]:
    """How many candidates each reason removed, the arm's reasons first (most frequent first)."""
    counts = Counter(r.reason for r in plan.rejections)
    return dict(sorted(counts.items(), key=lambda kv: (not kv[0].startswith("arm:"), -kv[1], kv[0])))
