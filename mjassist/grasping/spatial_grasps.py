"""Spatial grasp candidates: what a grasp is in SE(3) and the gripper axes it implies.

A grasp is a TCP pose (7,) = (x, y, z, qw, qx, qy, qz) and the aperture (the pads' inner-face
distance) at which both pads touch the surface. In the TCP frame the pads close along x (the left
pad at -x) and the fingers point along -z, so in the world the closing axis is the rotation's
first column and the approach axis, the direction the hand moves in to reach the grasp, is minus
its third column. Outcomes of executing a candidate in physics are the planar world's
(``grasps.Outcome``, ``grasps.Verification``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.geometry.space import SE3
from mjassist.grasping.grasps import OPENING_MARGIN_M, Method, Verification
from mjassist.hands.spatial_hand import SpatialHand, shipped_spatial_hand


def closing_axis(pose: FloatArray) -> FloatArray:
    """(..., 3) unit world direction from the left pad to the right one, of TCP poses (..., 7)."""
    return se3.rotation_matrix(pose)[..., :, 0]


def approach_axis(pose: FloatArray) -> FloatArray:
    """(..., 3) unit world direction the fingers point in (the hand moves along it to grasp)."""
    return -se3.rotation_matrix(pose)[..., :, 2]


@dataclass(frozen=True)
class SpatialGraspCandidate:
    """One grasp. ``pose`` (7,) TCP pose in the world (m, unit quaternion w >= 0); ``aperture_m``
    the pads' inner-face distance with both pads touching; ``contacts`` (2, 3) left and right
    contact points in the world, m; ``score`` higher is better (log density for KDE, quality for
    antipodal); ``object_id`` the object the left pad would touch (evaluation only, -1 for none);
    ``hand`` the gripper the grasp is for: ``aperture_m`` must lie in its aperture range."""

    pose: FloatArray
    aperture_m: float
    contacts: FloatArray
    score: float
    method: Method
    object_id: int = -1
    verification: Verification | None = None
    hand: SpatialHand = field(default_factory=shipped_spatial_hand, repr=False)

    def __post_init__(self) -> None:
        pose = np.asarray(self.pose, dtype=np.float64)
        if pose.shape != (7,) or not np.all(np.isfinite(pose)) or abs(np.linalg.norm(pose[3:]) - 1.0) > 1e-6:
            raise InvalidArgumentError(
                "pose must be 7 finite numbers (x, y, z, qw, qx, qy, qz) with a unit quaternion; "
                f"got {self.pose!r}"
            )
        object.__setattr__(self, "pose", SE3.normalize(pose))
        contacts = np.asarray(self.contacts, dtype=np.float64)
        if contacts.shape != (2, 3) or not np.all(np.isfinite(contacts)):
            raise InvalidArgumentError(
                f"contacts must be finite with shape (2, 3); got {np.shape(self.contacts)}"
            )
        object.__setattr__(self, "contacts", contacts)
        if not isinstance(self.hand, SpatialHand):
            raise InvalidTypeError(f"hand must be a SpatialHand; got {type(self.hand).__name__}")
        lo, hi = self.hand.aperture_range_m
        if not lo <= self.aperture_m <= hi:
            raise InvalidArgumentError(f"aperture_m must be in [{lo}, {hi}] m; got {self.aperture_m}")

    @property
    def open_aperture_m(self) -> float:
        """The aperture to approach with: each pad ``OPENING_MARGIN_M`` off its contact, at most the
        hand's widest."""
        return min(self.aperture_m + 2.0 * OPENING_MARGIN_M, self.hand.max_aperture_m)

    @property
    def closing_axis(self) -> FloatArray:
        """(3,) unit world direction from the left pad to the right one."""
        return closing_axis(self.pose)

    @property
    def approach_axis(self) -> FloatArray:
        """(3,) unit world direction the fingers point in."""
        return approach_axis(self.pose)

    def pregrasp_pose(self, distance_m: float) -> FloatArray:
        """(7,) the TCP pose ``distance_m`` back along the approach axis."""
        out = np.array(self.pose)
        out[:3] -= distance_m * self.approach_axis
        return out

    def with_verification(self, verification: Verification) -> SpatialGraspCandidate:
        return dataclasses.replace(self, verification=verification)

    def to_dict(self) -> dict[str, object]:
        """The candidates.json record: position and quaternion (w, x, y, z) apart."""
        v = self.verification
        return {
            "position_m": [float(x) for x in self.pose[:3]],
            "quaternion_wxyz": [float(x) for x in self.pose[3:]],
            "aperture_m": self.aperture_m,
            "contacts": self.contacts.tolist(),
            "score": self.score,
            "method": self.method.value,
            "object_id": self.object_id,
            "verification": None if v is None else v.to_dict(),
        }
