"""Grasp candidates: what a grasp is, the gripper geometry it implies, and the filters every
grasp generator shares (approach prior, collision check in MuJoCo, near-duplicate suppression).

A grasp is a TCP pose (x, z, theta) and the aperture at which both fingertips touch the surface.
At theta = 0 the fingers point down (-z) and close along +x (left fingertip at TCP-local -x), so
in the world the closing axis is (cos theta, sin theta) and the approach axis, the direction the
hand moves in to reach the grasp, is (sin theta, -cos theta).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import StrEnum

import mujoco
import numpy as np

from mjassist.arrays import BoolArray, FloatArray, IntArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import plane, se2
from mjassist.geometry.space import SE2
from mjassist.hands.hand import Hand, shipped_hand
from mjassist.scene.scene import Scene

OPENING_MARGIN_M = 0.004  # each finger stands this far off its contact before closing
PENETRATION_TOLERANCE_M = 1e-3
SWEEP_STEP_M = 5e-3  # approach sweeps check the open hand every 5 mm
DEFAULT_MAX_TILT_RAD = np.deg2rad(60.0)  # approach prior: the hand comes from above


class Method(StrEnum):
    """How a candidate was generated."""

    KDE = "kde"  # the paper's contact model and query density
    ANTIPODAL = "antipodal"  # the classic friction-cone pair sampler (baseline)


class Outcome(StrEnum):
    """Result of executing a candidate in physics (see ``verify``)."""

    VERIFIED = "verified"
    COLLISION_ON_APPROACH = "collision_on_approach"  # hit something before reaching the grasp
    NO_CONTACT = "no_contact"  # closed without both fingers on one object
    SLIPPED = "slipped"  # held at first, but the object did not rise with the hand
    DROPPED = "dropped"  # lifted, then lost during the hold (spatial_verify)
    UNSTABLE = "unstable"  # the simulation diverged


@dataclass(frozen=True)
class Verification:
    """What happened when a candidate was executed: ``object_id`` is the object both fingers
    held (-1 if none); ``lift_m`` how far that object rose, m."""

    outcome: Outcome
    object_id: int
    lift_m: float
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.outcome is Outcome.VERIFIED

    def to_dict(self) -> dict[str, object]:
        """The candidates.json record of a verification (both worlds)."""
        return {
            "outcome": self.outcome.value,
            "object_id": self.object_id,
            "lift_m": self.lift_m,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class GraspCandidate:
    """One grasp. ``pose`` (3,) TCP (x, z, theta) in the world, m and rad; ``aperture_m`` the
    fingertip-centre distance with both tips touching; ``contacts`` (2, 2) left and right contact
    points (x, z), m; ``score`` higher is better (log density for KDE, quality for antipodal);
    ``object_id`` the object the left fingertip would touch (evaluation only, -1 for none);
    ``hand`` the gripper the grasp is for (the scene's, where candidates are generated; the
    shipped gripper's by default): ``aperture_m`` must lie in its aperture range."""

    pose: FloatArray
    aperture_m: float
    contacts: FloatArray
    score: float
    method: Method
    object_id: int = -1
    verification: Verification | None = None
    hand: Hand = field(default_factory=shipped_hand, repr=False)

    def __post_init__(self) -> None:
        if np.shape(self.pose) != (3,) or not np.all(np.isfinite(self.pose)):
            raise InvalidArgumentError(f"pose must be 3 finite numbers (x, z, theta); got {self.pose!r}")
        if np.shape(self.contacts) != (2, 2):
            raise InvalidArgumentError(f"contacts must have shape (2, 2); got {np.shape(self.contacts)}")
        if not isinstance(self.hand, Hand):
            raise InvalidTypeError(f"hand must be a Hand; got {type(self.hand).__name__}")
        lo, hi = self.hand.aperture_range_m
        if not lo <= self.aperture_m <= hi:
            raise InvalidArgumentError(f"aperture_m must be in [{lo}, {hi}] m; got {self.aperture_m}")

    @property
    def open_aperture_m(self) -> float:
        """The aperture to approach with: each finger ``OPENING_MARGIN_M`` off its contact, at most
        the hand's widest."""
        return min(self.aperture_m + 2.0 * OPENING_MARGIN_M, self.hand.max_aperture_m)

    def pregrasp_pose(self, distance_m: float) -> FloatArray:
        """(3,) the TCP pose ``distance_m`` back along the approach axis."""
        return SE2.with_translation(
            self.pose, SE2.translation(self.pose) - distance_m * approach_axis(SE2.angle(self.pose))
        )

    def with_verification(self, verification: Verification) -> GraspCandidate:
        return dataclasses.replace(self, verification=verification)

    def to_dict(self) -> dict[str, object]:
        v = self.verification
        return {
            "pose": [float(x) for x in self.pose],
            "aperture_m": self.aperture_m,
            "contacts": self.contacts.tolist(),
            "score": self.score,
            "method": self.method.value,
            "object_id": self.object_id,
            "verification": None if v is None else v.to_dict(),
        }


def closing_axis(theta: FloatArray | float) -> FloatArray:
    """(..., 2) unit world direction from the left fingertip to the right one."""
    theta = np.asarray(theta, float)
    return np.stack([np.cos(theta), np.sin(theta)], -1)


def approach_axis(theta: FloatArray | float) -> FloatArray:
    """(..., 2) unit world direction the fingers point in (the hand moves along it to grasp)."""
    theta = np.asarray(theta, float)
    return np.stack([np.sin(theta), -np.cos(theta)], -1)


def fingertip_centres(pose: FloatArray, aperture_m: FloatArray | float) -> FloatArray:
    """(..., 2, 2) world (x, z) of the left and right fingertip centres for TCP ``pose`` (..., 3)."""
    pose = np.asarray(pose, float)
    half = 0.5 * np.asarray(aperture_m, float)[..., None]
    c = closing_axis(SE2.angle(pose))
    xz = SE2.translation(pose)
    return np.stack([xz - half * c, xz + half * c], -2)


def tilt_ok(theta: FloatArray, max_tilt_rad: float) -> BoolArray:
    """The approach prior: the fingers point no more than ``max_tilt_rad`` away from straight down.

    The contact model has no notion of up; without this most samples come from below or the
    side and die in the (costlier) collision check against the floor and neighbours."""
    return np.abs(se2.angle_difference(theta, 0.0)) <= max_tilt_rad


class CollisionChecker:
    """Checks gripper poses against a scene with MuJoCo's collision on a private ``MjData``.

    The objects stay at the scene's settled state; only the gripper's joints are set.
    """

    def __init__(self, scene: Scene, *, tolerance_m: float = PENETRATION_TOLERANCE_M) -> None:
        self.scene = scene
        self.tolerance_m = tolerance_m
        self._data = scene.new_data()
        self._is_gripper = np.zeros(scene.model.ngeom, bool)
        self._is_gripper[scene.gripper.geom_ids] = True

    def penetration_m(self, pose: FloatArray, aperture_m: float) -> float:
        """Deepest penetration (>= 0, m) of a gripper geom into anything else at this pose."""
        data = self._data
        self.scene.gripper.set_pose(data, np.asarray(pose, float), aperture_m)
        mujoco.mj_fwdPosition(self.scene.model, data)
        n = data.ncon
        if n == 0:
            return 0.0
        g1, g2 = data.contact.geom1[:n], data.contact.geom2[:n]
        mine = self._is_gripper[g1] != self._is_gripper[g2]
        if not mine.any():
            return 0.0
        return float(max(0.0, -data.contact.dist[:n][mine].min()))

    def first_collision(
        self, pose: FloatArray, aperture_m: float, distance_m: float, *, step_m: float = SWEEP_STEP_M
    ) -> tuple[float, float] | None:
        """Sweep the open hand from ``distance_m`` back along the approach axis in to ``pose``
        (3,); return (distance travelled from the pre-grasp pose m, penetration m) of the first
        pose that penetrates beyond tolerance, or None. The grasp pose and the pre-grasp pose,
        where collisions are likeliest, are checked first."""
        pose = np.asarray(pose, float)
        n = max(2, int(np.ceil(distance_m / step_m)) + 1)
        travelled = np.linspace(0.0, distance_m, n)
        axis = np.append(approach_axis(SE2.angle(pose)), 0.0)
        for s in (travelled[-1], travelled[0], *travelled[1:-1]):
            depth = self.penetration_m(pose - (distance_m - s) * axis, aperture_m)
            if depth > self.tolerance_m:
                return float(s), depth
        return None

    def collides(self, poses: FloatArray, apertures_m: FloatArray) -> BoolArray:
        """(m,) whether each gripper pose (m, 3) at aperture (m,) penetrates beyond tolerance."""
        poses = np.asarray(poses, float).reshape(-1, 3)
        apertures_m = np.broadcast_to(np.asarray(apertures_m, float), len(poses))
        return np.array(
            [self.penetration_m(p, a) > self.tolerance_m for p, a in zip(poses, apertures_m, strict=True)],
            dtype=bool,
        )


def suppress_duplicates(
    poses: FloatArray,
    scores: FloatArray,
    *,
    min_distance_m: float = 0.01,
    min_angle_rad: float = np.deg2rad(15.0),
    max_keep: int | None = None,
) -> IntArray:
    """Greedy non-maximum suppression: indices of ``poses`` (m, 3), best ``scores`` first, such
    that no two kept poses are within both ``min_distance_m`` and ``min_angle_rad``."""
    poses = np.asarray(poses, float).reshape(-1, 3)
    order = np.argsort(-np.asarray(scores, float), kind="stable")
    p = poses[order]
    near = np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1) < min_distance_m
    near &= SE2.rotation_distance(p[:, None], p[None, :]) < min_angle_rad
    alive = np.ones(len(p), bool)
    keep: list[int] = []
    for i in range(len(p)):
        if not alive[i]:
            continue
        keep.append(i)
        if max_keep is not None and len(keep) >= max_keep:
            break
        alive &= ~near[i]
    return order[np.array(keep, dtype=np.int64)]


def label_object(scene: Scene, data: mujoco.MjData, pose: FloatArray, aperture_m: float) -> int:
    """The object the left fingertip meets when it closes from ``pose``: a MuJoCo ray from its
    centre along the closing axis, through the objects' geoms only (-1 if it meets none)."""
    from mjassist.scene.objects import OBJECT_GROUP

    left = fingertip_centres(pose, aperture_m)[0]
    c = closing_axis(SE2.angle(pose))
    geomgroup = np.zeros(6, np.uint8)
    geomgroup[OBJECT_GROUP] = 1
    geomid = np.array([-1], np.int32)
    dist = mujoco.mj_ray(
        scene.model,
        data,
        plane.to_world(left),
        plane.to_world(c),
        geomgroup,
        1,
        -1,
        geomid,
    )
    if dist < 0 or dist > aperture_m or geomid[0] < 0:
        return -1
    return int(scene.geom_object[geomid[0]])
