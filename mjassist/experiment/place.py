"""Where a grasped object goes: place regions on the table and the assistance to them.

``place_regions(scene, seed)`` marks ``N_REGIONS`` square regions on the free strips of the table
beside the clutter (left and right of it, at heights along y drawn from the seed). A region is the
place's goal for the object's centre; ``plan_place`` plans, from the hand holding the object
aloft, one place trajectory per region (up and across to a carry height that clears the clutter,
then down onto the table) and the LTV-LQR gains they share, as the reach's bank: the same
``SpatialAssistant`` then guides the user and infers which region is meant. A place "candidate"
is the TCP pose that sets the object down on the region's centre (its ``object_id`` is the
region's index), with the hand's orientation held as it was at the grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.lqr import PAPER_SCHEDULE, GainTable, solve_gains
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.assistance.trajectory import CONTROL_DT_S, REACH_SPEED_M_S, Rejection, polyline
from mjassist.errors import InvalidArgumentError
from mjassist.grasping.grasps import Method
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.hands.jaco import JacoIndex
from mjassist.scene.spatial_scene import SpatialScene

N_REGIONS = 2
REGION_HALF_M = 0.05  # a 10 cm square: the object's centre must come to rest inside it
REGION_X_M = 0.33  # centres at x = -+0.33 m: beside the clutter (|x| <= 0.25 m), on the table (0.4)
REGION_Y_RANGE_M = (-0.15, 0.15)
PLACE_CLEARANCE_M = 0.005  # the object is set down from this far above where it stood
CARRY_CLEARANCE_M = 0.03  # the carried object's underside passes this far above every other top
PREPLACE_M = 0.05  # the last leg comes down along the approach axis over this distance
PATH_STRIDE = 5  # an arm's IK checks every 5th place waypoint (2 cm)


@dataclass(frozen=True)
class PlaceRegion:
    """A square region of the table: ``centre_m`` (2,) its centre (x, y) on the table top, m,
    and ``half_size_m``."""

    centre_m: FloatArray
    half_size_m: float = REGION_HALF_M

    def contains(self, xy: FloatArray) -> bool:
        """Whether the point ``xy`` (2,) lies inside the region."""
        return bool(np.all(np.abs(np.asarray(xy)[:2] - self.centre_m) <= self.half_size_m))

    def distance_m(self, xy: FloatArray) -> float:
        """Horizontal distance (m) from ``xy`` (2,) to the region's centre."""
        return float(np.linalg.norm(np.asarray(xy)[:2] - self.centre_m))


def place_regions(scene: SpatialScene, seed: int) -> tuple[PlaceRegion, ...]:
    """The ``N_REGIONS`` regions of a pick-and-place trial on ``scene``: left and right of the
    clutter, each at a height along the table drawn from ``seed``."""
    rng = np.random.default_rng([seed, 7])
    ys = rng.uniform(*REGION_Y_RANGE_M, size=N_REGIONS)
    xs = (-REGION_X_M, REGION_X_M)
    return tuple(PlaceRegion(np.array([x, y])) for x, y in zip(xs, ys, strict=True))


@dataclass(frozen=True)
class PlacePlan:
    """The place stage's ``bank`` (one trajectory per reachable region; a grasp's ``object_id``
    is its region's index in ``regions``), their ``gains``, and the regions left out."""

    regions: tuple[PlaceRegion, ...]
    bank: SpatialTrajectoryBank
    gains: GainTable
    rejections: tuple[Rejection, ...]

    def region_of(self, k: int) -> int:
        """The region index of the bank's trajectory ``k``."""
        return int(self.bank.grasps[k].object_id)


def _tops_m(scene: SpatialScene, data: mujoco.MjData, skip: int) -> float:
    """The highest point (m) of every object but ``skip``: its geoms' bounding spheres' tops."""
    top = scene.table_top_z_m
    for o in scene.objects:
        if o.id != skip:
            g = np.asarray(o.geom_ids)
            top = max(top, float(np.max(data.geom_xpos[g, 2] + scene.model.geom_rbound[g])))
    return top


def plan_place(
    scene: SpatialScene,
    data: mujoco.MjData,
    regions: tuple[PlaceRegion, ...],
    object_id: int,
    *,
    tcp_pose: FloatArray,
    grip_aperture_m: float,
    dt_s: float = CONTROL_DT_S,
    speed_m_s: float = REACH_SPEED_M_S,
) -> PlacePlan:
    """Place trajectories from the hand at ``tcp_pose`` (7,) holding object ``object_id`` aloft
    (in ``data``) to each of ``regions``, the fingers held at ``grip_aperture_m``."""
    if not regions:
        raise InvalidArgumentError("a place plan needs at least one region")
    tcp = np.asarray(tcp_pose, dtype=np.float64)
    obj = scene.objects[object_id]
    now_m = data.xpos[obj.body_id].copy()
    settled_z = float(obj.pose[2])
    # The carried object's lowest point below the TCP, from its bounding spheres.
    g = np.asarray(obj.geom_ids)
    under_m = tcp[2] - float(np.min(data.geom_xpos[g, 2] - scene.model.geom_rbound[g]))
    carry_z = max(tcp[2], _tops_m(scene, data, object_id) + CARRY_CLEARANCE_M + under_m)
    offset_xy = tcp[:2] - now_m[:2]  # the object's centre stays this far from the TCP
    down_z = tcp[2] - (now_m[2] - settled_z) + PLACE_CLEARANCE_M
    rejections: list[Rejection] = []
    plans: list[tuple[FloatArray, SpatialGraspCandidate]] = []
    for r, region in enumerate(regions):
        goal = np.concatenate([region.centre_m + offset_xy, [down_z], tcp[3:]])
        cand = SpatialGraspCandidate(
            goal, grip_aperture_m, np.stack([goal[:3], goal[:3]]), 1.0, Method.KDE, r, hand=scene.hand
        )
        pre = cand.pregrasp_pose(PREPLACE_M)
        # One straight leg up and across to the carry height above the pre-place (a user heading
        # for the region moves along it, so the intent's phase follows), down to the pre-place,
        # and the last leg along the approach axis.
        vertices = np.array([tcp[:3], [pre[0], pre[1], max(carry_z, pre[2])], pre[:3], goal[:3]])
        points, _ = polyline(vertices, speed_m_s * dt_s)
        poses = np.column_stack([points, np.repeat(tcp[None, 3:], len(points), axis=0)])
        why = _unreachable(scene, data, poses)
        if why:
            rejections.append(Rejection(r, why))
            continue
        plans.append((poses, cand))
    bank = _bank(plans, grip_aperture_m, dt_s, scene)
    return PlacePlan(regions, bank, solve_gains(PAPER_SCHEDULE, dt_s, bank.poses.shape[1]), tuple(rejections))


def _unreachable(scene: SpatialScene, data: mujoco.MjData, poses: FloatArray) -> str:
    """Why an arm cannot follow the place waypoints ``poses`` (n, 7) from its joint angles in
    ``data`` ("" if it can, or if the gripper floats): the IK warm-started along them."""
    grip = scene.gripper
    if not isinstance(grip, JacoIndex):
        return ""
    q = grip.joint_angles(data)
    for i in sorted(set(range(0, len(poses), PATH_STRIDE)) | {len(poses) - 1}):
        at = grip.ik.solve(poses[i], q)
        if not at.reached:
            where = "place" if i == len(poses) - 1 else "path to the place"
            return f"arm: {at.reason} on the {where}"
        q = at.q_rad
    return ""


def _bank(
    plans: list[tuple[FloatArray, SpatialGraspCandidate]], aperture_m: float, dt: float, scene: SpatialScene
) -> SpatialTrajectoryBank:
    if not plans:
        return SpatialTrajectoryBank.empty(dt, scene.hand)
    lengths = np.array([len(p) for p, _ in plans], dtype=np.int64)
    T = int(lengths.max())
    poses = np.stack([np.vstack([p, np.repeat(p[-1:], T - len(p), 0)]) for p, _ in plans])
    velocities = np.zeros((len(plans), T, 3))
    velocities[:, :-1] = np.diff(poses[..., :3], axis=1) / dt
    return SpatialTrajectoryBank(
        poses,
        velocities,
        np.full((len(plans), T), aperture_m),
        lengths,
        dt,
        np.array([c.object_id for _, c in plans], dtype=np.int64),
        tuple(c for _, c in plans),
        (),
        scene.hand,
    )


def placed_on(regions: tuple[PlaceRegion, ...], xy: FloatArray) -> int:
    """The index of the region the point ``xy`` lies in, -1 for none."""
    return next((r for r, region in enumerate(regions) if region.contains(xy)), -1)
