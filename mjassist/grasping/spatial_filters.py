"""The candidate geometry every spatial grasp generator shares (the SE(3) sibling of ``grasps``
and ``closing``): the facing surface along a ray in the sensed point cloud, the friction-cone
test, the approach prior, the gripper's pose from two contacts, near-duplicate suppression under
the gripper's symmetry, and the open hand's collision check in MuJoCo.

Conventions are ``spatial_grasps``': in the TCP frame the pads close along x (left pad at -x),
the fingers point along -z, so a grasp's closing axis is its rotation's x column and its
approach axis minus its z column. Only ``SpatialCollisionChecker`` touches the true geometry
(the physics); everything else sees the sensed cloud and features alone.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from mjassist.arrays import BoolArray, FloatArray, IntArray
from mjassist.errors import InvalidArgumentError
from mjassist.geometry import se3
from mjassist.grasping.grasps import DEFAULT_MAX_TILT_RAD, PENETRATION_TOLERANCE_M, SWEEP_STEP_M
from mjassist.perception.depth import PointCloud
from mjassist.scene.spatial_scene import SpatialScene

# A sensed point this close to a ray's line lies on it. The fused cloud's pitch on a face is
# 1-2.7 mm (five 320x240 cameras); 2 mm catches a point of every face the ray crosses while the
# hit's offset along a ray tilted by the 26.6 deg cone stays within 2 mm * tan = 1 mm.
RAY_RADIUS_M = 0.002
# Features (an even subsample, 4 mm apart by default) are sparser: a wider ray.
FEATURE_RAY_RADIUS_M = 0.003
# mu assumed by the cone test: half the pads' sliding friction (1.0), a margin for normals
# estimated from the cloud (1 deg on faces, far worse near edges) and for flat pads seating on
# curved or slightly tilted faces. Cone half-angle atan(0.5) = 26.6 deg.
DEFAULT_FRICTION = 0.5
# A contact's normal is the nearest feature's, if one lies this close (features are 4 mm apart
# by default, so every sensed face point has one within ~3 mm; edges, where features are dropped,
# get none and are rejected).
NORMAL_MATCH_M = 0.005
PREGRASP_M = 0.05  # the approach starts this far back along the approach axis
DUPLICATE_DISTANCE_M = 0.01
DUPLICATE_ANGLE_RAD = np.deg2rad(15.0)
_DOWN = np.array([0.0, 0.0, -1.0])
_CHECK_BIT = 1 << 6  # the private model's only collision bit: gripper against everything else


def _rays(origins: FloatArray, directions: FloatArray) -> tuple[FloatArray, FloatArray]:
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if o.shape != d.shape:
        raise InvalidArgumentError(f"origins and directions must match; got {o.shape} and {d.shape}")
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(d)) and np.all(norm > 1e-12)):
        raise InvalidArgumentError("origins must be finite and directions finite and non-zero")
    return o, d / norm


def as_tree(cloud: PointCloud | FloatArray | cKDTree) -> cKDTree:
    """A k-d tree over a cloud's points: a ``PointCloud``, an (n, 3) array, or a tree (as is)."""
    if isinstance(cloud, cKDTree):
        return cloud
    pts = cloud.points if isinstance(cloud, PointCloud) else np.asarray(cloud, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InvalidArgumentError(f"cloud points must have shape (n, 3); got {pts.shape}")
    return cKDTree(pts)


@dataclass(frozen=True)
class RayHits:
    """Per ray (m,): ``found``; ``points`` (m, 3) the nearest sensed point on the ray (NaN if
    none); ``distances_m`` its distance along the ray from the origin (its projection, m);
    ``indices`` the point's index in the cloud (-1 if none)."""

    found: BoolArray
    points: FloatArray
    distances_m: FloatArray
    indices: IntArray


def ray_hits(
    cloud: PointCloud | FloatArray | cKDTree,
    origins: FloatArray,
    directions: FloatArray,
    *,
    radius_m: float = RAY_RADIUS_M,
    max_distance_m: float,
    min_distance_m: float = 0.0,
) -> RayHits:
    """The nearest sensed point along each ray ``origins`` (m, 3) + s ``directions`` (m, 3) with s
    in [``min_distance_m``, ``max_distance_m``], among points within ``radius_m`` of the line.

    Each ray's stretch is covered by balls of radius sqrt(h^2 / 4 + r^2) every h = 2 r, queried
    in one batch on the cloud's tree: the cost grows with the points near the rays, not with the
    cloud or the rays' length times the cloud."""
    if not (0.0 <= min_distance_m < max_distance_m and radius_m > 0.0):
        raise InvalidArgumentError(
            f"need 0 <= min_distance_m < max_distance_m and radius_m > 0; got {min_distance_m}, "
            f"{max_distance_m}, {radius_m}"
        )
    o, d = _rays(origins, directions)
    m = len(o)
    found, idx = np.zeros(m, bool), np.full(m, -1, np.int64)
    dist, pts = np.full(m, np.nan), np.full((m, 3), np.nan)
    tree = as_tree(cloud)
    if m == 0 or tree.n == 0:
        return RayHits(found, pts, dist, idx)
    step = 2.0 * radius_m
    n_balls = int(np.ceil((max_distance_m - min_distance_m) / step)) + 1
    s_ball = min_distance_m + step * np.arange(n_balls)
    centres = (o[:, None, :] + s_ball[None, :, None] * d[:, None, :]).reshape(-1, 3)
    pairs = cKDTree(centres).sparse_distance_matrix(
        tree, np.hypot(step / 2.0, radius_m), output_type="ndarray"
    )
    if len(pairs) == 0:
        return RayHits(found, pts, dist, idx)
    ray, point = pairs["i"].astype(np.int64) // n_balls, pairs["j"].astype(np.int64)
    data = tree.data[point]
    rel = data - o[ray]
    s = np.einsum("ij,ij->i", rel, d[ray])
    perp2 = np.einsum("ij,ij->i", rel, rel) - s * s
    ok = (perp2 <= radius_m * radius_m) & (s >= min_distance_m) & (s <= max_distance_m)
    ray, point, s = ray[ok], point[ok], s[ok]
    order = np.lexsort((s, ray))
    first = order[np.r_[True, ray[order][1:] != ray[order][:-1]]] if len(order) else order
    r = ray[first]
    found[r], idx[r], dist[r] = True, point[first], s[first]
    pts[r] = tree.data[point[first]]
    return RayHits(found, pts, dist, idx)


def facing_surfaces(
    cloud: PointCloud | FloatArray | cKDTree,
    origins: FloatArray,
    directions: FloatArray,
    *,
    radius_m: float = RAY_RADIUS_M,
    max_distance_m: float,
    min_distance_m: float = 0.0,
) -> tuple[FloatArray, BoolArray]:
    """(points (m, 3), found (m,)): the nearest sensed point along each ray (see ``ray_hits``)."""
    hits = ray_hits(
        cloud,
        origins,
        directions,
        radius_m=radius_m,
        max_distance_m=max_distance_m,
        min_distance_m=min_distance_m,
    )
    return hits.points, hits.found


def facing_surface(
    cloud: PointCloud | FloatArray | cKDTree,
    origin: FloatArray,
    direction: FloatArray,
    *,
    radius_m: float = RAY_RADIUS_M,
    max_distance_m: float,
    min_distance_m: float = 0.0,
) -> tuple[FloatArray, float] | None:
    """(point (3,), distance along the ray m) of the nearest sensed point within ``radius_m`` of
    the ray ``origin`` + s ``direction`` (s in [min, max]), or None: one ray of ``ray_hits``."""
    hits = ray_hits(
        cloud,
        origin,
        direction,
        radius_m=radius_m,
        max_distance_m=max_distance_m,
        min_distance_m=min_distance_m,
    )
    if not hits.found[0]:
        return None
    return hits.points[0].copy(), float(hits.distances_m[0])


def nearest_normals(
    tree: cKDTree, normals: FloatArray, points: FloatArray, *, max_distance_m: float = NORMAL_MATCH_M
) -> tuple[FloatArray, IntArray]:
    """The sensed normals (m, 3) at ``points`` (m, 3): each point's nearest feature (``tree`` over
    the features' points, ``normals`` theirs) within ``max_distance_m``, and its index (-1 where
    none is that near: edges, where features are dropped, give no normal)."""
    dist, j = tree.query(points, k=1, distance_upper_bound=max_distance_m)
    j = np.where(np.isfinite(dist), j, -1)
    return normals[np.maximum(j, 0)], j


def cone_angles(closing_axes: FloatArray, normals_left: FloatArray, normals_right: FloatArray) -> FloatArray:
    """(m, 2) angles (rad) between each pad's push and the touched face's inward normal.

    ``closing_axes`` (m, 3) unit, from the left pad to the right; ``normals_*`` (m, 3) unit,
    outward. The left pad pushes along +x into the inward normal -n_left; the right pad pushes
    along -x, so its face's outward normal should lie along +x."""
    x = np.asarray(closing_axes, dtype=np.float64)
    cos_l = -np.einsum("...i,...i->...", np.asarray(normals_left, dtype=np.float64), x)
    cos_r = np.einsum("...i,...i->...", np.asarray(normals_right, dtype=np.float64), x)
    return np.arccos(np.clip(np.stack([cos_l, cos_r], -1), -1.0, 1.0))


def in_friction_cones(
    closing_axes: FloatArray,
    normals_left: FloatArray,
    normals_right: FloatArray,
    friction: float = DEFAULT_FRICTION,
) -> BoolArray:
    """(m,) whether both pads push within their contact's friction cone, half-angle atan(mu)."""
    if not (np.isfinite(friction) and friction > 0.0):
        raise InvalidArgumentError(f"friction must be a finite number > 0; got {friction}")
    return np.asarray(
        np.all(cone_angles(closing_axes, normals_left, normals_right) <= np.arctan(friction), -1)
    )


def approach_tilt(approach_axes: FloatArray) -> FloatArray:
    """(...) angle (rad) of approach axes (..., 3) (unit) from straight down (-z)."""
    a = np.asarray(approach_axes, dtype=np.float64)
    return np.asarray(np.arccos(np.clip(a @ _DOWN, -1.0, 1.0)))


def tilt_ok(approach_axes: FloatArray, max_tilt_rad: float = DEFAULT_MAX_TILT_RAD) -> BoolArray:
    """The approach prior: the fingers point at most ``max_tilt_rad`` (default 60 deg) from
    straight down. Demonstrations and the sampler know no up; without this prior most grasps
    come from the side or below, through the table or the neighbours, and die in the costlier
    collision check; a hand from above also sees its target (the operator's view)."""
    return np.asarray(approach_tilt(approach_axes) <= max_tilt_rad)


def approach_axes(closing_axes: FloatArray, rolls_rad: FloatArray) -> FloatArray:
    """(m, 3) unit approach axes perpendicular to ``closing_axes`` (m, 3): the most downward one
    (-z projected off the closing axis) turned by ``rolls_rad`` (m,) about the closing axis.
    Its tilt from -z is acos(cos(roll) sqrt(1 - x_z^2)); see ``max_roll_rad``."""
    x = np.asarray(closing_axes, dtype=np.float64)
    down = _DOWN + x * x[..., 2:3]  # -z minus its x component: (-z) - ((-z).x) x
    norm = np.linalg.norm(down, axis=-1, keepdims=True)
    # A vertical closing axis leaves every perpendicular horizontal: pick one deterministically.
    side = np.cross(x, np.array([1.0, 0.0, 0.0]))
    side /= np.maximum(np.linalg.norm(side, axis=-1, keepdims=True), 1e-12)
    down = np.where(norm > 1e-9, down / np.maximum(norm, 1e-12), side)
    r = np.asarray(rolls_rad, dtype=np.float64)[..., None]
    return np.cos(r) * down + np.sin(r) * np.cross(x, down)


def max_roll_rad(closing_axes: FloatArray, max_tilt_rad: float = DEFAULT_MAX_TILT_RAD) -> FloatArray:
    """(m,) the largest roll about each closing axis (m, 3) whose approach keeps within the prior;
    NaN where even the most downward approach tilts more (|x_z| > sin(max_tilt))."""
    horizontal = np.sqrt(np.clip(1.0 - np.asarray(closing_axes, dtype=np.float64)[..., 2] ** 2, 0.0, 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.cos(max_tilt_rad) / horizontal
    return np.where(c <= 1.0, np.arccos(np.clip(c, -1.0, 1.0)), np.nan)


def grasp_poses(closing_axes: FloatArray, approach: FloatArray, tcp_m: FloatArray) -> FloatArray:
    """(m, 7) TCP poses with rotation columns (x, z cross x, -approach) at ``tcp_m`` (m, 3):
    ``closing_axes`` and ``approach`` (m, 3) unit and perpendicular."""
    x = np.asarray(closing_axes, dtype=np.float64)
    z = -np.asarray(approach, dtype=np.float64)
    R = np.stack([x, np.cross(z, x), z], -1)
    return np.concatenate([np.asarray(tcp_m, dtype=np.float64), se3.quat_from_matrix(R)], -1)


def _symmetric_cos(Ra: FloatArray, Rb: FloatArray) -> FloatArray:
    """cos of the symmetric rotation distance of rotation matrices (..., 3, 3): trace(Ra^T Rb) is
    x.x' + y.y' + z.z' over the columns, and Rb Rz(pi) negates Rb's x and y columns."""
    xx = np.einsum("...i,...i->...", Ra[..., :, 0], Rb[..., :, 0])
    yy = np.einsum("...i,...i->...", Ra[..., :, 1], Rb[..., :, 1])
    zz = np.einsum("...i,...i->...", Ra[..., :, 2], Rb[..., :, 2])
    return np.clip((np.abs(xx + yy) + zz - 1.0) / 2.0, -1.0, 1.0)


def symmetric_rotation_distance(a: FloatArray, b: FloatArray) -> FloatArray:
    """(...) angle (rad) between the gripper rotations of poses ``a`` and ``b`` (..., 7) under the
    gripper's symmetry: a parallel gripper turned by pi about its approach axis is the same
    grasp with the pads swapped, so the distance is the smaller of angle(R_a, R_b) and
    angle(R_a, R_b Rz(pi))."""
    Ra, Rb = se3.rotation_matrix(np.asarray(a, float)), se3.rotation_matrix(np.asarray(b, float))
    return np.asarray(np.arccos(_symmetric_cos(Ra, Rb)))


def is_duplicate(
    poses: FloatArray,
    pose: FloatArray,
    *,
    min_distance_m: float = DUPLICATE_DISTANCE_M,
    min_angle_rad: float = DUPLICATE_ANGLE_RAD,
    rotations: FloatArray | None = None,
    rotation: FloatArray | None = None,
) -> BoolArray:
    """(k,) whether each of ``poses`` (k, 7) lies within both ``min_distance_m`` of ``pose``'s
    (7,) TCP and ``min_angle_rad`` of its rotation (under the gripper's symmetry).
    ``rotations`` (k, 3, 3) and ``rotation`` (3, 3): the poses' and the pose's rotation
    matrices, if already at hand (selection loops call this once per proposal)."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
    q = np.asarray(pose, dtype=np.float64)
    d = p[:, :3] - q[:3]
    near = np.einsum("ij,ij->i", d, d) < min_distance_m * min_distance_m
    out = np.zeros(len(p), bool)
    if near.any():
        Ra = se3.rotation_matrix(p[near]) if rotations is None else rotations[near]
        Rb = se3.rotation_matrix(q) if rotation is None else rotation
        out[near] = _symmetric_cos(Ra, Rb) > np.cos(min_angle_rad)
    return out


def suppress_spatial_duplicates(
    poses: FloatArray,
    scores: FloatArray,
    *,
    min_distance_m: float = DUPLICATE_DISTANCE_M,
    min_angle_rad: float = DUPLICATE_ANGLE_RAD,
    max_keep: int | None = None,
) -> IntArray:
    """Greedy non-maximum suppression: indices of ``poses`` (m, 7), best ``scores`` (m,) first,
    such that no two kept poses lie within both ``min_distance_m`` and ``min_angle_rad`` (see
    ``symmetric_rotation_distance``)."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
    order = np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")
    keep: list[int] = []
    for i in order:
        if max_keep is not None and len(keep) >= max_keep:
            break
        if (
            keep
            and is_duplicate(p[keep], p[i], min_distance_m=min_distance_m, min_angle_rad=min_angle_rad).any()
        ):
            continue
        keep.append(int(i))
    return np.array(keep, dtype=np.int64)


class SpatialCollisionChecker:
    """Checks the open hand at TCP poses against a spatial scene (objects and table at the
    settled state) with MuJoCo's collision on a private model and ``MjData``.

    The private model copy keeps only gripper-versus-rest pairs (one collision bit given to the
    gripper's colliding geoms as contype and to every other colliding geom as conaffinity, and
    the bodies' bits, which the broadphase tests first, recomputed to match): the
    settled objects' own contacts would cost most of each check and say nothing about the hand.
    A check writes the gripper's qpos as ``SpatialGripperIndex.set_pose`` does (without its
    per-call validation) and runs ``mj_kinematics`` + ``mj_collision``: ~10 us a pose.
    """

    def __init__(self, scene: SpatialScene, *, tolerance_m: float = PENETRATION_TOLERANCE_M) -> None:
        model = copy.copy(scene.model)
        colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        mine = np.zeros(model.ngeom, bool)
        mine[scene.floating.geom_ids] = True
        model.geom_contype[:] = np.where(mine & colliding, _CHECK_BIT, 0)
        model.geom_conaffinity[:] = np.where(~mine & colliding, _CHECK_BIT, 0)
        # The broadphase filters bodies first by the OR of their geoms' bits, set when compiled.
        for name in ("contype", "conaffinity"):
            bits = np.zeros(model.nbody, np.int64)
            np.bitwise_or.at(bits, model.geom_bodyid, getattr(model, f"geom_{name}"))
            getattr(model, f"body_{name}")[:] = bits
        self.scene, self.tolerance_m, self._model = scene, tolerance_m, model
        self._data = mujoco.MjData(model)
        self._data.qpos[:] = scene.qpos
        mujoco.mj_kinematics(model, self._data)
        g = scene.floating
        self._free = slice(g.free_qpos_adr, g.free_qpos_adr + 7)
        self._fingers = g.finger_qpos_adr
        self._aperture_range = g.aperture_range_m

    def penetrations_m(self, poses: FloatArray, apertures_m: FloatArray | float) -> FloatArray:
        """(m,) deepest penetration (>= 0, m) of the hand into the scene at each TCP pose (m, 7)
        with the pads' inner faces ``apertures_m`` (m,) apart (clipped to the hand's range)."""
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
        if not np.all(np.isfinite(p)):
            raise InvalidArgumentError("poses must be finite (x, y, z, qw, qx, qy, qz)")
        p[:, 3:] = se3.quat_normalize(p[:, 3:])
        half = 0.5 * np.clip(np.broadcast_to(np.asarray(apertures_m, float), len(p)), *self._aperture_range)
        model, data = self._model, self._data
        out = np.zeros(len(p))
        qpos, free, fingers = data.qpos, self._free, self._fingers
        for k in range(len(p)):
            qpos[free] = p[k]
            qpos[fingers] = half[k]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
            if data.ncon:
                out[k] = max(0.0, -float(data.contact.dist[: data.ncon].min()))
        return out

    def penetration_m(self, pose: FloatArray, aperture_m: float) -> float:
        """Deepest penetration (>= 0, m) of the hand at one TCP pose (7,)."""
        return float(self.penetrations_m(pose, aperture_m)[0])

    def collides(self, poses: FloatArray, apertures_m: FloatArray | float) -> BoolArray:
        """(m,) whether the hand at each pose (m, 7) penetrates the scene beyond the tolerance."""
        return np.asarray(self.penetrations_m(poses, apertures_m) > self.tolerance_m)

    def sweep_collides(
        self,
        poses: FloatArray,
        apertures_m: FloatArray | float,
        *,
        distance_m: float = PREGRASP_M,
        step_m: float = SWEEP_STEP_M,
    ) -> BoolArray:
        """(m,) whether the open hand collides anywhere on its approach: from ``distance_m`` back
        along the approach axis in to each grasp pose (m, 7), every ``step_m``. The grasp poses
        are checked first, then the pre-grasp poses of the survivors, then the rest of the
        sweep of those left (collisions are likeliest at the two ends)."""
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
        a = np.broadcast_to(np.asarray(apertures_m, float), len(p))
        approach = -se3.rotation_matrix(p)[:, :, 2]
        back = np.linspace(0.0, distance_m, max(2, int(np.ceil(distance_m / step_m)) + 1))
        hit = np.zeros(len(p), bool)
        for b in (back[0], back[-1], *back[1:-1]):
            alive = np.flatnonzero(~hit)
            if len(alive) == 0:
                break
            moved = p[alive].copy()
            moved[:, :3] -= b * approach[alive]
            hit[alive] = self.collides(moved, a[alive])
        return hit

    def first_collision(
        self,
        pose: FloatArray,
        aperture_m: float,
        distance_m: float = PREGRASP_M,
        *,
        step_m: float = SWEEP_STEP_M,
    ) -> tuple[float, float] | None:
        """Sweep the open hand from ``distance_m`` back along the approach in to ``pose`` (7,);
        (distance travelled from the pre-grasp pose m, penetration m) of the first pose that
        penetrates beyond tolerance, or None."""
        p = np.asarray(pose, dtype=np.float64).reshape(7)
        n = max(2, int(np.ceil(distance_m / step_m)) + 1)
        travelled = np.linspace(0.0, distance_m, n)
        moved = np.repeat(p[None], n, 0)
        moved[:, :3] -= (distance_m - travelled)[:, None] * (-se3.rotation_matrix(p)[:, 2])
        depth = self.penetrations_m(moved, aperture_m)
        bad = np.flatnonzero(depth > self.tolerance_m)
        return None if len(bad) == 0 else (float(travelled[bad[0]]), float(depth[bad[0]]))
