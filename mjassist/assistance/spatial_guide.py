"""The approach guide in 3D: the planar virtual fixture (``guide``) on the selected candidate's
approach leg, with the corridor a cylinder of ``radius_m`` about the approach axis.

Inside the corridor, in proportion to the assistance weight: the motion across the axis (now a
(3,) vector perpendicular to it) is replaced by a feedback onto the axis, fading in from the
pre-grasp pose to all of it ``FULL_GUIDE_M`` before the grasp; the hand goes no deeper than the
grasp, and no deeper than the pre-grasp pose while its orientation is more than ``ALIGN_RAD``
off the grasp's. Pushed in past the pre-grasp pose, the hand gets the feedback across in full,
without the fade-in, and while more than ``LINE_UP_M`` off the axis it goes no deeper: a user
arriving on their own route enters the corridor from its side, and with the fade-in alone a pad
landed on the target's edge, 2-4 mm off the axis, a few cm before the grasp. (The planar guide
keeps the fade-in within ``LINE_UP_M``: this was chosen on the 3D development scenes, and the
plane was not re-evaluated with it.) Moving sideways or out still gets only the fade-in, so a
user may leave; backing out is never held back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.guide import (
    ALIGN_RAD,
    FULL_GUIDE_M,
    GUIDE_GAIN_PER_S,
    GUIDE_RADIUS_M,
    LINE_UP_M,
    MAX_DEPTH_M,
    ON_LINE_M,
)
from mjassist.assistance.spatial_intent import quat_angle_rad
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.checks import real as _real
from mjassist.grasping.spatial_grasps import approach_axis


@dataclass(frozen=True)
class SpatialApproachGuide:
    """Per candidate (m): the grasp position ``grasp_m`` (m, 3) and orientation ``quaternion``
    (m, 4), the unit ``axis`` (m, 3) the hand moves along to grasp, and ``depth_m`` (m,) how far
    the approach leg reaches back from the grasp; the corridor's ``radius_m``, the feedback's
    ``gain_per_s``."""

    grasp_m: FloatArray
    quaternion: FloatArray
    axis: FloatArray
    depth_m: FloatArray
    radius_m: float = GUIDE_RADIUS_M
    gain_per_s: float = GUIDE_GAIN_PER_S

    @classmethod
    def from_bank(
        cls,
        bank: SpatialTrajectoryBank,
        *,
        radius_m: float = GUIDE_RADIUS_M,
        gain_per_s: float = GUIDE_GAIN_PER_S,
    ) -> SpatialApproachGuide:
        """The guide of every trajectory in ``bank``: the corridor is each trajectory's trailing
        run of waypoints on its grasp's approach line, at most ``MAX_DEPTH_M`` long."""
        radius_m = _real("radius_m", radius_m, lo=0.0, lo_open=True)
        gain_per_s = _real("gain_per_s", gain_per_s, lo=0.0, lo_open=True)
        m = len(bank)
        poses = np.array([g.pose for g in bank.grasps]).reshape(m, 7)
        axis = approach_axis(poses).reshape(m, 3)
        depth = np.zeros(m)
        for k in range(m):
            offset = bank.positions[k, : bank.lengths[k]] - poses[k, :3]  # (n, 3)
            along = offset @ axis[k]
            across = np.linalg.norm(offset - along[:, None] * axis[k], axis=1)
            off_line = across > ON_LINE_M
            first = int(np.flatnonzero(off_line)[-1]) + 1 if off_line.any() else 0
            depth[k] = min(MAX_DEPTH_M, float(np.max(-along[first:], initial=0.0)))
        grasp, quat = np.ascontiguousarray(poses[:, :3]), np.ascontiguousarray(poses[:, 3:])
        for arr in (grasp, quat, axis, depth):
            arr.flags.writeable = False
        return cls(grasp, quat, axis, depth, radius_m, gain_per_s)

    def _along_across(self, pose: FloatArray, k: int) -> tuple[float, FloatArray]:
        """The TCP ``pose``'s (7,) offset from candidate ``k``'s grasp: along its approach (m,
        <= 0 before the grasp) and across it ((3,), m)."""
        offset = pose[:3] - self.grasp_m[k]
        s = float(offset @ self.axis[k])
        return s, offset - s * self.axis[k]

    def in_corridor(self, pose: FloatArray, k: int) -> bool:
        """Whether the TCP ``pose`` (7,) is inside candidate ``k``'s approach corridor."""
        s, e = self._along_across(pose, k)
        # sqrt(e . e) is np.linalg.norm's own formula, without its overhead: this runs every step
        return -float(self.depth_m[k]) - self.radius_m <= s and math.sqrt(float(e @ e)) <= self.radius_m

    def lined_up(self, pose: FloatArray, k: int, within_m: float) -> bool:
        """Whether the TCP ``pose`` (7,) is on candidate ``k``'s approach axis (at most ``LINE_UP_M``
        off it), no more than ``within_m`` (m) before the grasp."""
        s, e = self._along_across(pose, k)
        return -within_m <= s and float(e @ e) <= LINE_UP_M * LINE_UP_M

    def apply(self, pose: FloatArray, velocity: FloatArray, k: int, strength: float) -> FloatArray:
        """The (3,) velocity guided on candidate ``k``'s approach from the TCP ``pose`` (7,) and
        the (3,) ``velocity`` the arbitration chose; ``velocity`` itself outside the corridor or
        at ``strength`` <= 0 (clipped to at most 1)."""
        if strength <= 0.0:
            return velocity
        s, e = self._along_across(pose, k)
        a = self.axis[k]
        depth = float(self.depth_m[k])
        if not (-depth - self.radius_m <= s and math.sqrt(float(e @ e)) <= self.radius_m):
            return velocity
        alpha = min(1.0, strength)
        va = float(velocity @ a)
        vc = velocity - va * a
        across = (
            alpha * min(1.0, max(0.0, (s + depth) / (depth - FULL_GUIDE_M)))
            if depth > FULL_GUIDE_M
            else alpha
        )
        deepest = -self.gain_per_s * s
        hold = max(0.0, -self.gain_per_s * (s + depth))  # no deeper than the pre-grasp pose (or here)
        if va > 0.0 and s > -depth:  # pushed in past the pre-grasp pose: onto the axis in full
            across = alpha
            if float(e @ e) > LINE_UP_M * LINE_UP_M:
                deepest = min(deepest, hold)
        vc = vc + across * (-self.gain_per_s * e - vc)
        if float(quat_angle_rad(pose[3:], self.quaternion[k])) > ALIGN_RAD:
            deepest = min(deepest, hold)
        if va > deepest:
            va += alpha * (deepest - va)
        return va * a + vc
