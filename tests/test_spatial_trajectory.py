"""SE(3) reach trajectories: geometry against known truth, the three schedules, collision-freedom
re-checked independently every millimetre, rejections naming what blocks, and input checks."""

from __future__ import annotations

import collections
import dataclasses
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank, plan_spatial_trajectories
from mjassist.assistance.trajectory import (
    CONTROL_DT_S,
    DEFAULT_PREGRASP_M,
    EARLY_FRACTION,
    REACH_SPEED_M_S,
    SKYLINE_CLEARANCE_M,
    Schedule,
)
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.geometry.space import SE3
from mjassist.grasping.grasps import Method
from mjassist.grasping.spatial_antipodal import SpatialGraspSet
from mjassist.grasping.spatial_contact_model import SpatialContactModel
from mjassist.grasping.spatial_filters import SpatialCollisionChecker
from mjassist.grasping.spatial_generate import generate_spatial_grasps
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.perception.sense import spatial_point_cloud
from mjassist.perception.surface3d import estimate_spatial_features
from mjassist.scene.spatial_scene import SpatialScene

STEP_M = REACH_SPEED_M_S * CONTROL_DT_S
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])  # fingers down, closing along world x
WALL_TOP_M = 0.205  # the wall's height as built (it settles by about 0.2 mm)
FINE_STEP_M = 1e-3


def box(name: str, xy: tuple[float, float], half: tuple[float, float, float]) -> str:
    return (
        f'<body name="{name}" pos="{xy[0]} {xy[1]} {half[2]}"><freejoint/>'
        f'<geom type="box" size="{half[0]} {half[1]} {half[2]}" mass="0.1"/></body>'
    )


@pytest.fixture(scope="module")
def walled(tmp_path_factory: pytest.TempPathFactory) -> SpatialScene:
    """A 0.205 m wall (x in [0.13, 0.165] m, y in [-0.05, 0.05] m) and a 4 x 4 x 5 cm block at
    (-0.12, 0.08) m."""
    path = Path(tmp_path_factory.mktemp("spatial_trajectory")) / "objects.xml"
    wall = box("wall", (0.1475, 0.0), (0.0175, 0.05, WALL_TOP_M / 2))
    block = box("block", (-0.12, 0.08), (0.02, 0.02, 0.025))
    path.write_text(f"<mujoco><worldbody>{wall}{block}</worldbody></mujoco>")
    return SpatialScene.from_mjcf(path)


@pytest.fixture(scope="module")
def clutter() -> tuple[SpatialScene, SpatialGraspSet]:
    """A generated 10-object scene (a development seed) and its KDE candidates, as the grasps
    command makes them."""
    scene = SpatialScene.generate(1, n_objects=10)
    cloud = spatial_point_cloud(scene)
    features = estimate_spatial_features(cloud)
    grasps = generate_spatial_grasps(scene, features, SpatialContactModel.from_demo("pinch"), cloud, seed=1)
    return scene, grasps


def candidate(
    scene: SpatialScene, position: object, quat: object, aperture_m: float
) -> SpatialGraspCandidate:
    pose = np.concatenate([np.asarray(position, float), np.asarray(quat, float)])
    return SpatialGraspCandidate(pose, aperture_m, np.zeros((2, 3)), 0.0, Method.KDE, hand=scene.hand)


def one(bank: SpatialTrajectoryBank, i: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = bank.lengths[i]
    return bank.poses[i, :n], bank.velocities[i, :n], bank.apertures[i, :n]


def home(scene: SpatialScene) -> np.ndarray:
    return scene.gripper.tcp_pose(scene.new_data())


def assert_spacing(poses: np.ndarray, corners: list[np.ndarray]) -> None:
    """Steps of STEP_M, a shorter one only where a leg ends (at one of its ``corners``)."""
    steps = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)
    assert np.all(steps <= STEP_M + 1e-12)
    for i in np.flatnonzero(steps < STEP_M - 1e-9):
        assert any(np.array_equal(poses[i + 1, :3], c) for c in corners), f"short step {i} ends mid-leg"


def assert_unit_canonical(poses: np.ndarray) -> None:
    np.testing.assert_allclose(np.linalg.norm(poses[..., 3:], axis=-1), 1.0, atol=1e-12)
    assert np.all(poses[..., 3] >= 0.0)


def fine_penetrations(scene: SpatialScene, poses: np.ndarray, apertures: np.ndarray) -> np.ndarray:
    """The planned path re-checked every FINE_STEP_M of any gripper point's motion (the hand's
    exact reach, interpolated by the geometry's own SE(3) interpolation)."""
    d = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)
    turn = SE3.rotation_distance(poses[:-1], poses[1:])
    n = np.maximum(np.ceil((d + scene.hand.reach_m * turn + np.abs(np.diff(apertures))) / FINE_STEP_M), 1)
    fine, fine_a = [poses[-1:]], [apertures[-1:]]
    for i, k in enumerate(n.astype(int)):
        s = np.arange(k) / k
        fine.append(SE3.interpolate(poses[i], poses[i + 1], s))
        fine_a.append(apertures[i] + s * (apertures[i + 1] - apertures[i]))
    return SpatialCollisionChecker(scene).penetrations_m(np.vstack(fine), np.concatenate(fine_a))


def assert_collision_free(scene: SpatialScene, bank: SpatialTrajectoryBank) -> None:
    tolerance = SpatialCollisionChecker(scene).tolerance_m
    for i in range(len(bank)):
        poses, _, apertures = one(bank, i)
        assert fine_penetrations(scene, poses, apertures).max() <= tolerance, f"trajectory {i}"


def lowest_point_z(scene: SpatialScene, pose: np.ndarray, aperture_m: float) -> float:
    """The lowest corner (m) of the hand's colliding boxes at ``pose``, from MuJoCo's kinematics."""
    data = scene.new_data()
    scene.gripper.set_pose(data, pose, aperture_m)
    mujoco.mj_kinematics(scene.model, data)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    low = np.inf
    for g in scene.gripper.geom_ids:
        if scene.model.geom_contype[g] or scene.model.geom_conaffinity[g]:
            corners = (
                data.geom_xpos[g] + (signs * scene.model.geom_size[g]) @ data.geom_xmat[g].reshape(3, 3).T
            )
            low = min(low, float(corners[:, 2].min()))
    return low


# --- geometry of a plan ---------------------------------------------------------------------------


def test_free_air_reach_is_two_straight_legs_at_the_control_rate(walled: SpatialScene) -> None:
    q = se3.quat_exp(np.array([0.4, -0.3, 1.2]))  # tilted 0.5 rad and turned about z
    c = candidate(walled, [-0.15, -0.12, 0.12], q, 0.05)
    bank, rejections = plan_spatial_trajectories(walled, [c])
    assert rejections == () and bank.schedules == (Schedule.LINEAR,) and bank.hand == walled.hand
    poses, velocities, apertures = one(bank)
    start = home(walled)
    np.testing.assert_array_equal(poses[0], start)
    np.testing.assert_array_equal(poses[-1], c.pose)
    assert_unit_canonical(poses)
    pre = c.pregrasp_pose(DEFAULT_PREGRASP_M)
    i_pre = int(np.argmin(np.linalg.norm(poses[:, :3] - pre[:3], axis=1)))
    np.testing.assert_allclose(poses[i_pre, :3], pre[:3], atol=1e-12)
    assert i_pre == int(np.ceil(np.linalg.norm(pre[:3] - start[:3]) / STEP_M))
    assert len(poses) - 1 - i_pre == int(np.ceil(DEFAULT_PREGRASP_M / STEP_M))
    assert_spacing(poses, [pre[:3], c.pose[:3]])
    # First leg: on the start-pre-grasp line; the rotation's angle from the start and to the grasp
    # and the aperture linear in the distance travelled (the geodesic, at a constant rate).
    d = pre[:3] - start[:3]
    rel = poses[: i_pre + 1, :3] - start[:3]
    np.testing.assert_allclose(np.cross(rel, d), 0.0, atol=1e-12)
    frac = np.linalg.norm(rel, axis=1) / np.linalg.norm(d)
    total = float(se3.quat_angle(start[3:], c.pose[3:]))
    first = poses[: i_pre + 1, 3:]
    np.testing.assert_allclose(se3.quat_angle(start[3:], first), frac * total, atol=1e-9)
    np.testing.assert_allclose(se3.quat_angle(first, c.pose[3:]), (1.0 - frac) * total, atol=1e-9)
    start_a = walled.gripper.aperture(walled.new_data())
    assert apertures[0] == start_a and apertures[-1] == c.open_aperture_m
    np.testing.assert_allclose(
        apertures[: i_pre + 1], start_a + frac * (c.open_aperture_m - start_a), atol=1e-12
    )
    # Approach leg: a straight pregrasp_distance_m along the approach axis, at the grasp's
    # orientation and open aperture.
    assert SE3.rotation_distance(poses[i_pre], c.pose) < 1e-9
    approach = poses[i_pre:, :3] - c.pose[:3]
    np.testing.assert_allclose(np.cross(approach, c.approach_axis), 0.0, atol=1e-12)
    along = approach @ c.approach_axis
    assert along[0] == pytest.approx(-DEFAULT_PREGRASP_M, abs=1e-12) and np.all(np.diff(along) > 0.0)
    np.testing.assert_array_equal(poses[i_pre:, 3:], np.repeat(c.pose[None, 3:], len(poses) - i_pre, 0))
    np.testing.assert_array_equal(apertures[i_pre:], c.open_aperture_m)
    # u_g: the forward differences over dt, at the speed on the legs, zero at the end.
    np.testing.assert_allclose(velocities[:-1], np.diff(poses[:, :3], axis=0) / CONTROL_DT_S, atol=1e-12)
    assert np.all(np.linalg.norm(velocities, axis=1) <= REACH_SPEED_M_S + 1e-9)
    np.testing.assert_array_equal(velocities[-1], 0.0)
    assert_collision_free(walled, bank)


def test_the_orientation_turns_the_short_way_from_either_sign_of_the_start(walled: SpatialScene) -> None:
    """The start given as -q (w < 0) of a rotation 0.3 rad from the grasp's: the first waypoint is
    its canonical form and the hand turns 0.3 rad, not 2 pi - 0.3, monotonically."""
    goal = se3.quat_exp(np.array([0.0, 0.0, 0.2]))
    c = candidate(walled, [-0.15, -0.12, 0.12], goal, 0.05)
    near = se3.quat_multiply(goal, se3.quat_exp(np.array([0.3, 0.0, 0.0])))
    start = np.array([0.1, -0.15, 0.25, *(-near)])
    bank, rejections = plan_spatial_trajectories(walled, [c], start_pose=start)
    assert rejections == ()
    poses = one(bank)[0]
    np.testing.assert_array_equal(poses[0], [0.1, -0.15, 0.25, *near])
    assert_unit_canonical(poses)
    turns = se3.quat_angle(poses[:-1, 3:], poses[1:, 3:])
    assert float(turns.sum()) == pytest.approx(0.3, abs=1e-9)
    assert np.all(np.diff(se3.quat_angle(poses[0, 3:], poses[:, 3:])) >= -1e-12)


def test_speed_and_rate_set_the_spacing(walled: SpatialScene) -> None:
    c = candidate(walled, [-0.15, -0.12, 0.12], IDENTITY, 0.05)
    bank, _ = plan_spatial_trajectories(walled, [c], speed_m_s=0.2, dt_s=0.01, pregrasp_distance_m=0.0)
    poses, velocities, _ = one(bank)
    steps = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)
    np.testing.assert_allclose(steps[:-1], 0.002, rtol=1e-9)
    np.testing.assert_array_equal(poses[-1], c.pose)
    assert bank.dt_s == 0.01 and np.linalg.norm(velocities, axis=1).max() <= 0.2 * (1 + 1e-9)


def test_padding_repeats_the_last_waypoint_and_a_grasp_set_plans_alike(walled: SpatialScene) -> None:
    near = candidate(walled, [0.05, -0.15, 0.25], IDENTITY, 0.05)
    far = candidate(walled, [-0.2, -0.15, 0.1], se3.quat_exp(np.array([0.0, 0.3, 0.0])), 0.03)
    bank, rejections = plan_spatial_trajectories(walled, [near, far])
    assert rejections == () and bank.lengths[0] < bank.lengths[1] and np.all(bank.lengths >= 2)
    T = bank.poses.shape[1]
    assert bank.lengths.max() == T
    last = bank.poses[np.arange(len(bank)), bank.lengths - 1]
    pad = ~bank.valid
    np.testing.assert_array_equal(bank.poses[pad], np.repeat(last, T - bank.lengths, axis=0))
    np.testing.assert_array_equal(
        bank.apertures[pad], np.repeat(bank.apertures[0, bank.lengths[0] - 1], pad.sum())
    )
    np.testing.assert_array_equal(bank.velocities[pad], 0.0)
    np.testing.assert_array_equal(bank.steps_to_go[:, 0], bank.lengths - 1)
    assert np.all(bank.steps_to_go[pad] == 0)
    assert not bank.poses.flags.writeable and not bank.velocities.flags.writeable
    as_set, set_rejections = plan_spatial_trajectories(walled, SpatialGraspSet((near, far), Method.KDE))
    np.testing.assert_array_equal(as_set.poses, bank.poses)
    assert as_set.grasps == (near, far) and set_rejections == ()


# --- schedules ------------------------------------------------------------------------------------


def test_dogleg_lifts_over_the_wall_the_straight_line_hits(walled: SpatialScene) -> None:
    """From low beside the wall to a tilted grasp behind it: up, across turning, down, in."""
    c = candidate(walled, [-0.02, 0.0, 0.1], se3.quat_exp(np.array([0.5, 0.4, 0.3])), 0.04)
    start = np.array([0.25, 0.0, 0.08, *IDENTITY])
    pre = c.pregrasp_pose(DEFAULT_PREGRASP_M)
    checker = SpatialCollisionChecker(walled)
    # Truth: the straight first leg (with any schedule of the turn) passes through the wall.
    f = np.linspace(0.0, 1.0, 300)
    line = np.column_stack([start[:3] + f[:, None] * (pre[:3] - start[:3]), np.tile(IDENTITY, (300, 1))])
    assert checker.collides(line, np.full(300, c.open_aperture_m)).any()
    bank, rejections = plan_spatial_trajectories(walled, [c], start_pose=start)
    assert rejections == () and bank.schedules == (Schedule.DOGLEG,)
    poses, velocities, apertures = one(bank)
    np.testing.assert_array_equal(poses[0], start)
    np.testing.assert_array_equal(poses[-1], c.pose)
    assert_unit_canonical(poses)
    z_via = poses[:, 2].max()
    high = np.flatnonzero(poses[:, 2] == z_via)
    up, down = high[0], high[-1]
    np.testing.assert_array_equal(poses[: up + 1, :2], np.repeat(start[None, :2], up + 1, 0))  # a lift
    np.testing.assert_array_equal(poses[down, :2], pre[:2])  # then right above the pre-grasp pose
    i_pre = len(poses) - 1 - int(np.ceil(DEFAULT_PREGRASP_M / STEP_M))
    np.testing.assert_array_equal(poses[down : i_pre + 1, :2], np.repeat(pre[None, :2], i_pre + 1 - down, 0))
    np.testing.assert_allclose(poses[i_pre, :3], pre[:3], atol=1e-12)  # straight down to it
    assert_spacing(poses, [np.array([*start[:2], z_via]), np.array([*pre[:2], z_via]), pre[:3], c.pose[:3]])
    # The turn and the opening happen over the traverse, none during the lift or after it.
    np.testing.assert_array_equal(poses[: up + 1, 3:], np.repeat(start[None, 3:], up + 1, 0))
    np.testing.assert_array_equal(poses[down:, 3:], np.repeat(c.pose[None, 3:], len(poses) - down, 0))
    np.testing.assert_array_equal(apertures[: up + 1], apertures[0])
    np.testing.assert_array_equal(apertures[down:], c.open_aperture_m)
    # Over the traverse the hand's lowest point passes the clearance over the wall's top, and
    # touches down to it where the turn reaches lowest (the depth is measured, not guessed).
    wall = walled.objects[0]
    wall_top = float(wall.pose[2] + wall.size[2])
    assert wall_top == pytest.approx(WALL_TOP_M, abs=5e-4)
    lows = np.array(
        [
            lowest_point_z(walled, p, a)
            for p, a in zip(poses[up : down + 1], apertures[up : down + 1], strict=True)
        ]
    )
    assert lows.min() >= wall_top + SKYLINE_CLEARANCE_M - 2e-4
    assert lows.min() <= wall_top + SKYLINE_CLEARANCE_M + 1e-3
    np.testing.assert_allclose(velocities[:-1], np.diff(poses[:, :3], axis=0) / CONTROL_DT_S, atol=1e-12)
    assert_collision_free(walled, bank)
    # From the home pose, above the wall, the straight line clears it.
    assert plan_spatial_trajectories(walled, [c])[0].schedules == (Schedule.LINEAR,)


def test_early_schedule_narrows_the_hand_before_the_wall(walled: SpatialScene) -> None:
    """Straight down with the TCP 3.5 cm right of the wall's face (x = 0.165 m): narrowing from
    0.095 m over the whole leg, the left finger's outer side cuts into the wall's top edge by
    3.6 mm; narrowed to the open 0.04 m within the first 30 %, it passes 8 mm clear."""
    c = candidate(walled, [0.2, 0.0, 0.17], IDENTITY, 0.032)
    assert c.open_aperture_m == pytest.approx(0.04)
    start = np.array([0.2, 0.0, 0.26, *IDENTITY])
    f = np.linspace(0.0, 1.0, 400)
    line = np.column_stack([start[:3] + f[:, None] * (c.pose[:3] - start[:3]), np.tile(IDENTITY, (400, 1))])
    checker = SpatialCollisionChecker(walled)
    assert checker.collides(line, 0.095 + f * (c.open_aperture_m - 0.095)).any()  # truth: LINEAR hits
    bank, rejections = plan_spatial_trajectories(
        walled, [c], start_pose=start, start_aperture_m=0.095, pregrasp_distance_m=0.0
    )
    assert rejections == () and bank.schedules == (Schedule.EARLY,)
    poses, _, apertures = one(bank)
    np.testing.assert_array_equal(poses[:, :2], np.repeat(start[None, :2], len(poses), 0))
    assert apertures[0] == 0.095 and np.all(np.diff(apertures) <= 0.0)
    done = int(np.argmax(apertures == c.open_aperture_m))
    assert start[2] - poses[done, 2] == pytest.approx(EARLY_FRACTION * 0.09, abs=STEP_M)
    assert_collision_free(walled, bank)


def test_a_fast_turn_is_checked_between_waypoints(walled: SpatialScene) -> None:
    """A quarter turn about z within one 3 mm step, 4 cm off the wall's corner (at x = 0.13,
    y = -0.05 m) in x and y: the palm clears the wall at both waypoints but its corner sweeps
    through it halfway (about 5 mm deep), so LINEAR and EARLY fail between their waypoints and the
    dogleg turns higher up, while descending."""
    quarter = se3.quat_exp(np.array([0.0, 0.0, np.pi / 2]))
    c = candidate(walled, [0.09, -0.09, 0.155], quarter, 0.032)
    start = np.array([0.09, -0.09, 0.158, *IDENTITY])
    a = c.open_aperture_m
    checker = SpatialCollisionChecker(walled)
    # Truth: the two waypoints of the straight turn are clear, the turn between them is not.
    assert not checker.collides(np.stack([start, c.pose]), a).any()
    assert checker.collides(SE3.interpolate(start, c.pose, np.linspace(0.0, 1.0, 50)), a).any()
    bank, rejections = plan_spatial_trajectories(
        walled, [c], start_pose=start, start_aperture_m=a, pregrasp_distance_m=0.0
    )
    assert rejections == () and bank.schedules == (Schedule.DOGLEG,)
    assert bank.poses[0, :, 2].max() > WALL_TOP_M + SKYLINE_CLEARANCE_M
    assert_collision_free(walled, bank)


# --- rejections -----------------------------------------------------------------------------------


def test_a_blocked_approach_is_rejected_naming_the_object_and_the_rest_kept(walled: SpatialScene) -> None:
    block = walled.objects[1]
    free_a = candidate(walled, [-0.15, -0.12, 0.12], IDENTITY, 0.05)
    inside = candidate(walled, [block.pose[0], block.pose[1], 0.025], IDENTITY, 0.02)  # pads in the block
    free_b = candidate(walled, [0.05, -0.15, 0.2], se3.quat_exp(np.array([0.0, 0.0, 1.0])), 0.04)
    bank, rejections = plan_spatial_trajectories(walled, [free_a, inside, free_b])
    np.testing.assert_array_equal(bank.candidate_index, [0, 2])
    assert bank.grasps == (free_a, free_b) and len(bank.schedules) == 2
    np.testing.assert_array_equal(bank.poses[1, bank.lengths[1] - 1], free_b.pose)
    (r,) = rejections
    assert r.candidate_index == 1 and r.reason.startswith("approach leg collides: waypoint")
    assert f"into {block.name} by" in r.reason and r.reason.endswith(" mm")


def test_a_start_inside_an_object_rejects_every_candidate(walled: SpatialScene) -> None:
    block = walled.objects[1]
    grasps = [candidate(walled, [-0.15, -0.12, 0.12], IDENTITY, 0.05)] * 2
    start = [block.pose[0], block.pose[1], 0.025, *IDENTITY]
    bank, rejections = plan_spatial_trajectories(walled, grasps, start_pose=start, start_aperture_m=0.02)
    assert len(bank) == 0 and bank.poses.shape == (0, 1, 7) and len(rejections) == 2
    assert [r.candidate_index for r in rejections] == [0, 1]
    assert all(
        r.reason.startswith("start pose collides") and f"into {block.name}" in r.reason for r in rejections
    )


def test_no_schedule_clears_from_under_an_arch_and_each_failure_is_listed(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    """Under an arch (legs at x = 0.2 -+ 0.07 m, a top 0.15 m up) the straight lines leave
    through its leg and the dogleg's lift hits its top."""
    legs = "".join(f'<geom type="box" size="0.005 0.06 0.075" pos="{x} 0 0.075"/>' for x in (-0.07, 0.07))
    top = '<geom type="box" size="0.075 0.06 0.01" pos="0 0 0.16"/>'
    arch = f'<body name="arch" pos="0.2 0 0"><freejoint/>{legs}{top}</body>'
    path = Path(tmp_path_factory.mktemp("arch")) / "arch.xml"
    path.write_text(f"<mujoco><worldbody>{arch}</worldbody></mujoco>")
    scene = SpatialScene.from_mjcf(path)
    c = candidate(scene, [-0.05, 0.0, 0.08], IDENTITY, 0.05)
    bank, rejections = plan_spatial_trajectories(scene, [c], start_pose=[0.2, 0.0, 0.06, *IDENTITY])
    assert len(bank) == 0
    (r,) = rejections
    assert r.candidate_index == 0 and r.reason.startswith("no schedule clears: linear: waypoint")
    parts = r.reason.removeprefix("no schedule clears: ").split("; ")
    assert [p.split(":")[0] for p in parts] == [str(k) for k in Schedule]
    assert all(f"into {scene.objects[0].name} by" in p for p in parts)
    # The same grasp from the home pose, above the arch, is reached.
    assert len(plan_spatial_trajectories(scene, [c])[0]) == 1


# --- a generated scene ----------------------------------------------------------------------------


def test_generated_candidates_plan_collision_free_and_reproducibly(
    clutter: tuple[SpatialScene, SpatialGraspSet],
) -> None:
    scene, grasps = clutter
    start = np.array([0.33, 0.25, 0.05, *IDENTITY])  # low at the table's corner: every schedule is used
    bank, rejections = plan_spatial_trajectories(scene, grasps, start_pose=start)
    assert len(grasps) >= 30 and len(bank) + len(rejections) == len(grasps)
    assert len(bank) >= 0.8 * len(grasps) and all(r.reason for r in rejections)
    assert sorted([*bank.candidate_index.tolist(), *(r.candidate_index for r in rejections)]) == list(
        range(len(grasps))
    )
    kinds = collections.Counter(bank.schedules)
    assert kinds[Schedule.LINEAR] > 0 and kinds[Schedule.LINEAR] < len(bank)
    n_approach = int(np.ceil(DEFAULT_PREGRASP_M / STEP_M))
    start_a = scene.hand.clip_aperture(scene.gripper.aperture(scene.new_data()))
    for i, k in enumerate(bank.candidate_index):
        c = grasps[int(k)]
        poses, velocities, apertures = one(bank, i)
        assert bank.grasps[i] is c
        np.testing.assert_array_equal(poses[0], start)
        np.testing.assert_array_equal(poses[-1], c.pose)
        assert_unit_canonical(poses)
        steps = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)
        assert np.all(steps <= STEP_M + 1e-12)
        np.testing.assert_allclose(velocities[:-1], np.diff(poses[:, :3], axis=0) / CONTROL_DT_S, atol=1e-12)
        np.testing.assert_array_equal(velocities[-1], 0.0)
        i_pre = len(poses) - 1 - n_approach
        np.testing.assert_allclose(poses[i_pre, :3], c.pregrasp_pose(DEFAULT_PREGRASP_M)[:3], atol=1e-12)
        assert SE3.rotation_distance(poses[i_pre], c.pose) < 1e-9
        assert np.linalg.norm(poses[i_pre, :3] - c.pose[:3]) == pytest.approx(DEFAULT_PREGRASP_M, abs=1e-12)
        np.testing.assert_allclose(np.cross(poses[i_pre:, :3] - c.pose[:3], c.approach_axis), 0.0, atol=1e-12)
        assert apertures[0] == start_a and np.all(apertures[i_pre:] == c.open_aperture_m)
    assert_collision_free(scene, bank)
    # The same inputs give the same bank, bit for bit.
    again, again_rejections = plan_spatial_trajectories(scene, list(grasps), start_pose=start)
    for name in ("poses", "velocities", "apertures", "lengths", "candidate_index"):
        np.testing.assert_array_equal(getattr(again, name), getattr(bank, name))
    assert again.schedules == bank.schedules and again_rejections == rejections


# --- inputs ---------------------------------------------------------------------------------------


def test_no_candidates_give_an_empty_bank(walled: SpatialScene) -> None:
    bank, rejections = plan_spatial_trajectories(walled, [], dt_s=0.02)
    assert len(bank) == 0 and rejections == () and bank.dt_s == 0.02 and bank.hand == walled.hand
    assert bank.poses.shape == (0, 1, 7) and bank.velocities.shape == (0, 1, 3)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"speed_m_s": 0.0}, InvalidArgumentError, r"speed_m_s must be in \(0.0, 0.25\]"),
        ({"speed_m_s": 0.3}, InvalidArgumentError, "speed_m_s"),
        ({"speed_m_s": float("nan")}, InvalidArgumentError, "speed_m_s"),
        ({"speed_m_s": "fast"}, InvalidTypeError, "speed_m_s must be a real number"),
        ({"dt_s": 0.001}, InvalidArgumentError, r"dt_s must be in \[0.002, 0.2\]"),
        ({"dt_s": True}, InvalidTypeError, "dt_s"),
        ({"pregrasp_distance_m": -0.01}, InvalidArgumentError, "pregrasp_distance_m"),
        ({"pregrasp_distance_m": 0.3}, InvalidArgumentError, "pregrasp_distance_m"),
        ({"start_pose": [0.0, 0.0, 0.3]}, InvalidArgumentError, r"start_pose must be 7 .*shape \(3,\)"),
        (
            {"start_pose": [0.0, np.nan, 0.3, 1.0, 0.0, 0.0, 0.0]},
            InvalidArgumentError,
            "start_pose must be 7 finite",
        ),
        (
            {"start_pose": [0.0, 0.0, 0.3, 1.0, 0.1, 0.0, 0.0]},
            InvalidArgumentError,
            "unit quaternion.*norm 1.00499",
        ),
        ({"start_pose": "home"}, InvalidTypeError, "start_pose"),
        ({"start_aperture_m": 0.2}, InvalidArgumentError, "start_aperture_m"),
    ],
)
def test_bad_arguments_raise(
    walled: SpatialScene, kwargs: dict[str, object], error: type[Exception], match: str
) -> None:
    c = candidate(walled, [-0.15, -0.12, 0.12], IDENTITY, 0.05)
    with pytest.raises(error, match=match):
        plan_spatial_trajectories(walled, [c], **kwargs)  # type: ignore[arg-type]


def test_bad_scene_or_grasps_raise(walled: SpatialScene) -> None:
    c = candidate(walled, [-0.15, -0.12, 0.12], IDENTITY, 0.05)
    with pytest.raises(InvalidTypeError, match="scene must be a SpatialScene; got str"):
        plan_spatial_trajectories("scene", [c])  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match=r"grasps\[1\] must be a SpatialGraspCandidate; got ndarray"):
        plan_spatial_trajectories(walled, [c, np.zeros(7)])  # type: ignore[list-item]
    with pytest.raises(InvalidTypeError, match="grasps must be a sequence of SpatialGraspCandidate"):
        plan_spatial_trajectories(walled, 3)  # type: ignore[arg-type]
    other = dataclasses.replace(walled.hand, max_speed_mps=0.3)
    with pytest.raises(InvalidArgumentError, match=r"grasps\[0\] is a grasp of another hand"):
        plan_spatial_trajectories(walled, [dataclasses.replace(c, hand=other)])


class _RidgeChecker:
    """A stand-in collision checker whose penetration is a ridge across the path: 1.2 mm deep at
    x = 7.5 mm, 0.1 mm shallower per mm on either side (so 0.95 mm, within the 1 mm tolerance,
    at the checks at 5 and 10 mm)."""

    tolerance_m = 1e-3

    def penetrations_m(self, poses: np.ndarray, apertures_m: np.ndarray) -> np.ndarray:
        return np.maximum(1.2e-3 - 0.1 * np.abs(poses[:, 0] - 7.5e-3), 0.0)


def test_a_hand_that_grazes_at_a_check_is_checked_finely_beside_it(
    clutter: tuple[SpatialScene, SpatialGraspSet],
) -> None:
    from mjassist.assistance.spatial_trajectory import _Planner

    scene, _ = clutter
    planner = _Planner(scene, np.array([0.0, 0.0, 0.3, *IDENTITY]), 0.05, STEP_M, DEFAULT_PREGRASP_M)
    planner.checker = _RidgeChecker()  # type: ignore[assignment]
    path = np.array([[0.0, 0.0, 0.3, *IDENTITY], [0.01, 0.0, 0.3, *IDENTITY]])  # 10 mm along x
    apertures = np.full(2, 0.05)
    coarse = planner.checker.penetrations_m(np.array([[0.0], [0.005], [0.01]]), apertures)
    assert np.all(coarse <= 1e-3) and coarse.max() > 0.5e-3  # every 5-mm check passes, grazing
    hit = planner.first_hit(path, apertures, 0, 1)
    # the first fine check past the tolerance: 6 mm along, 1.05 mm deep
    assert hit is not None and re.fullmatch(
        r"waypoint 0\.6 at \(0\.006, 0\.000, 0\.300, .*\): .* 1\.\d mm", hit
    )
    away = path.copy()
    away[:, 0] += 0.05  # the same motion 5 cm further on never touches the ridge
    assert planner.first_hit(away, apertures, 0, 1) is None
