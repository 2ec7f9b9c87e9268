"""The clearance guard in the plane: the assisted hand does not drive its open fingers into what
was sensed, as the spatial world's guard (``spatial_clearance``) does in 3D.

A keypad user's straight line to a grasp can run the open hand through a neighbour on the way
(development scene 7: the path to one box's grasp knocks the box beside it over, and the hand
then blocks above its grasp until the timeout). The guard sees only the sensed surface points
(``SurfaceFeatures.p``) and the hand's collision geometry (``Hand``: two fingertip discs, the
finger rods and the palm in the x-z plane). Each control step it predicts the hand one step
ahead at the commanded velocity, orientation and aperture; if that pose has more sensed points
inside the geometry (grown by ``margin_m``) than the hand has now, it tries, in order, the same
speed turned up over the obstacle (the horizontal part kept, climbing at up to the same speed),
straight up, and standing still, and commands the first that takes in no more points. The
user's own input still drives the intent estimate: the guard never changes what the system
believes the user means.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from mjassist.arrays import FloatArray
from mjassist.checks import finite_array
from mjassist.checks import real as _real
from mjassist.errors import InvalidTypeError
from mjassist.geometry import se2
from mjassist.hands.hand import Hand

DEFAULT_MARGIN_M = 0.003  # the range scan's point spacing on a face at the workspace's distance


class ClearanceGuard:
    """The guard over ``points_xz`` (n, 2) sensed surface points (world x, z; m) for ``hand``."""

    def __init__(self, points_xz: FloatArray, hand: Hand, *, margin_m: float = DEFAULT_MARGIN_M) -> None:
        pts = finite_array("points_xz", points_xz, (None, 2), copy=True)
        if not isinstance(hand, Hand):
            raise InvalidTypeError(f"hand must be a Hand; got {type(hand).__name__}")
        self.margin_m = _real("margin_m", margin_m, 0.0, 0.05)
        self.hand = hand
        self.points = pts
        self.tree = cKDTree(pts) if len(pts) else None
        self._radius = hand.reach_m + self.margin_m

    def count(self, pose: FloatArray, aperture_m: float) -> int:
        """Sensed points inside the hand at TCP ``pose`` (3,) (x, z m, theta rad) with the
        fingertip centres ``aperture_m`` apart."""
        if self.tree is None:
            return 0
        near = self.tree.query_ball_point(np.asarray(pose[:2], float), self._radius)
        return self._count(self.points[near], pose, aperture_m) if near else 0

    def _count(self, points: FloatArray, pose: FloatArray, aperture_m: float) -> int:
        if not len(points):
            return 0
        local = se2.transform_points(se2.inverse(pose), points)  # (k, 2) in the TCP frame
        x, z = local[:, 0], local[:, 1]
        h, m = self.hand, self.margin_m
        half = 0.5 * aperture_m
        inside = np.zeros(len(local), bool)
        for side in (-1.0, 1.0):
            dx = x - side * half
            inside |= dx * dx + z * z <= (h.fingertip_radius_m + m) ** 2
            if h.finger_rod_radius_m is not None and h.finger_rod_length_m is not None:
                dz = z - np.clip(z, 0.0, h.finger_rod_length_m)  # to the rod's axis segment
                inside |= dx * dx + dz * dz <= (h.finger_rod_radius_m + m) ** 2
        w = h.palm_half_extents_m[0] + m
        inside |= (np.abs(x) <= w) & (z >= h.palm_bottom_m - m) & (z <= h.palm_top_m + m)
        return int(inside.sum())

    def filter(
        self, pose: FloatArray, velocity: FloatArray, theta_next_rad: float, aperture_m: float, dt_s: float
    ) -> FloatArray:
        """The (2,) velocity (m/s) to command from TCP ``pose`` (3,): ``velocity`` if the hand
        one step on (turned to ``theta_next_rad``) takes in no more sensed points than now, else
        the first of up-and-over, straight up and still that does not (still, if none)."""
        vx, vz = velocity.tolist()
        speed = math.hypot(vx, vz)
        if speed == 0.0 or self.tree is None:
            return velocity
        reach = speed * dt_s
        p = np.asarray(pose[:2], float)
        if float(self.tree.query(p)[0]) > self._radius + reach:
            return velocity
        points = self.points[self.tree.query_ball_point(p, self._radius + reach)]
        now = self._count(points, pose, aperture_m)

        def clear(v: FloatArray) -> bool:
            ahead = np.array([p[0] + v[0] * dt_s, p[1] + v[1] * dt_s, theta_next_rad])
            return self._count(points, ahead, aperture_m) <= now

        if clear(velocity):
            return velocity
        climb = math.sqrt(max(speed * speed - 0.5 * vx * vx, 0.0))
        for v in (np.array([vx * math.sqrt(0.5), max(vz, climb)]), np.array([0.0, speed])):
            if clear(v):
                return v
        return np.zeros(2)
