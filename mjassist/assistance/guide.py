"""The approach guide: a virtual fixture on the selected candidate's approach leg.

Near the grasp the paper's LQR pull (K ~ 1-1.6 /s) is weak beside the user's 0.1 m/s: a diagonal
key or a straight-down press on a tilted approach slides the open fingers sideways into the
neighbours, and a late release (a person's reaction time, 0.2-0.3 s) carries the hand 2-3 cm past
the grasp, onto whatever lies deeper on the same line. Inside the approach corridor (the leg from
the pre-grasp pose to the grasp, ``radius_m`` either side of it) the guide therefore, in proportion
to the assistance weight ``strength`` in [0, 1]:

- replaces the motion across the approach axis by a feedback onto the axis (``gain_per_s``),
  fading in from nothing at the pre-grasp pose to all of it ``FULL_GUIDE_M`` before the grasp, so
  that the user may still line the hand up at the pre-grasp pose (and leave sideways from there);
- lets the hand go no deeper than the grasp, slowing within its last ``speed / gain_per_s``,
  and no deeper than the pre-grasp pose (or where it is, if deeper) while the hand is turned
  more than ``ALIGN_RAD`` off the grasp's orientation (a hand still turning, after the intent
  changed between two grasps of one object, would land its fingers on the object's top);
- lines the hand up first when the user pushes in past the pre-grasp pose while more than
  ``LINE_UP_M`` off the axis: the feedback across acts in full and the hand goes no deeper (as
  for the turn) until it is back within ``LINE_UP_M`` (a user coming straight down onto a tilted
  approach would otherwise enter the corridor from its side and land a finger on the target's
  edge). Moving out or sideways is not lined up: the fade-in still lets a user leave.

``line_goes_on`` marks the grasps with another one further in on their approach line: there the
assistant does not take a push on along the approach as confirming the grasp (it may mean the
deeper one); releasing the keys still does.

Backing out along the axis is never held back, and the intent estimate still reads the user's own
input, so a user who means another grasp is let go as before (pull away, or back out and leave).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjassist.arrays import BoolArray, FloatArray
from mjassist.assistance.trajectory import TrajectoryBank
from mjassist.checks import real as _real
from mjassist.geometry.se2 import angle_difference
from mjassist.geometry.space import SE2
from mjassist.grasping.grasps import approach_axis

GUIDE_RADIUS_M = 0.02  # the corridor's half-width: a key's 4 mm step per control tick, five times over
GUIDE_GAIN_PER_S = 8.0  # as the homing: 0.1 m/s stops within 12 mm; lateral 5 mm -> 1.5 mm in 0.15 s
ALIGN_RAD = np.deg2rad(10.0)  # twice the assistant's close tolerance: the turn is nearly done
FULL_GUIDE_M = 0.02  # from here to the grasp the fingers are among the neighbours: fully guided
# Pushed in further off the axis than a key's step per tick, the open fingers land on the target's
# edge before the fade-in has lined them up (a user coming straight down onto a tilted approach).
LINE_UP_M = 0.004
MAX_DEPTH_M = 0.1  # a reach that starts straight above its grasp: the guide still acts near it only
ON_LINE_M = 1e-6  # a waypoint this close to the approach line belongs to the approach leg


@dataclass(frozen=True)
class ApproachGuide:
    """Per candidate (m of them): the grasp position ``grasp_xz`` (m, 2) m and orientation
    ``theta_rad`` (m,), the unit ``axis`` (m, 2) the hand moves along to grasp, the unit
    ``across`` (m, 2) it, and ``depth_m`` (m,) how far the approach leg reaches back from the
    grasp; the corridor's ``radius_m`` and the feedback's ``gain_per_s``."""

    grasp_xz: FloatArray
    theta_rad: FloatArray
    axis: FloatArray
    across: FloatArray
    depth_m: FloatArray
    radius_m: float = GUIDE_RADIUS_M
    gain_per_s: float = GUIDE_GAIN_PER_S

    @classmethod
    def from_bank(
        cls, bank: TrajectoryBank, *, radius_m: float = GUIDE_RADIUS_M, gain_per_s: float = GUIDE_GAIN_PER_S
    ) -> ApproachGuide:
        """The guide for every trajectory of ``bank``; the corridor is each trajectory's trailing
        run of waypoints on its grasp's approach line (the approach leg), at most ``MAX_DEPTH_M``."""
        radius_m = _real("radius_m", radius_m, lo=0.0, lo_open=True)
        gain_per_s = _real("gain_per_s", gain_per_s, lo=0.0, lo_open=True)
        m = len(bank)
        grasp_xz = np.array([SE2.translation(g.pose) for g in bank.grasps]).reshape(m, 2)
        theta = np.array([SE2.angle(g.pose) for g in bank.grasps]).reshape(m)
        axis = approach_axis(theta).reshape(m, 2)
        across = np.stack([-axis[:, 1], axis[:, 0]], -1)
        depth = np.zeros(m)
        for k in range(m):
            offset = SE2.translation(bank.states[k, : bank.lengths[k]]) - grasp_xz[k]  # (n, 2)
            off_line = np.abs(offset @ across[k]) > ON_LINE_M
            # The last waypoint off the line ends the transit; everything after it is the leg.
            first = int(np.flatnonzero(off_line)[-1]) + 1 if off_line.any() else 0
            depth[k] = min(MAX_DEPTH_M, float(np.max(-(offset[first:] @ axis[k]), initial=0.0)))
        for arr in (grasp_xz, theta, axis, across, depth):
            arr.flags.writeable = False
        return cls(grasp_xz, theta, axis, across, depth, radius_m, gain_per_s)

    def line_goes_on(self) -> BoolArray:
        """(m,) whether another candidate's grasp lies further in along each candidate's approach
        line (past its grasp, within the corridor's radius of the line): pushing on at such a
        grasp may mean the deeper one."""
        d = self.grasp_xz[None, :, :] - self.grasp_xz[:, None, :]  # (m, m, 2): grasp j from grasp k
        along = np.einsum("kjd,kd->kj", d, self.axis)
        across = np.abs(np.einsum("kjd,kd->kj", d, self.across))
        return np.asarray(np.any((along > 0.0) & (across <= self.radius_m), axis=1))

    def _offset(self, pose: FloatArray, k: int) -> tuple[float, float]:
        """The hand's offset from candidate ``k``'s grasp: along the approach (<= 0 before the
        grasp) and across it, m."""
        dx, dz = float(pose[0]) - float(self.grasp_xz[k, 0]), float(pose[1]) - float(self.grasp_xz[k, 1])
        ax, az = self.axis[k].tolist()
        cx, cz = self.across[k].tolist()
        return dx * ax + dz * az, dx * cx + dz * cz

    def _inside(self, s: float, e: float, k: int) -> bool:
        return -float(self.depth_m[k]) - self.radius_m <= s and abs(e) <= self.radius_m

    def in_corridor(self, pose: FloatArray, k: int) -> bool:
        """Whether the hand at ``pose`` (3,) is inside candidate ``k``'s approach corridor."""
        return self._inside(*self._offset(pose, k), k)

    def apply(self, pose: FloatArray, velocity: FloatArray, k: int, strength: float) -> FloatArray:
        """The (2,) velocity (m/s) guided on candidate ``k``'s approach from the hand's ``pose``
        (3,) (x, z m, theta rad) and the (2,) ``velocity`` the arbitration chose; ``velocity``
        itself (the same array) outside the corridor or at ``strength`` <= 0 (clipped to at most 1)."""
        if strength <= 0.0:
            return velocity
        theta = float(pose[2])
        ax, az = self.axis[k].tolist()
        cx, cz = self.across[k].tolist()
        s, e = self._offset(pose, k)
        depth = float(self.depth_m[k])
        if not self._inside(s, e, k):
            return velocity
        alpha = min(1.0, strength)
        vx, vz = velocity.tolist()
        va, vc = vx * ax + vz * az, vx * cx + vz * cz
        if depth > FULL_GUIDE_M:
            across = alpha * min(1.0, max(0.0, (s + depth) / (depth - FULL_GUIDE_M)))
        else:
            across = alpha
        deepest = -self.gain_per_s * s  # the fastest the hand may still go in (negative past the grasp)
        hold = max(0.0, -self.gain_per_s * (s + depth))  # no deeper than the pre-grasp pose (or here)
        if va > 0.0 and abs(e) > LINE_UP_M and s > -depth:  # pushed in off the axis, past the pre-grasp
            across, deepest = alpha, min(deepest, hold)
        vc += across * (-self.gain_per_s * e - vc)
        if abs(float(angle_difference(theta, self.theta_rad[k]))) > ALIGN_RAD:
            deepest = min(deepest, hold)  # held, not pushed back
        if va > deepest:
            va += alpha * (deepest - va)
        return np.array([va * ax + vc * cx, va * az + vc * cz])
