"""Reach trajectories: geometry against known truth, schedules, collision-freedom and rejection."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from conftest import generated

import mjassist as mja
from mjassist.assistance.trajectory import (
    CONTROL_DT_S,
    DEFAULT_PREGRASP_M,
    REACH_SPEED_M_S,
    SKYLINE_CLEARANCE_M,
    Schedule,
    TrajectoryBank,
    plan_trajectories,
)
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry.se2 import wrap_angle
from mjassist.grasping.grasps import (
    CollisionChecker,
    GraspCandidate,
    Method,
    approach_axis,
)
from mjassist.scene.objects import PropSpec, ShapeKind, box_outline

STEP_M = REACH_SPEED_M_S * CONTROL_DT_S
HOME = np.array([0.0, 0.3, 0.0])


def box(half_width: float, half_height: float) -> PropSpec:
    return PropSpec(ShapeKind.BOX, np.array([half_width, half_height]), box_outline(half_width, half_height))


@functools.cache
def wall_scene() -> mja.Scene:
    """A 0.165 m wall (object_0, x in [0.03, 0.06] m) left of a 4 cm box (object_1) at x = 0.2 m."""
    return mja.Scene.from_props([box(0.015, 0.0825), box(0.02, 0.02)], [(0.045, 0.0), (0.2, 0.0)])


def candidate(pose, aperture_m: float) -> GraspCandidate:
    return GraspCandidate(np.array(pose, float), aperture_m, np.zeros((2, 2)), 0.0, Method.KDE)


def box_grasp() -> GraspCandidate:
    """A top pinch of the short box: fingertips a radius off its side faces, TCP at its centre."""
    x, z, _ = wall_scene().objects[1].pose
    return candidate([x, z, 0.0], 0.04 + 2 * wall_scene().hand.fingertip_radius_m)


def one(bank: TrajectoryBank, i: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = bank.lengths[i]
    return bank.states[i, :n], bank.velocities[i, :n], bank.apertures[i, :n]


def assert_collision_free(scene: mja.Scene, bank: TrajectoryBank) -> None:
    checker = CollisionChecker(scene)
    for i in range(len(bank)):
        states, _, apertures = one(bank, i)
        assert not checker.collides(states, apertures).any()


def test_straight_legs_at_the_control_rate() -> None:
    """In free air: start, evenly spaced line to the pre-grasp pose, then down the approach axis."""
    c = candidate([0.25, 0.15, 0.5], 0.05)
    bank, rejections = plan_trajectories(wall_scene(), [c], start_pose=[-0.2, 0.28, 0.0])
    assert rejections == () and bank.schedules == (Schedule.LINEAR,)
    states, velocities, apertures = one(bank)
    np.testing.assert_array_equal(states[0], [-0.2, 0.28, 0.0])
    np.testing.assert_array_equal(states[-1], c.pose)
    assert apertures[0] == 0.10 and apertures[-1] == c.open_aperture_m  # settled home aperture
    pre = c.pregrasp_pose(DEFAULT_PREGRASP_M)
    i_pre = int(np.argmin(np.linalg.norm(states[:, :2] - pre[:2], axis=1)))
    np.testing.assert_allclose(states[i_pre], pre, atol=1e-12)
    steps = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1)
    full = np.ones(len(steps), bool)
    full[[i_pre - 1, -1]] = False  # each leg's last step takes what is left of it
    np.testing.assert_allclose(steps[full], STEP_M, rtol=1e-9)
    assert np.all(steps <= STEP_M * (1 + 1e-9))
    assert i_pre == int(np.ceil(np.linalg.norm(pre[:2] - states[0, :2]) / STEP_M))
    assert len(states) - 1 - i_pre == int(np.ceil(DEFAULT_PREGRASP_M / STEP_M))
    # First leg: on the start-pre-grasp line, theta and aperture linear in the distance travelled.
    d = pre[:2] - states[0, :2]
    rel = states[: i_pre + 1, :2] - states[0, :2]
    np.testing.assert_allclose(rel[:, 0] * d[1] - rel[:, 1] * d[0], 0.0, atol=1e-12)
    frac = np.linalg.norm(rel, axis=1) / np.linalg.norm(d)
    np.testing.assert_allclose(states[: i_pre + 1, 2], 0.5 * frac, atol=1e-12)
    np.testing.assert_allclose(apertures[: i_pre + 1], 0.10 + frac * (c.open_aperture_m - 0.10), atol=1e-12)
    # Approach leg: on the approach axis through the grasp, at the grasp theta and open aperture.
    rel = states[i_pre:, :2] - c.pose[:2]
    axis = approach_axis(c.pose[2])
    np.testing.assert_allclose(rel[:, 0] * axis[1] - rel[:, 1] * axis[0], 0.0, atol=1e-12)
    assert np.all(rel @ axis <= 1e-12)  # behind the grasp, moving toward it
    np.testing.assert_allclose(states[i_pre:, 2], c.pose[2], atol=1e-12)
    np.testing.assert_allclose(apertures[i_pre:], c.open_aperture_m, atol=1e-12)
    # u_g: the waypoints' forward differences over dt, speed on the legs, zero at the end.
    np.testing.assert_allclose(velocities[:-1], np.diff(states[:, :2], axis=0) / CONTROL_DT_S, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(velocities[:-1][full], axis=1), REACH_SPEED_M_S, rtol=1e-9)
    np.testing.assert_array_equal(velocities[-1], 0.0)


def test_speed_and_rate_set_the_spacing() -> None:
    c = candidate([0.25, 0.15, 0.0], 0.05)
    bank, _ = plan_trajectories(wall_scene(), [c], speed_m_s=0.2, dt_s=0.01, pregrasp_distance_m=0.0)
    states, velocities, _ = one(bank)
    steps = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1)
    np.testing.assert_allclose(steps[:-1], 0.002, rtol=1e-9)
    np.testing.assert_array_equal(states[-1], c.pose)
    assert bank.dt_s == 0.01 and np.abs(velocities).max() <= 0.2 * (1 + 1e-9)


def test_theta_turns_the_short_way_round() -> None:
    """From 3.0 rad to -3.0 rad is 0.28 rad counter-clockwise through pi, not 6 rad back through 0."""
    c = candidate([0.25, 0.25, -3.0], 0.05)
    bank, rejections = plan_trajectories(wall_scene(), [c], start_pose=[-0.2, 0.3, 3.0])
    assert rejections == ()
    theta = one(bank)[0][:, 2]
    assert theta[0] == 3.0 and theta[-1] == -3.0
    turns = wrap_angle(np.diff(theta))
    assert np.all(turns >= 0.0) and np.sum(turns) == pytest.approx(2 * np.pi - 6.0)
    assert np.all(np.abs(theta) >= 3.0 - 1e-12) and np.all(np.abs(theta) <= np.pi)


def test_dogleg_clears_a_wall_the_straight_line_hits() -> None:
    scene, c = wall_scene(), box_grasp()
    start = np.array([-0.15, 0.12, 0.0])
    pre = c.pregrasp_pose(DEFAULT_PREGRASP_M)
    # Truth: the straight first leg passes through the wall.
    line = start + np.linspace(0.0, 1.0, 200)[:, None] * (pre - start)
    assert CollisionChecker(scene).collides(line, np.full(len(line), c.open_aperture_m)).any()
    bank, rejections = plan_trajectories(scene, [c], start_pose=start)
    assert rejections == () and bank.schedules == (Schedule.DOGLEG,)
    states, velocities, apertures = one(bank)
    np.testing.assert_array_equal(states[0], start)
    np.testing.assert_array_equal(states[-1], c.pose)
    # Up, across over the wall with clearance, down to the pre-grasp pose, in along the approach.
    top = states[:, 1].max()
    wall_top = scene.objects[0].outline_world()[:, 1].max()
    assert top >= wall_top + SKYLINE_CLEARANCE_M + scene.hand.fingertip_radius_m - 1e-9
    high = np.isclose(states[:, 1], top)
    assert np.allclose(states[: np.argmax(high) + 1, 0], start[0])  # a vertical lift first
    assert np.allclose(states[len(states) - 1 - np.argmax(high[::-1]) :, 0], c.pose[0])  # then down
    assert np.all(np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1) <= STEP_M * (1 + 1e-9))
    np.testing.assert_allclose(velocities[:-1], np.diff(states[:, :2], axis=0) / CONTROL_DT_S, atol=1e-12)
    assert apertures[-1] == c.open_aperture_m
    assert_collision_free(scene, bank)
    # From the home pose, high above the wall, the straight line clears it.
    home_bank, _ = plan_trajectories(scene, [c])
    assert home_bank.schedules == (Schedule.LINEAR,)
    np.testing.assert_array_equal(home_bank.states[0, 0], HOME)


def test_early_schedule_narrows_the_hand_before_the_wall() -> None:
    """Straight down beside a wall (x in [0.125, 0.155] m, 0.205 m tall): closing from 0.12 m over
    the whole leg, the left fingertip (centre at x = 0.154 m at the wall's top) cuts into it;
    closed to the open 0.064 m within the first 30 %, it passes 5 mm clear (centre at 0.168 m)."""
    scene = mja.Scene.from_props([box(0.015, 0.1025)], [(0.14, 0.0)])
    c = candidate([0.2, 0.15, 0.0], 0.056)
    start = np.array([0.2, 0.26, 0.0])
    # Truth: closing linearly over the whole leg collides.
    frac = np.linspace(0.0, 1.0, 200)
    line = start + frac[:, None] * (c.pose - start)
    assert CollisionChecker(scene).collides(line, 0.12 + frac * (c.open_aperture_m - 0.12)).any()
    bank, rejections = plan_trajectories(
        scene, [c], start_pose=start, start_aperture_m=0.12, pregrasp_distance_m=0.0
    )
    assert rejections == () and bank.schedules == (Schedule.EARLY,)
    states, _, apertures = one(bank)
    np.testing.assert_allclose(states[:, 0], 0.2, atol=1e-15)
    assert apertures[0] == 0.12 and np.all(np.diff(apertures) <= 0.0)
    done = np.argmax(apertures == c.open_aperture_m)
    assert start[1] - states[done, 1] == pytest.approx(0.3 * 0.11, abs=STEP_M)
    assert_collision_free(scene, bank)


def test_blocked_candidates_are_rejected_and_the_rest_kept() -> None:
    scene = wall_scene()
    free_a, free_b = candidate([0.25, 0.15, 0.3], 0.05), candidate([-0.2, 0.2, -0.2], 0.06)
    x, z, _ = scene.objects[1].pose
    inside = candidate([x, z, 0.0], 0.02)  # fingertips inside the short box
    into_wall = candidate([0.045, 0.1, 0.0], 0.02)  # the grasp pose is inside the wall
    bank, rejections = plan_trajectories(scene, [free_a, inside, free_b, into_wall])
    np.testing.assert_array_equal(bank.candidate_index, [0, 2])
    assert bank.grasps == (free_a, free_b)
    np.testing.assert_array_equal(bank.states[1, bank.lengths[1] - 1], free_b.pose)
    assert [r.candidate_index for r in rejections] == [1, 3]
    assert rejections[0].reason.startswith("approach leg collides: waypoint")
    assert "into object_1" in rejections[0].reason and "into object_0" in rejections[1].reason
    assert_collision_free(scene, bank)


def test_unreachable_over_a_wall_taller_than_the_gripper_reaches() -> None:
    """Behind a 0.7 m wall (the gripper's z reaches 0.6 m) no schedule clears."""
    scene = mja.Scene.from_props([box(0.015, 0.35)], [(-0.3, 0.0)])
    behind, front = candidate([-0.38, 0.1, 0.0], 0.04), candidate([0.1, 0.1, 0.0], 0.04)
    bank, rejections = plan_trajectories(scene, [behind, front])
    np.testing.assert_array_equal(bank.candidate_index, [1])
    (r,) = rejections
    assert r.candidate_index == 0 and r.reason.startswith("no schedule clears")
    assert all(f"{k}: waypoint" in r.reason for k in Schedule) and "into object_0" in r.reason


def test_a_colliding_start_rejects_everything() -> None:
    scene = wall_scene()
    x, z, _ = scene.objects[1].pose
    bank, rejections = plan_trajectories(
        scene,
        [box_grasp(), candidate([0.25, 0.15, 0.3], 0.05)],
        start_pose=[x, z, 0.0],
        start_aperture_m=0.02,
    )
    assert len(bank) == 0 and bank.states.shape == (0, 1, 3) and len(rejections) == 2
    assert all(r.reason.startswith("start pose collides") and "object_1" in r.reason for r in rejections)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_generated_candidates_plan(seed: int) -> None:
    scene = generated(seed)
    grasps = mja.generate_grasps(scene, mja.scan(scene), mja.ContactModel.from_demo("pinch"), seed=seed)
    bank, rejections = plan_trajectories(scene, grasps)
    assert len(bank) + len(rejections) == len(grasps)
    assert len(bank) >= 0.8 * len(grasps) and all(r.reason for r in rejections)
    assert sorted([*bank.candidate_index.tolist(), *(r.candidate_index for r in rejections)]) == list(
        range(len(grasps))
    )
    for i, k in enumerate(bank.candidate_index):
        assert bank.grasps[i] is grasps[k]
        np.testing.assert_array_equal(bank.states[i, 0], HOME)
        np.testing.assert_array_equal(bank.states[i, bank.lengths[i] - 1], grasps[k].pose)
    assert_collision_free(scene, bank)
    # Padding: the last waypoint repeated, no velocity, steps_to_go and valid from the lengths.
    T = bank.states.shape[1]
    assert bank.lengths.max() == T and np.all(bank.lengths >= 2)
    last = bank.states[np.arange(len(bank)), bank.lengths - 1]
    pad = ~bank.valid
    np.testing.assert_array_equal(bank.states[pad], np.repeat(last, T - bank.lengths, axis=0))
    np.testing.assert_array_equal(bank.velocities[pad], 0.0)
    np.testing.assert_array_equal(bank.steps_to_go[:, 0], bank.lengths - 1)
    assert np.all(bank.steps_to_go[pad] == 0) and np.all(np.diff(bank.steps_to_go, axis=1) <= 0)
    assert not bank.states.flags.writeable
    # The same inputs give the same bank, bit for bit.
    again, again_rejections = plan_trajectories(scene, list(grasps))
    for name in ("states", "velocities", "apertures", "lengths", "candidate_index"):
        np.testing.assert_array_equal(getattr(again, name), getattr(bank, name))
    assert again_rejections == rejections and again.schedules == bank.schedules


def test_empty_grasps_give_an_empty_bank() -> None:
    bank, rejections = plan_trajectories(wall_scene(), [], dt_s=0.02)
    assert len(bank) == 0 and rejections == () and bank.dt_s == 0.02
    assert bank.states.shape == (0, 1, 3) and bank.valid.shape == (0, 1)
    assert len(TrajectoryBank.empty()) == 0 and TrajectoryBank.empty().dt_s == CONTROL_DT_S


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"speed_m_s": 0.0}, InvalidArgumentError, "speed_m_s"),
        ({"speed_m_s": 0.6}, InvalidArgumentError, "speed_m_s"),
        ({"speed_m_s": float("nan")}, InvalidArgumentError, "speed_m_s"),
        ({"speed_m_s": "fast"}, InvalidTypeError, "speed_m_s"),
        ({"dt_s": 0.001}, InvalidArgumentError, "dt_s"),
        ({"dt_s": True}, InvalidTypeError, "dt_s"),
        ({"pregrasp_distance_m": -0.01}, InvalidArgumentError, "pregrasp_distance_m"),
        ({"pregrasp_distance_m": 0.3}, InvalidArgumentError, "pregrasp_distance_m"),
        ({"start_pose": [0.0, 0.3]}, InvalidArgumentError, "start_pose"),
        ({"start_pose": [0.0, np.inf, 0.0]}, InvalidArgumentError, "start_pose"),
        ({"start_pose": "home"}, InvalidTypeError, "start_pose"),
        ({"start_aperture_m": 0.2}, InvalidArgumentError, "start_aperture_m"),
        ({"start_aperture_m": 0.01}, InvalidArgumentError, "start_aperture_m"),
    ],
)
def test_bad_arguments_raise(kwargs, error, match) -> None:
    with pytest.raises(error, match=match):
        plan_trajectories(wall_scene(), [box_grasp()], **kwargs)


def test_bad_scene_or_grasps_raise() -> None:
    with pytest.raises(InvalidTypeError, match="scene"):
        plan_trajectories("scene", [box_grasp()])  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match=r"grasps\[1\]"):
        plan_trajectories(wall_scene(), [box_grasp(), np.zeros(3)])  # type: ignore[list-item]
    with pytest.raises(InvalidTypeError, match="grasps"):
        plan_trajectories(wall_scene(), 3)  # type: ignore[arg-type]
