"""Reach trajectories (the paper's section II-C): for each candidate grasp, a straight line from the
gripper's pose to the pre-grasp pose, then along the approach axis to the grasp, at the control rate.

Each leg is sampled every ``speed * dt`` from its first vertex and ends exactly on its last (so
only a leg's final step may be shorter); u_g = (x[i+1] - x[i]) / dt, zero at the end. theta (the
short way round) and the aperture are scheduled from the start values to the grasp theta and the
candidate's ``open_aperture_m``. Schedules, tried in order until the open hand clears the scene in
MuJoCo (``Schedule``): LINEAR over the first leg; EARLY, done within ``EARLY_FRACTION`` of it;
DOGLEG, via a point above the pre-grasp pose ``SKYLINE_CLEARANCE_M`` over the tallest object near
the path (lifting straight up first if the start is lower), turning during the high traverse.
The gripper's dimensions and aperture range are the scene's (``scene.hand``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import mujoco
import numpy as np

from mjassist.arrays import BoolArray, FloatArray, IntArray
from mjassist.checks import real as _real
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry.se2 import wrap_angle
from mjassist.geometry.space import SE2
from mjassist.grasping.grasps import CollisionChecker, GraspCandidate
from mjassist.grasping.select import GraspSet
from mjassist.hands.hand import Hand, shipped_hand
from mjassist.scene.scene import Scene

log = logging.getLogger(__name__)

CONTROL_DT_S = 0.04
REACH_SPEED_M_S = 0.1
DEFAULT_PREGRASP_M = 0.05
EARLY_FRACTION = 0.3  # EARLY reaches the grasp theta and aperture within this share of the first leg
SKYLINE_CLEARANCE_M = 0.03  # DOGLEG: the hand's lowest point passes this far over the skyline
# The hand's reach (``Hand.reach_m``: its farthest point from the TCP, for the shipped gripper the
# palm's top corner at 0.104 m) is rounded up to this, 0.105 m for the shipped gripper: objects this
# close to the path in x count for the skyline, and it bounds how far any gripper point moves when
# the hand turns by one radian.
REACH_ROUNDING_M = 0.005
CHECK_STEP_M = 5e-3  # between two checked poses no gripper point moves farther than this (as in grasps)


class Schedule(StrEnum):
    """How a trajectory's path and its theta/aperture schedule were built (tried in this order)."""

    LINEAR = "linear"  # straight to the pre-grasp pose, turning and opening over the whole leg
    EARLY = "early"  # the same line, turned and opened within the first EARLY_FRACTION of it
    DOGLEG = "dogleg"  # over the skyline to a via point above the pre-grasp pose, then down


@dataclass(frozen=True)
class TrajectoryBank:
    """m trajectories padded to a common length T."""

    states: FloatArray  # (m, T, 3) waypoints (x, z, theta); after a trajectory's end, its last repeated
    velocities: FloatArray  # (m, T, 2) u_g (xdot, zdot) m/s; zero at and after the last waypoint
    apertures: FloatArray  # (m, T) aperture schedule, m
    lengths: IntArray  # (m,) valid waypoints per trajectory (>= 2)
    dt_s: float
    candidate_index: IntArray  # (m,) index into the grasps given to plan_trajectories
    grasps: tuple[GraspCandidate, ...]  # the m planned candidates, same order
    schedules: tuple[Schedule, ...] = ()  # (m,) the schedule that cleared each (empty if unknown)
    hand: Hand = field(default_factory=shipped_hand, repr=False)  # the gripper planned for (the scene's)

    def __post_init__(self) -> None:
        m, T = self.apertures.shape
        shapes = (self.states.shape, self.velocities.shape, self.lengths.shape, self.candidate_index.shape)
        if shapes != ((m, T, 3), (m, T, 2), (m,), (m,)) or len(self.grasps) != m:
            raise InvalidArgumentError(f"inconsistent bank shapes {shapes} for m={m}, T={T}")

    def __len__(self) -> int:
        return len(self.lengths)

    @property
    def steps_to_go(self) -> IntArray:
        """(m, T) control steps left to each trajectory's end, 0 at and after it."""
        i = np.arange(self.states.shape[1])
        return np.maximum(self.lengths[:, None] - 1 - i, 0)

    @property
    def valid(self) -> BoolArray:
        """(m, T) whether waypoint i is part of the trajectory rather than padding."""
        return np.arange(self.states.shape[1]) < self.lengths[:, None]

    @classmethod
    def empty(cls, dt_s: float = CONTROL_DT_S, hand: Hand | None = None) -> TrajectoryBank:
        """A bank of no trajectories (m = 0, T = 1) for ``hand`` (default the shipped gripper)."""
        z = np.zeros
        hand = shipped_hand() if hand is None else hand
        return cls(z((0, 1, 3)), z((0, 1, 2)), z((0, 1)), z(0, np.int64), dt_s, z(0, np.int64), (), (), hand)


@dataclass(frozen=True)
class Rejection:
    """A candidate no schedule could reach without collision, and why."""

    candidate_index: int
    reason: str


def polyline(vertices: FloatArray, step_m: float) -> tuple[FloatArray, FloatArray]:
    """Waypoints (n, 2) along ``vertices`` (k, 2): each leg sampled every ``step_m`` from its first
    vertex and ending exactly on its last (zero-length legs add none); and their arc lengths (n,), m."""
    seg = np.diff(vertices, axis=0)
    length = np.linalg.norm(seg, axis=1)
    # The epsilon keeps a leg of exactly j steps from growing a 1e-12 m extra step.
    n = np.maximum(np.ceil(length / step_m - 1e-9), 0).astype(np.int64)
    leg = np.repeat(np.arange(len(seg)), n)
    i = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + 1
    d = np.minimum(i * step_m, length[leg])
    frac = d / np.where(length[leg] > 0.0, length[leg], 1.0)
    end = (d >= length[leg])[:, None]
    points = np.where(end, vertices[leg + 1], vertices[leg] + frac[:, None] * seg[leg])
    s = np.concatenate([[0.0], np.cumsum(length)])[leg] + d
    points = np.vstack([vertices[:1], points])
    points[-1] = vertices[-1]  # exact even if a last leg shorter than the epsilon was dropped
    return points, np.concatenate([[0.0], s])


def _depth_below_tcp(hand: Hand, thetas: FloatArray, aperture_m: float) -> float:
    """How far (m) the lowest point of ``hand`` (palm corners, fingertips) lies below the TCP over
    ``thetas`` (k,) with the fingers at ``aperture_m``."""
    tips = np.array([[-aperture_m / 2.0, 0.0], [aperture_m / 2.0, 0.0]])
    pts = np.vstack([hand.palm_corners_m, tips])
    z = np.sin(thetas)[:, None] * pts[:, 0] + np.cos(thetas)[:, None] * pts[:, 1]
    z[:, -2:] -= hand.fingertip_radius_m
    return float(-z.min())


class _Planner:
    """Builds and checks the schedules of one ``plan_trajectories`` call."""

    def __init__(self, scene: Scene, start: FloatArray, start_a: float, step_m: float, pre_m: float) -> None:
        self.scene, self.start, self.start_a, self.step, self.pre_m = scene, start, start_a, step_m, pre_m
        self.hand = scene.hand
        self.reach_m = math.ceil(self.hand.reach_m / REACH_ROUNDING_M) * REACH_ROUNDING_M
        self.checker = CollisionChecker(scene)
        self._data = scene.new_data()  # for naming what a colliding pose hit
        outlines = [b.outline_world() for b in scene.objects]
        extent = [(o[:, 0].min(), o[:, 0].max(), o[:, 1].max()) for o in outlines]
        self.x_lo, self.x_hi, self.top = np.array(extent).reshape(-1, 3).T  # (n,) each, m
        self.z_max = float(scene.model.joint("gripper_z").range[1])

    def build(self, c: GraspCandidate, kind: Schedule) -> tuple[FloatArray, FloatArray, int]:
        """(n, 3) states, (n,) apertures and the index of the pre-grasp waypoint."""
        start, pre = self.start, c.pregrasp_pose(self.pre_m)
        dth = wrap_angle(SE2.angle(c.pose) - SE2.angle(start))
        t_start, t_pre, t_grasp = SE2.translation(start), SE2.translation(pre), SE2.translation(c.pose)
        corners = [t_start, t_pre, t_grasp]
        if kind is Schedule.DOGLEG:
            turn = wrap_angle(SE2.angle(start) + np.linspace(0.0, 1.0, 17) * dth)
            reach = _depth_below_tcp(self.hand, turn, max(self.start_a, c.open_aperture_m))
            lo, hi = min(start[0], pre[0]) - self.reach_m, max(start[0], pre[0]) + self.reach_m
            near = (self.x_hi >= lo) & (self.x_lo <= hi)
            skyline = float(self.top[near].max()) if near.any() else 0.0
            # Kept within the gripper's range: the collision check then decides whether that suffices.
            z_via = min(max(skyline + SKYLINE_CLEARANCE_M + reach, pre[1]), self.z_max)
            lift = [np.array([start[0], z_via])] if start[1] < z_via else []
            corners = [t_start, *lift, np.array([pre[0], z_via]), t_pre, t_grasp]
        xz, s = polyline(np.array(corners), self.step)
        at = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(corners, axis=0), axis=1))])
        # The arc-length window [s0, s1] over which theta and aperture go from start to grasp values.
        s0, s1 = 0.0, at[1] * (EARLY_FRACTION if kind is Schedule.EARLY else 1.0)
        if kind is Schedule.DOGLEG:
            s0, s1 = at[len(lift)], at[len(lift) + 1]
            if s1 - s0 < 1e-9:  # the via is right below the start: turn while descending
                s1 = at[-2]
        # An empty window (start at the pre-grasp pose): jump to the grasp values after the start.
        u = np.clip((s - s0) / (s1 - s0), 0.0, 1.0) if s1 - s0 > 1e-9 else (s > s0).astype(float)
        # Exact start and grasp values at the ends of the window, interpolated (wrapped) inside it.
        th0, th1 = SE2.angle(start), SE2.angle(c.pose)
        theta = np.where(u >= 1.0, th1, np.where(u <= 0.0, th0, wrap_angle(th0 + u * dth)))
        a0, a1 = self.start_a, c.open_aperture_m
        aperture = np.where(u >= 1.0, a1, a0 + u * (a1 - a0))
        i_pre = int(np.searchsorted(s, at[-2] - 1e-12))
        return np.column_stack([xz, theta]), aperture, i_pre

    def first_hit(self, states: FloatArray, apertures: FloatArray, lo: int, hi: int) -> str | None:
        """Where the hand first collides between waypoints ``lo`` and ``hi`` (inclusive), or None.
        Consecutive waypoints are subdivided so no gripper point moves more than CHECK_STEP_M."""
        p, a = states[lo : hi + 1], apertures[lo : hi + 1]
        delta = np.column_stack(
            [np.diff(SE2.translation(p), axis=0), wrap_angle(np.diff(SE2.angle(p))), np.diff(a)]
        )
        move = np.hypot(delta[:, 0], delta[:, 1]) + self.reach_m * abs(delta[:, 2]) + abs(delta[:, 3])
        k = np.maximum(np.ceil(move / CHECK_STEP_M), 1).astype(np.int64)
        seg = np.repeat(np.arange(len(k)), k)
        frac = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
        poses = np.vstack([p[seg] + frac[:, None] * delta[seg, :3], p[-1:]])
        poses = SE2.normalize(poses)
        ap = np.append(a[seg] + frac * delta[seg, 3], a[-1])
        where = np.append(seg + frac, len(p) - 1) + lo
        for pose, aperture, w in zip(poses, ap, where, strict=True):
            depth = self.checker.penetration_m(pose, float(aperture))
            if depth > self.checker.tolerance_m:
                at = ", ".join(f"{v:.3f}" for v in pose)
                hit = self._what_hit(pose, float(aperture))
                return f"waypoint {w:.4g} at ({at}): {hit} {depth * 1e3:.1f} mm"
        return None

    def _what_hit(self, pose: FloatArray, aperture_m: float) -> str:
        """'<gripper geom> into <object or geom>' of the deepest contact (one extra MuJoCo call)."""
        model, data, gripper = self.scene.model, self._data, self.scene.gripper.geom_ids
        self.scene.gripper.set_pose(data, pose, aperture_m)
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


def _start(scene: Scene, start_pose: object, start_aperture_m: object) -> tuple[FloatArray, float]:
    """The validated start pose (3,) (theta wrapped) and aperture, m; defaults from the settled state."""
    settled = scene.new_data()
    start = scene.gripper.tcp_pose(settled) if start_pose is None else start_pose
    try:
        start = np.array(start, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidTypeError(f"start_pose must be 3 numbers (x, z, theta); got {start_pose!r}") from err
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise InvalidArgumentError(f"start_pose must be 3 finite numbers (x, z, theta); got {start_pose!r}")
    if not -np.pi < start[2] <= np.pi:
        start[2] = wrap_angle(start[2])
    lo, hi = scene.hand.aperture_range_m
    if start_aperture_m is None:
        return start, float(np.clip(scene.gripper.aperture(settled), lo, hi))
    return start, _real("start_aperture_m", start_aperture_m, lo, hi)


def plan_trajectories(
    scene: Scene,
    grasps: Sequence[GraspCandidate] | GraspSet,
    *,
    start_pose: FloatArray | Sequence[float] | None = None,
    start_aperture_m: float | None = None,
    speed_m_s: float = REACH_SPEED_M_S,
    dt_s: float = CONTROL_DT_S,
    pregrasp_distance_m: float = DEFAULT_PREGRASP_M,
) -> tuple[TrajectoryBank, tuple[Rejection, ...]]:
    """A collision-free reach trajectory to each candidate that has one, and why the others have none.

    ``start_pose`` (3,) (x, z, theta) m and rad and ``start_aperture_m`` default to the gripper's in
    the scene's settled state (the aperture within the hand's range); the start theta is wrapped
    to (-pi, pi]. ``speed_m_s`` at most the hand's top servo speed. The candidates must be grasps
    of the scene's hand (``GraspCandidate.hand == scene.hand``)."""
    if not isinstance(scene, Scene):
        raise InvalidTypeError(f"scene must be a Scene; got {type(scene).__name__}")
    if isinstance(grasps, str | bytes) or not hasattr(grasps, "__iter__"):
        raise InvalidTypeError(f"grasps must be a sequence of GraspCandidate; got {type(grasps).__name__}")
    cands = tuple(grasps)
    for i, c in enumerate(cands):
        if not isinstance(c, GraspCandidate):
            raise InvalidTypeError(f"grasps[{i}] must be a GraspCandidate; got {type(c).__name__}")
        if c.hand != scene.hand:
            raise InvalidArgumentError(
                f"grasps[{i}] is a grasp of another hand than the scene's; make candidates for "
                f"scene.hand (GraspCandidate(..., hand=scene.hand))"
            )
    speed = _real("speed_m_s", speed_m_s, 0.0, scene.hand.max_speed_mps, lo_open=True)
    dt = _real("dt_s", dt_s, 0.002, 0.2)
    pre_m = _real("pregrasp_distance_m", pregrasp_distance_m, 0.0, 0.2)
    start, start_a = _start(scene, start_pose, start_aperture_m)
    if not cands:
        return TrajectoryBank.empty(dt, scene.hand), ()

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
    log.info("planned %d of %d reach trajectories", len(plans), len(cands))
    for r in rejections:
        log.debug("candidate %d rejected: %s", r.candidate_index, r.reason)
    return _bank(plans, cands, dt, scene.hand), tuple(rejections)


def _bank(
    plans: list[tuple[int, Schedule, FloatArray, FloatArray]],
    cands: tuple[GraspCandidate, ...],
    dt: float,
    hand: Hand,
) -> TrajectoryBank:
    """Pad the planned (index, schedule, states, apertures) to a common length; arrays read-only."""
    if not plans:
        return TrajectoryBank.empty(dt, hand)
    # >= 2 waypoints unless start, pre-grasp and grasp coincide: then the one is repeated.
    padded = [(s, a) if len(s) >= 2 else (np.vstack([s, s]), np.append(a, a)) for _, _, s, a in plans]
    lengths = np.array([len(s) for s, _ in padded], dtype=np.int64)
    T = int(lengths.max())
    states = np.stack([np.vstack([s, np.repeat(s[-1:], T - len(s), 0)]) for s, _ in padded])
    apertures = np.stack([np.append(a, np.repeat(a[-1], T - len(a))) for _, a in padded])
    velocities = np.zeros((len(padded), T, 2))
    # Zero across the padding by construction.
    velocities[:, :-1] = np.diff(SE2.translation(states), axis=1) / dt
    index = np.array([p[0] for p in plans], dtype=np.int64)
    for arr in (states, velocities, apertures, lengths, index):
        arr.flags.writeable = False
    grasps = tuple(cands[p[0]] for p in plans)
    return TrajectoryBank(
        states, velocities, apertures, lengths, dt, index, grasps, tuple(p[1] for p in plans), hand
    )
