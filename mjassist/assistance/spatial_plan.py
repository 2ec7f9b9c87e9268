"""Everything the spatial assistant needs for one reach, planned at once: SE(3) trajectories to
every candidate and the LTV-LQR gain table they share (the planar ``plan``, in space).

The gains are the planar ones: with state = TCP position (3), control = linear velocity (3) and
costs diagonal and equal per axis, the Riccati equation splits per axis into the same scalar
equation as in the plane, so ``solve_gains`` serves both worlds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.lqr import PAPER_SCHEDULE, CostSchedule, GainTable, solve_gains
from mjassist.assistance.plan import MERGE_DEPTH_M, MERGE_DISTANCE_M
from mjassist.assistance.spatial_assist import SpatialAssistant
from mjassist.assistance.spatial_clearance import ClearanceGuard, HandBoxes
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank, plan_spatial_trajectories
from mjassist.assistance.trajectory import CONTROL_DT_S, REACH_SPEED_M_S, Rejection
from mjassist.checks import flag as _flag
from mjassist.errors import InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate, approach_axis
from mjassist.names import Mode
from mjassist.scene.spatial_scene import SpatialScene

FLIP_Z = np.array([0.0, 0.0, 0.0, 1.0])  # (w, x, y, z): pi about the TCP's own z (approach) axis
# Across the approach line, three times the plane's 1 cm and as far as along it: in space a keypad
# user steers two axes across it, each in 4 mm steps and 45 degree sectors, perceiving with
# 1.5-3 mm noise, and candidates on one object 1-3 cm apart (a pinch across a box's face seated a
# little higher or lower, and further along it) competed for the intent in most development
# scenes, the assistant closing on the neighbour of the one the user meant: at 1 cm most reaches,
# at 2 cm still the path-planning user's that descend past a shallower grasp 2.6-2.7 cm aside to a
# deeper one. Within the evaluation's 1 cm tolerance of each other they are one grasp; beyond it,
# the user cannot tell them apart by moving until the hand is there.
SPATIAL_MERGE_DISTANCE_M = 3.0 * MERGE_DISTANCE_M
# No bound on the approach axes' angle, unlike the plane's 45 degrees: two grasps whose positions
# are this close on one object end where a position-only user cannot tell them apart, however
# they are turned, and the system sets the orientation. With the plane's bound, a user's reach on
# the development scenes was contested by grasps of one object approached 45-100 degrees apart,
# the assistant settling on one the user did not mean and closing 1.5-8 cm from it.
SPATIAL_MERGE_ANGLE_RAD = math.pi


@dataclass(frozen=True)
class SpatialAssistancePlan:
    """``bank`` of SE(3) reach trajectories, their shared ``gains``, and the candidates left out
    (``rejections``)."""

    bank: SpatialTrajectoryBank
    gains: GainTable
    rejections: tuple[Rejection, ...]
    clearance: ClearanceGuard | None = None

    def assistant(
        self, mode: Mode | str = Mode.GREEDY, *, clearance: bool = True, **options: Any
    ) -> SpatialAssistant:
        """A ``SpatialAssistant`` on this plan, with the plan's clearance guard unless
        ``clearance`` is False; with a ``schedule`` other than the plan's, its gains are solved for
        that schedule instead of shared."""
        schedule = options.get("schedule")
        gains = self.gains if schedule is None or schedule == self.gains.schedule else None
        guard = self.clearance if _flag("clearance", clearance) else None
        return SpatialAssistant(self.bank, mode, gains=gains, clearance=guard, **options)

    @property
    def objects(self) -> list[int]:
        """Ids of the objects with at least one planned grasp, ascending."""
        return sorted({g.object_id for g in self.bank.grasps} - {-1})

    def best_candidate_of(self, object_id: int) -> int:
        """Index in the bank of the best-ranked candidate on ``object_id`` (-1 if none)."""
        return next((k for k, g in enumerate(self.bank.grasps) if g.object_id == object_id), -1)


def nearer_twin(grasp: SpatialGraspCandidate, quat_from: FloatArray) -> SpatialGraspCandidate:
    """``grasp``, or the same grasp turned by pi about its approach axis (the pads swapped) if
    that rotation is nearer ``quat_from`` (4,): the two are one grasp of a parallel gripper, and
    the hand should not turn half a turn to tell them apart."""
    flipped = se3.quat_multiply(grasp.pose[3:], FLIP_Z)
    if abs(float(flipped @ quat_from)) <= abs(float(grasp.pose[3:] @ quat_from)):
        return grasp
    return dataclasses.replace(
        grasp, pose=np.concatenate([grasp.pose[:3], flipped]), contacts=grasp.contacts[::-1].copy()
    )


def merge_spatial_near_duplicates(
    grasps: Sequence[SpatialGraspCandidate],
    *,
    distance_m: float = SPATIAL_MERGE_DISTANCE_M,
    angle_rad: float = SPATIAL_MERGE_ANGLE_RAD,
    depth_m: float = MERGE_DEPTH_M,
) -> list[SpatialGraspCandidate]:
    """``grasps`` (best first) without those on the same object as a better-ranked one that
    lies, in its approach frame, within ``distance_m`` (``SPATIAL_MERGE_DISTANCE_M``, 3 cm) across
    its approach axis and ``depth_m`` (3 cm) along it, and whose approach axis is within
    ``angle_rad`` of theirs (default pi: any): the user drives only the position and cannot tell
    them apart (the planar ``merge_near_duplicates``). Unlike the plane's, the test leaves out the
    turn about the approach axis and, by default, the approach itself: two grasps that differ
    only in them (a box pinched across its length or its width, from above or from the side)
    end at one place, so no motion of the user's can say which is meant, and the system sets the
    orientation."""
    kept: list[SpatialGraspCandidate] = []
    along_m = max(depth_m, distance_m)
    # pi admits every pair, even a dot product rounded just below -1
    min_cos = math.cos(angle_rad) if angle_rad < math.pi else -math.inf
    for g in grasps:
        duplicate = False
        for k in kept:
            if k.object_id != g.object_id:
                continue
            offset = g.pose[:3] - k.pose[:3]
            axis = approach_axis(k.pose)
            along = float(offset @ axis)
            across = float(np.linalg.norm(offset - along * axis))
            if (
                abs(along) <= along_m
                and across <= distance_m
                and float(axis @ approach_axis(g.pose)) >= min_cos
            ):
                duplicate = True
                break
        if not duplicate:
            kept.append(g)
    return kept


def plan_spatial_assistance(
    scene: SpatialScene,
    grasps: Sequence[SpatialGraspCandidate],
    *,
    merge: bool = True,
    schedule: CostSchedule = PAPER_SCHEDULE,
    start_pose: FloatArray | None = None,
    start_aperture_m: float | None = None,
    speed_m_s: float = REACH_SPEED_M_S,
    dt_s: float = CONTROL_DT_S,
    obstacles_m: FloatArray | None = None,
) -> SpatialAssistancePlan:
    """Trajectories from the gripper's pose (default: the scene's settled state) to every grasp
    (each as the twin nearer the start orientation, ``nearer_twin``; near-duplicates merged into
    the best-ranked unless ``merge`` is False) and the gains for ``schedule``; with
    ``obstacles_m`` (n, 3), the sensed surface points, the clearance guard over them."""
    if not isinstance(scene, SpatialScene):
        raise InvalidTypeError(f"scene must be a SpatialScene; got {type(scene).__name__}")
    cands = list(grasps)
    for i, c in enumerate(cands):
        if not isinstance(c, SpatialGraspCandidate):
            raise InvalidTypeError(f"grasps[{i}] must be a SpatialGraspCandidate; got {type(c).__name__}")
    start = scene.floating.tcp_pose(scene.new_data()) if start_pose is None else np.asarray(start_pose, float)
    if start.shape == (7,):
        cands = [nearer_twin(c, start[3:]) for c in cands]
    bank, rejections = plan_spatial_trajectories(
        scene,
        merge_spatial_near_duplicates(cands) if merge else cands,
        start_pose=start_pose,
        start_aperture_m=start_aperture_m,
        speed_m_s=speed_m_s,
        dt_s=dt_s,
    )
    guard = None
    if obstacles_m is not None:
        guard = ClearanceGuard(obstacles_m, HandBoxes(scene.model, scene.floating))
    return SpatialAssistancePlan(bank, solve_gains(schedule, dt_s, bank.poses.shape[1]), rejections, guard)
