"""The clearance guard: the assisted hand does not drive its open fingers into what was sensed.

In 3D clutter a position-only user's straight line to the grasp often runs the open hand (12 cm
across) into a neighbour: the planar world's trajectories go around, the user does not. The
guard sees only what a real system has, the sensed surface points (``SpatialFeatures.points``),
and the hand's own collision boxes (read from the model): each control step it predicts the hand
one step ahead at the commanded velocity, orientation and aperture, and if that pose has more
sensed points inside the boxes (grown by ``margin_m``) than the hand has now, it tries, in
order, the same speed turned up over the obstacle (the horizontal part kept, climbing at up to
the same speed), straight up, and standing still, and commands the first that does not add
points. A hand that is already among points (sensor noise at a grasp) may go on as long as it
does not take in more. The user's own input still drives the intent estimate, so the guard never
changes what the system believes the user means.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from mjassist.arrays import FloatArray
from mjassist.checks import finite_array
from mjassist.checks import real as _real
from mjassist.errors import InvalidArgumentError
from mjassist.hands.spatial import SpatialGripperIndex

DEFAULT_MARGIN_M = 0.004  # about the sensed features' spacing: a thin finger cannot slip between two


class HandBoxes:
    """The spatial gripper's colliding boxes in the TCP frame at any aperture: ``centre_m`` (b, 3)
    at aperture 0, ``side`` (b,) -1/0/+1 (left finger, hand, right finger: a finger's boxes move
    by side * aperture / 2 along x), ``rotation`` (b, 3, 3) box to TCP frame, ``half_m`` (b, 3);
    a sphere in the TCP frame holding them all at every aperture in range, ``hull_centre_m`` (3,)
    and ``hull_radius_m``."""

    def __init__(self, model: mujoco.MjModel, index: SpatialGripperIndex) -> None:
        data = mujoco.MjData(model)
        lo = index.aperture_range_m[0]
        index.set_pose(data, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], lo)
        mujoco.mj_kinematics(model, data)
        left, right = int(index.body_ids[1]), int(index.body_ids[2])
        centres, sides, rotations, halves = [], [], [], []
        for g in index.geom_ids:
            if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
                continue  # visual only
            if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
                raise InvalidArgumentError(f"the clearance guard models boxes only; geom {g} is not one")
            body = int(model.geom_bodyid[g])
            side = -1 if body == left else (1 if body == right else 0)
            centre = data.geom_xpos[g].copy()
            centre[0] -= side * lo / 2.0
            centres.append(centre)
            sides.append(side)
            rotations.append(data.geom_xmat[g].reshape(3, 3).copy())
            halves.append(model.geom_size[g].copy())
        self.centre_m, self.side = np.array(centres), np.array(sides, dtype=np.float64)
        self.rotation, self.half_m = np.array(rotations), np.array(halves)
        # Each box's half extent along the TCP axes (its rotated half sizes), for the quick reject.
        self._extent_m = np.einsum("bij,bj->bi", np.abs(self.rotation), self.half_m)
        # A sphere about every box at every aperture in the hand's range (a box's corners move
        # linearly with the aperture, so the range's ends bound them): its centre is that of their
        # bounding box, not the TCP, as the palm sits 6 cm up the fingers.
        signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T  # (8, 3)
        corners = []
        for aperture in index.aperture_range_m:
            centres = self.centre_m + np.outer(self.side * aperture / 2.0, [1.0, 0.0, 0.0])
            offsets = np.einsum("bij,bkj->bki", self.rotation, signs * self.half_m[:, None, :])  # (b, 8, 3)
            corners.append((centres[:, None, :] + offsets).reshape(-1, 3))
        every = np.concatenate(corners)
        self.hull_centre_m = (every.min(axis=0) + every.max(axis=0)) / 2.0
        self.hull_radius_m = float(np.max(np.linalg.norm(every - self.hull_centre_m, axis=1)))

    def inside(self, points_tcp: FloatArray, aperture_m: float, margin_m: float) -> int:
        """How many of ``points_tcp`` (n, 3), in the TCP frame, lie in any box grown by ``margin_m``
        with the fingers ``aperture_m`` apart."""
        centres = self.centre_m.copy()
        centres[:, 0] += self.side * aperture_m / 2.0
        # Most points near the hand lie outside the boxes' common bounding box: test it first.
        reach = self._extent_m + margin_m
        lo, hi = (centres - reach).min(axis=0), (centres + reach).max(axis=0)
        pts = points_tcp[np.all((points_tcp >= lo) & (points_tcp <= hi), axis=1)]
        if not len(pts):
            return 0
        # (k, b, 3): each remaining point in each box's frame
        local = np.einsum("bji,nbj->nbi", self.rotation, pts[:, None, :] - centres[None])
        hit = np.all(np.abs(local) <= self.half_m + margin_m, axis=2).any(axis=1)
        return int(hit.sum())


class ClearanceGuard:
    """The guard over ``points_m`` (n, 3) sensed surface points in the world (see the module)."""

    def __init__(
        self,
        points_m: FloatArray,
        boxes: HandBoxes,
        *,
        margin_m: float = DEFAULT_MARGIN_M,
    ) -> None:
        pts = finite_array("points_m", points_m, (None, 3), copy=True)
        self.margin_m = _real("margin_m", margin_m, 0.0, 0.05)
        self.boxes = boxes
        self.tree = cKDTree(pts) if len(pts) else None
        self.points = pts
        # a box grown by the margin along its three axes reaches sqrt(3) margins further at a corner
        self._radius = boxes.hull_radius_m + math.sqrt(3.0) * self.margin_m
        self._hull = boxes.hull_centre_m
        # (x, y, z, slack): where the hand's sphere was last clear of every point, and by how much
        # beyond ``_radius`` the nearest was: until its centre has moved that far from there,
        # nothing is within ``_radius`` of it (the triangle inequality), so a step needs no query.
        # A cache only: the guard's answers are the same with it, whichever assistant asks.
        self._free_at: tuple[float, float, float, float] | None = None

    def count(self, position: FloatArray, quat: FloatArray, aperture_m: float) -> int:
        """Sensed points inside the hand at TCP ``position`` (3,), orientation ``quat`` (4,)."""
        if self.tree is None:
            return 0
        R = _matrix(quat)
        near = self.tree.query_ball_point(position + R @ self._hull, self._radius)
        return self._count(self.points[near], position, R, aperture_m) if near else 0

    def _count(self, points: FloatArray, position: FloatArray, R: FloatArray, aperture_m: float) -> int:
        """``count`` over ``points`` (k, 3), a superset of the sensed points near the hand, with
        the TCP's rotation matrix ``R`` (3, 3)."""
        return self.boxes.inside((points - position) @ R, aperture_m, self.margin_m)

    def filter(
        self, pose: FloatArray, velocity: FloatArray, quat_next: FloatArray, aperture_m: float, dt_s: float
    ) -> FloatArray:
        """The (3,) velocity to command from the TCP ``pose`` (7,): ``velocity`` if the hand one
        step on (at ``quat_next``, ``aperture_m``) takes in no more sensed points than now, else
        the first of up-and-over, straight up and still that does not (still, if none)."""
        vx, vy, vz = velocity.tolist()
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed == 0.0 or self.tree is None:
            return velocity
        p = pose[:3]
        R_now, R_next = _matrix(pose[3:]), _matrix(quat_next)
        hull_now, hull_next = R_now @ self._hull, R_next @ self._hull
        centre = (p + hull_now).tolist()
        # Every pose this step may test (the step at ``quat_next``, at most ``speed`` fast) has its
        # sphere's centre within ``reach`` of ``centre``. Scalar math: this runs every step.
        reach = speed * dt_s + math.dist(hull_next.tolist(), hull_now.tolist())
        free = self._free_at
        if free is not None and math.dist(centre, free[:3]) + reach < free[3] - 1e-9:
            return velocity
        self._free_at = None
        near = self.tree.query_ball_point(centre, self._radius + reach)
        if not near:
            nearest = float(self.tree.query(centre)[0])
            self._free_at = (*centre, nearest - self._radius)
            return velocity
        points = self.points[near]
        now = self._count(points, p, R_now, aperture_m)
        if self._count(points, p + velocity * dt_s, R_next, aperture_m) <= now:
            return velocity
        horizontal = math.hypot(vx, vy)
        climb = math.sqrt(max(speed * speed - horizontal * horizontal * 0.5, 0.0))
        options = (
            np.array([vx * math.sqrt(0.5), vy * math.sqrt(0.5), max(vz, climb)]),
            np.array([0.0, 0.0, speed]),
        )
        for v in options:
            if self._count(points, p + v * dt_s, R_next, aperture_m) <= now:
                return v
        return np.zeros(3)


def _matrix(quat: FloatArray) -> FloatArray:
    """(3, 3) rotation matrix of the unit quaternion ``quat`` (4,) (MuJoCo's conversion)."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=np.float64))
    return R.reshape(3, 3)
