"""Reach trajectories in SE(3): for each candidate grasp, from the gripper's pose to a pre-grasp
pose ``pregrasp_distance_m`` back along its approach axis, then along the approach to the grasp,
at the control rate (the planar ``trajectory`` module's plan, in space).

Each leg is sampled every ``speed * dt`` from its first vertex and ends exactly on its last (so
only a leg's final step may be shorter); u_g = (p[i+1] - p[i]) / dt, zero at the end. Over one
window of arc length the orientation turns from the start's to the grasp's along the shorter great
arc (``se3.slerp``: q and -q are one rotation) and the aperture goes linearly from the start value
to the candidate's ``open_aperture_m``; waypoints are canonical (w >= 0), the first is the start
and the last the grasp pose exactly, and the approach leg holds the grasp's orientation and open
aperture. Schedules, tried in order until the open hand clears the scene in MuJoCo (``Schedule``):
LINEAR, straight to the pre-grasp pose with the window the whole first leg; EARLY, the same line
with the window its first ``EARLY_FRACTION``; DOGLEG, straight up to z_via if the start is lower,
straight on to the point at z_via above the pre-grasp pose (a horizontal traverse after a lift; the
window is this leg), then down to the pre-grasp pose. z_via puts the hand's lowest point over the
turn ``SKYLINE_CLEARANCE_M`` above the skyline, the tallest object top (the objects' geom bounding
boxes at the settled state, or the table top) within the hand's reach of the traverse in the
horizontal plane, and is never below the pre-grasp pose; the free-floating gripper has no upper
limit on z, so the collision check alone decides whether it suffices. Poses are checked with
``SpatialCollisionChecker`` so that no gripper point moves more than ``CHECK_STEP_M`` between two
checks, and a fifth of that beside a pose that grazes the scene (within the tolerance). A colliding
start rejects every candidate, a colliding approach leg (the same in every schedule) rejects its
candidate at once, and the others are rejected with each schedule's first collision. The gripper's
dimensions and aperture range are the scene's (``scene.hand``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import BoolArray, FloatArray, IntArray
from mjassist.assistance.trajectory import (
    CHECK_STEP_M,
    CONTROL_DT_S,
    DEFAULT_PREGRASP_M,
    EARLY_FRACTION,
    REACH_ROUNDING_M,
    REACH_SPEED_M_S,
    SKYLINE_CLEARANCE_M,
    Rejection,
    Schedule,
    polyline,
)
from mjassist.checks import brief, real_array
from mjassist.checks import real as _real
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.spatial_antipodal import SpatialGraspSet
from mjassist.grasping.spatial_filters import SpatialCollisionChecker
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.hands.spatial_hand import SpatialHand, shipped_spatial_hand
from mjassist.scene.spatial_scene import SpatialScene

log = logging.getLogger(__name__)

GRAZE_FRACTION = 0.5  # a checked pose deeper than this share of the tolerance grazes the scene
GRAZE_REFINE = 5  # the motion beside a grazing pose is checked again at a fifth of the step (1 mm)
UNIT_TOLERANCE = 1e-6  # a start quaternion's norm may differ from 1 by this (as a candidate's may)
TURN_SAMPLES = 17  # orientations along the turn at which DOGLEG measures the hand's depth


@dataclass(frozen=True)
class SpatialTrajectoryBank:
    """m trajectories padded to a common length T (after a trajectory's end, its last waypoint
    repeated, velocity zero)."""

    poses: FloatArray  # (m, T, 7) TCP waypoints (x, y, z, qw, qx, qy, qz), canonical w >= 0
    velocities: FloatArray  # (m, T, 3) u_g linear velocity, m/s; zero at and after the last waypoint
    apertures: FloatArray  # (m, T) aperture schedule, m
    lengths: IntArray  # (m,) valid waypoints per trajectory (>= 2)
    dt_s: float
    candidate_index: IntArray  # (m,) index into the grasps given to the planner
    grasps: tuple[SpatialGraspCandidate, ...]  # the m planned candidates, same order
    schedules: tuple[Schedule, ...] = ()  # (m,) the schedule that cleared each (empty if unknown)
    hand: SpatialHand = field(default_factory=shipped_spatial_hand, repr=False)

    def __post_init__(self) -> None:
        m, T = np.shape(self.apertures)
        shapes = (self.poses.shape, self.velocities.shape, self.lengths.shape, self.candidate_index.shape)
        if shapes != ((m, T, 7), (m, T, 3), (m,), (m,)) or len(self.grasps) != m:
            raise InvalidArgumentError(f"inconsistent spatial bank shapes {shapes} for m={m}, T={T}")

    def __len__(self) -> int:
        return len(self.lengths)

    @property
    def positions(self) -> FloatArray:
        """(m, T, 3) waypoint positions, m (a view)."""
        return self.poses[..., :3]

    @property
    def quaternions(self) -> FloatArray:
        """(m, T, 4) waypoint orientations (w, x, y, z) (a view)."""
        return self.poses[..., 3:]

    @property
    def steps_to_go(self) -> IntArray:
        """(m, T) control steps left to each trajectory's end, 0 at and after it."""
        i = np.arange(self.poses.shape[1])
        return np.maximum(self.lengths[:, None] - 1 - i, 0)

    @property
    def valid(self) -> np.ndarray:
        """(m, T) whether waypoint i is part of the trajectory rather than padding."""
        return np.arange(self.poses.shape[1]) < self.lengths[:, None]

    @classmethod
    def empty(cls, dt_s: float = CONTROL_DT_S, hand: SpatialHand | None = None) -> SpatialTrajectoryBank:
        """A bank of no trajectories (m = 0, T = 1) for ``hand`` (default the shipped gripper)."""
        z = np.zeros
        hand = shipped_spatial_hand() if hand is None else hand
        return cls(z((0, 1, 7)), z((0, 1, 3)), z((0, 1)), z(0, np.int64), dt_s, z(0, np.int64), (), (), hand)


def _between(
    poses: FloatArray, apertures: FloatArray, i: IntArray, t: FloatArray, *, turning: BoolArray
) -> tuple[FloatArray, FloatArray]:
    """Poses (len(i), 7) and apertures (len(i),) a fraction ``t`` of the way from ``poses[i]`` to
    ``poses[i + 1]``: positions and apertures linear, orientations slerped where ``turning``
    (elsewhere kept: the slerp is the costlier part)."""
    quat = poses[i, 3:]  # a copy
    quat[turning] = se3.slerp(poses[i[turning], 3:], poses[i[turning] + 1, 3:], t[turning])
    xyz = poses[i, :3] + t[:, None] * (poses[i + 1, :3] - poses[i, :3])
    return np.column_stack([xyz, quat]), apertures[i] + t * (apertures[i + 1] - apertures[i])


class _Planner:
    """Builds and checks the schedules of one ``plan_spatial_trajectories`` call."""

    def __init__(
        self, scene: SpatialScene, start: FloatArray, start_a: float, step_m: float, pre_m: float
    ) -> None:
        self.scene, self.start, self.start_a, self.step, self.pre_m = scene, start, start_a, step_m, pre_m
        self.reach_m = math.ceil(scene.hand.reach_m / REACH_ROUNDING_M) * REACH_ROUNDING_M
        self.checker = SpatialCollisionChecker(scene)
        self._data = scene.new_data()  # the settled state; later for naming what a colliding pose hit
        self.box_lo, self.box_hi, self.top = _object_boxes(scene, self._data)
        self.points, self.side = _hand_points(scene)

    def depth_below_tcp(self, quats: FloatArray, apertures_m: FloatArray) -> float:
        """How far (m) the hand's lowest point lies below the TCP over the poses of a turn:
        orientations ``quats`` (k, 4) with the fingers at ``apertures_m`` (k,)."""
        up = se3.matrix_from_quat(quats)[:, 2, :]  # (k, 3): the world z of each TCP-frame axis
        points = self.points + (self.side[:, None] * 0.5 * apertures_m[:, None, None]) * [1.0, 0.0, 0.0]
        return float(-np.einsum("kj,kpj->kp", up, points).min())

    def skyline(self, a_xy: FloatArray, b_xy: FloatArray) -> float:
        """The tallest object top (m) within the hand's reach of the segment a-b in the horizontal
        plane; the table top if none is."""
        near = _segment_box_distance(a_xy, b_xy, self.box_lo, self.box_hi) <= self.reach_m
        return max(self.scene.table_top_z_m, float(self.top[near].max()) if near.any() else -math.inf)

    def build(self, c: SpatialGraspCandidate, kind: Schedule) -> tuple[FloatArray, FloatArray, int]:
        """(n, 7) poses, (n,) apertures and the index of the pre-grasp waypoint."""
        start, pre, grasp = self.start, c.pregrasp_pose(self.pre_m), c.pose
        corners = [start[:3], pre[:3], grasp[:3]]
        n_lift = 0
        if kind is Schedule.DOGLEG:
            # The turn and the opening run together over the traverse, as the window below sets.
            u = np.linspace(0.0, 1.0, TURN_SAMPLES)
            turn = se3.slerp(start[3:], grasp[3:], u)
            depth = self.depth_below_tcp(turn, self.start_a + u * (c.open_aperture_m - self.start_a))
            sky = self.skyline(start[:2], pre[:2])
            z_via = max(sky + SKYLINE_CLEARANCE_M + depth, float(pre[2]))
            lift = [np.array([start[0], start[1], z_via])] if start[2] < z_via else []
            n_lift = len(lift)
            corners = [start[:3], *lift, np.array([pre[0], pre[1], z_via]), pre[:3], grasp[:3]]
        xyz, s = polyline(np.array(corners), self.step)
        at = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(corners, axis=0), axis=1))])
        # The arc-length window [s0, s1] over which orientation and aperture go from start to grasp.
        s0, s1 = 0.0, at[1] * (EARLY_FRACTION if kind is Schedule.EARLY else 1.0)
        if kind is Schedule.DOGLEG:
            s0, s1 = at[n_lift], at[n_lift + 1]
            if s1 - s0 < 1e-9:  # no traverse (the pre-grasp pose right above or below the start):
                s1 = at[-2]  # turn while descending,
                if s1 - s0 < 1e-9:  # or, lifted straight to the pre-grasp pose, while lifting
                    s0 = 0.0
        # An empty window (start at the pre-grasp pose): jump to the grasp values after the start.
        u = np.clip((s - s0) / (s1 - s0), 0.0, 1.0) if s1 - s0 > 1e-9 else (s > s0).astype(float)
        # Exact start and grasp values at the ends of the window, the short arc inside it.
        quat = np.where((u >= 1.0)[:, None], grasp[3:], start[3:])
        inside = (u > 0.0) & (u < 1.0)
        quat[inside] = se3.slerp(start[3:], grasp[3:], u[inside])
        a0, a1 = self.start_a, c.open_aperture_m
        aperture = np.where(u >= 1.0, a1, a0 + u * (a1 - a0))
        i_pre = int(np.searchsorted(s, at[-2] - 1e-12))
        return np.column_stack([xyz, quat]), aperture, i_pre

    def first_hit(self, poses: FloatArray, apertures: FloatArray, lo: int, hi: int) -> str | None:
        """Where the hand first collides between waypoints ``lo`` and ``hi`` (inclusive), or None.
        Consecutive waypoints are subdivided so that no gripper point moves more than CHECK_STEP_M
        (translation + reach x rotation angle + aperture change), all checked in one batch."""
        p, a = poses[lo : hi + 1], apertures[lo : hi + 1]
        dpos, da = np.diff(p[:, :3], axis=0), np.diff(a)
        angle = se3.quat_angle(p[:-1, 3:], p[1:, 3:])
        move = np.linalg.norm(dpos, axis=1) + self.reach_m * angle + np.abs(da)
        k = np.maximum(np.ceil(move / CHECK_STEP_M), 1).astype(np.int64)
        seg = np.repeat(np.arange(len(k)), k)
        frac = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
        between, between_a = _between(p, a, seg, frac, turning=angle[seg] > 0.0)
        checked, ap = np.vstack([between, p[-1:]]), np.append(between_a, a[-1])
        depth = self.checker.penetrations_m(checked, ap)
        # Where the path is the waypoint index (fractional) of each checked pose.
        where = np.append(seg + frac, len(p) - 1) + lo
        checked, ap, depth, where = self._refine_grazes(checked, ap, depth, where)
        bad = np.flatnonzero(depth > self.checker.tolerance_m)
        if not len(bad):
            return None
        j = int(bad[np.argmin(where[bad])])
        at = ", ".join(f"{v:.3f}" for v in checked[j])
        hit = self._what_hit(checked[j], float(ap[j]))
        return f"waypoint {where[j]:.4g} at ({at}): {hit} {depth[j] * 1e3:.1f} mm"

    def _refine_grazes(
        self, poses: FloatArray, apertures: FloatArray, depth: FloatArray, where: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The checked path (n, 7), (n,), (n,) m, (n,) with the motion on either side of every
        pose that grazes the scene (deeper than ``GRAZE_FRACTION`` of the tolerance, not past
        it) checked again at ``1 / GRAZE_REFINE`` of the step: a hand that touches an object at
        one check can go deeper before the next."""
        tol = self.checker.tolerance_m
        graze = np.flatnonzero((depth > GRAZE_FRACTION * tol) & (depth <= tol))
        start = np.unique(np.concatenate([graze - 1, graze]))
        start = start[(start >= 0) & (start < len(poses) - 1)]
        if not len(start):
            return poses, apertures, depth, where
        t = np.tile(np.arange(1, GRAZE_REFINE) / GRAZE_REFINE, len(start))
        i = np.repeat(start, GRAZE_REFINE - 1)
        fine, fine_a = _between(poses, apertures, i, t, turning=np.ones(len(i), bool))
        fine_depth = self.checker.penetrations_m(fine, fine_a)
        return (
            np.vstack([poses, fine]),
            np.concatenate([apertures, fine_a]),
            np.concatenate([depth, fine_depth]),
            np.concatenate([where, where[i] + t * (where[i + 1] - where[i])]),
        )

    def _what_hit(self, pose: FloatArray, aperture_m: float) -> str:
        """'<gripper geom> into <object or geom>' of the deepest contact (one extra MuJoCo call)."""
        model, data, gripper = self.scene.model, self._data, self.scene.floating.geom_ids
        self.scene.floating.set_pose(data, pose, aperture_m)
        mujoco.mj_fwdPosition(model, data)
        g1, g2 = data.contact.geom1[: data.ncon], data.contact.geom2[: data.ncon]
        ours = np.flatnonzero(np.isin(g1, gripper) ^ np.isin(g2, gripper))
        if not len(ours):
            return "penetration"
        j = int(ours[np.argmin(data.contact.dist[ours])])
        mine, other = (g1[j], g2[j]) if np.isin(g1[j], gripper) else (g2[j], g1[j])
        obj = int(self.scene.geom_object[other])
        name = self.scene.objects[obj].name if obj >= 0 else (model.geom(other).name or f"geom {other}")
        return f"{model.geom(mine).name} into {name} by"


def _object_boxes(scene: SpatialScene, data: mujoco.MjData) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Each object's world bounding box from its colliding geoms' boxes (MuJoCo's ``geom_aabb``, in
    the geom frame) at the pose in ``data``: horizontal lows (k, 2), highs (k, 2) and tops (k,), m,
    of the k objects that have colliding geoms."""
    model, n = scene.model, len(scene.objects)
    lo, hi = np.full((n, 3), np.inf), np.full((n, 3), -np.inf)
    owner = scene.geom_object
    colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    for g in np.flatnonzero((owner >= 0) & colliding):
        R = data.geom_xmat[g].reshape(3, 3)
        centre = data.geom_xpos[g] + R @ model.geom_aabb[g, :3]
        half = np.abs(R) @ model.geom_aabb[g, 3:]
        lo[owner[g]] = np.minimum(lo[owner[g]], centre - half)
        hi[owner[g]] = np.maximum(hi[owner[g]], centre + half)
    solid = np.isfinite(hi[:, 2])  # an object of visual geoms only is no obstacle
    return lo[solid, :2], hi[solid, :2], hi[solid, 2]


def _hand_points(scene: SpatialScene) -> tuple[FloatArray, FloatArray]:
    """Points (k, 3) in the TCP frame that bound the hand's colliding geoms with the fingers at
    the closed end of their range (box corners; a bounding sphere's cube for other shapes), and
    per point (k,) -1 / +1 for the left / right finger (which moves by -/+ half the aperture's
    change along x) or 0 for the palm."""
    model, g = scene.model, scene.floating
    data = mujoco.MjData(model)
    g.set_pose(data, se3.identity(), g.aperture_range_m[0])
    mujoco.mj_kinematics(model, data)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    side_of = {int(g.body_ids[1]): -1.0, int(g.body_ids[2]): 1.0}
    points, sides = [], []
    for geom in g.geom_ids:
        if model.geom_contype[geom] == 0 and model.geom_conaffinity[geom] == 0:
            continue  # visual only
        centre = data.geom_xpos[geom]
        if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX:
            points.append(centre + (signs * model.geom_size[geom]) @ data.geom_xmat[geom].reshape(3, 3).T)
        else:  # the cube around the bounding sphere holds the geom in any orientation
            points.append(centre + signs * model.geom_rbound[geom])
        sides.append(np.full(8, side_of.get(int(model.geom_bodyid[geom]), 0.0)))
    lo = g.aperture_range_m[0]
    # Shift the fingers' points to a zero aperture so that any aperture adds side * a / 2 along x.
    pts, side = np.vstack(points), np.concatenate(sides)
    pts[:, 0] -= side * 0.5 * lo
    return pts, side


def _segment_box_distance(a: FloatArray, b: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """(n,) distances (m) in the plane from the segment a-b (2,) to the boxes [lo, hi] (n, 2)."""
    d = b - a
    # Slab test: the parameters t in [0, 1] at which the segment lies within each axis's range.
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - a) / d, (hi - a) / d
    within = (lo <= a) & (a <= hi)
    flat = d == 0.0
    t_in = np.where(flat, np.where(within, -np.inf, np.inf), np.minimum(t0, t1)).max(axis=1)
    t_out = np.where(flat, np.where(within, np.inf, -np.inf), np.maximum(t0, t1)).min(axis=1)
    meets = np.maximum(t_in, 0.0) <= np.minimum(t_out, 1.0)

    # Apart, the nearest pair is an end of the segment and the box, or a corner and the segment.
    def to_box(p: FloatArray) -> FloatArray:
        return np.asarray(np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=-1))

    corners = np.stack(
        [lo, np.column_stack([lo[:, 0], hi[:, 1]]), hi, np.column_stack([hi[:, 0], lo[:, 1]])], 1
    )
    dd = float(d @ d)
    t = np.clip((corners - a) @ d / dd, 0.0, 1.0) if dd > 0.0 else np.zeros(corners.shape[:2])
    to_segment = np.linalg.norm(corners - (a + t[..., None] * d), axis=-1).min(axis=1)
    apart = np.minimum(np.minimum(to_box(a), to_box(b)), to_segment)
    return np.asarray(np.where(meets, 0.0, apart))


def _start(scene: SpatialScene, start_pose: object, start_aperture_m: object) -> tuple[FloatArray, float]:
    """The validated start pose (7,) (canonical quaternion) and aperture, m; defaults from the
    settled state."""
    settled = scene.new_data()
    if start_pose is None:
        start = scene.floating.tcp_pose(settled)
    else:
        want = "7 finite numbers (x, y, z, qw, qx, qy, qz)"
        start = np.array(real_array(start_pose, "start_pose", (7,), want))
        if not np.all(np.isfinite(start)):
            raise InvalidArgumentError(f"start_pose must be {want}; got {brief(start_pose)}")
        norm = float(np.linalg.norm(start[3:]))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            raise InvalidArgumentError(
                f"start_pose's quaternion (qw, qx, qy, qz) must be a unit quaternion (norm 1 within "
                f"{UNIT_TOLERANCE}); got norm {norm:.6g} in {brief(start_pose)}"
            )
        start[3:] = se3.quat_normalize(start[3:])
    lo, hi = scene.hand.aperture_range_m
    if start_aperture_m is None:
        return start, float(np.clip(scene.floating.aperture(settled), lo, hi))
    return start, _real("start_aperture_m", start_aperture_m, lo, hi, unit="m")


def _candidates(scene: SpatialScene, grasps: object) -> tuple[SpatialGraspCandidate, ...]:
    """The grasps as a tuple of candidates of the scene's hand (a ``SpatialGraspSet``'s too)."""
    if isinstance(grasps, SpatialGraspSet):
        grasps = grasps.candidates
    if isinstance(grasps, str | bytes) or not hasattr(grasps, "__iter__"):
        raise InvalidTypeError(
            f"grasps must be a sequence of SpatialGraspCandidate or a SpatialGraspSet; got "
            f"{type(grasps).__name__}"
        )
    cands = tuple(grasps)
    for i, c in enumerate(cands):
        if not isinstance(c, SpatialGraspCandidate):
            raise InvalidTypeError(f"grasps[{i}] must be a SpatialGraspCandidate; got {type(c).__name__}")
        if c.hand != scene.hand:
            raise InvalidArgumentError(
                f"grasps[{i}] is a grasp of another hand than the scene's; make candidates for "
                f"scene.hand (SpatialGraspCandidate(..., hand=scene.hand))"
            )
    return cands


def plan_spatial_trajectories(
    scene: SpatialScene,
    grasps: Sequence[SpatialGraspCandidate] | SpatialGraspSet,
    *,
    start_pose: ArrayLike | None = None,
    start_aperture_m: float | None = None,
    speed_m_s: float = REACH_SPEED_M_S,
    dt_s: float = CONTROL_DT_S,
    pregrasp_distance_m: float = DEFAULT_PREGRASP_M,
) -> tuple[SpatialTrajectoryBank, tuple[Rejection, ...]]:
    """A collision-free reach trajectory to each candidate that has one, and why the others have none
    (see the module docstring).

    ``start_pose`` (7,) (x, y, z, qw, qx, qy, qz), m, a unit quaternion (made canonical), and
    ``start_aperture_m`` default to the gripper's in the scene's settled state (the aperture
    within the hand's range). ``speed_m_s`` at most the hand's top speed (``max_speed_mps``);
    ``dt_s`` in [0.002, 0.2] s; ``pregrasp_distance_m`` in [0, 0.2] m. The candidates must be
    grasps of the scene's hand (``SpatialGraspCandidate.hand == scene.hand``)."""
    if not isinstance(scene, SpatialScene):
        raise InvalidTypeError(f"scene must be a SpatialScene; got {type(scene).__name__}")
    cands = _candidates(scene, grasps)
    speed = _real("speed_m_s", speed_m_s, 0.0, scene.hand.max_speed_mps, lo_open=True, unit="m/s")
    dt = _real("dt_s", dt_s, 0.002, 0.2, unit="s")
    pre_m = _real("pregrasp_distance_m", pregrasp_distance_m, 0.0, 0.2, unit="m")
    start, start_a = _start(scene, start_pose, start_aperture_m)
    if not cands:
        return SpatialTrajectoryBank.empty(dt, scene.hand), ()

    planner = _Planner(scene, start, start_a, speed * dt, pre_m)
    plans: list[tuple[int, Schedule, FloatArray, FloatArray]] = []
    rejections: list[Rejection] = []
    blocked = planner.first_hit(start[None], np.array([start_a]), 0, 0)
    for index, c in enumerate(cands):
        if blocked is not None:
            rejections.append(Rejection(index, f"start pose collides: {blocked}"))
            continue
        built = planner.build(c, Schedule.LINEAR)
        # The approach leg is the same in every schedule: if it collides, none can clear.
        hit = planner.first_hit(built[0], built[1], built[2], len(built[0]) - 1)
        if hit is not None:
            rejections.append(Rejection(index, f"approach leg collides: {hit}"))
            continue
        failures = []
        for kind in Schedule:
            built = built if kind is Schedule.LINEAR else planner.build(c, kind)
            hit = planner.first_hit(built[0], built[1], 0, built[2])
            if hit is None:
                plans.append((index, kind, built[0], built[1]))
                break
            failures.append(f"{kind}: {hit}")
        else:
            rejections.append(Rejection(index, "no schedule clears: " + "; ".join(failures)))
    log.info("planned %d of %d spatial reach trajectories", len(plans), len(cands))
    for r in rejections:
        log.debug("candidate %d rejected: %s", r.candidate_index, r.reason)
    return _bank(plans, cands, dt, scene.hand), tuple(rejections)


def _bank(
    plans: list[tuple[int, Schedule, FloatArray, FloatArray]],
    cands: tuple[SpatialGraspCandidate, ...],
    dt: float,
    hand: SpatialHand,
) -> SpatialTrajectoryBank:
    """Pad the planned (index, schedule, poses, apertures) to a common length; arrays read-only."""
    if not plans:
        return SpatialTrajectoryBank.empty(dt, hand)
    # >= 2 waypoints unless start, pre-grasp and grasp coincide: then the one is repeated.
    padded = [(p, a) if len(p) >= 2 else (np.vstack([p, p]), np.append(a, a)) for _, _, p, a in plans]
    lengths = np.array([len(p) for p, _ in padded], dtype=np.int64)
    T = int(lengths.max())
    poses = np.stack([np.vstack([p, np.repeat(p[-1:], T - len(p), 0)]) for p, _ in padded])
    apertures = np.stack([np.append(a, np.repeat(a[-1], T - len(a))) for _, a in padded])
    velocities = np.zeros((len(padded), T, 3))
    # Zero across the padding by construction.
    velocities[:, :-1] = np.diff(poses[..., :3], axis=1) / dt
    index = np.array([p[0] for p in plans], dtype=np.int64)
    for arr in (poses, velocities, apertures, lengths, index):
        arr.flags.writeable = False
    grasps = tuple(cands[p[0]] for p in plans)
    return SpatialTrajectoryBank(
        poses, velocities, apertures, lengths, dt, index, grasps, tuple(p[1] for p in plans), hand
    )
