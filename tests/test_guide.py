"""The approach guide against its definition (constructed corridors with known answers), in the
closed loop (a kinematic hand: a diagonal press and a late release), and the merge along one
approach line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_assist import bank_on
from test_protocol_assistance import _grasp

from mjassist.assistance.assist import Assistant
from mjassist.assistance.guide import ALIGN_RAD, FULL_GUIDE_M, LINE_UP_M, ApproachGuide
from mjassist.assistance.plan import merge_near_duplicates
from mjassist.assistance.trajectory import DEFAULT_PREGRASP_M
from mjassist.grasping.grasps import approach_axis

GAIN, RADIUS, DEPTH = 8.0, 0.02, 0.05


def _vertical_guide() -> ApproachGuide:
    """One candidate at the origin approached straight down (axis -z, across +x), 5 cm leg."""
    return ApproachGuide(
        np.zeros((1, 2)),
        np.zeros(1),
        np.array([[0.0, -1.0]]),
        np.array([[1.0, 0.0]]),
        np.array([DEPTH]),
        RADIUS,
        GAIN,
    )


def _at(x: float, z: float, theta: float = 0.0) -> np.ndarray:
    return np.array([x, z, theta])


def test_outside_the_corridor_or_without_assistance_the_velocity_is_untouched() -> None:
    guide, v = _vertical_guide(), np.array([0.07, -0.07])
    for where in (_at(0.021, 0.01), _at(-0.03, 0.0), _at(0.0, DEPTH + RADIUS + 1e-3)):
        assert guide.apply(where, v, 0, 1.0) is v
    assert guide.apply(_at(0.005, 0.01), v, 0, 0.0) is v


def test_deep_in_the_corridor_the_motion_across_is_replaced_by_feedback_onto_the_axis() -> None:
    guide, e = _vertical_guide(), 0.75 * LINE_UP_M
    # 1 cm above the grasp, 3 mm to the side, a diagonal key: across = -gain e, along kept.
    out = guide.apply(_at(e, 0.01), np.array([0.07, -0.07]), 0, 1.0)
    np.testing.assert_allclose(out, [-GAIN * e, -0.07])
    # Half the assistance weight: half way from the user's motion across to the feedback.
    half = guide.apply(_at(e, 0.01), np.array([0.07, -0.07]), 0, 0.5)
    np.testing.assert_allclose(half, [0.5 * 0.07 + 0.5 * -GAIN * e, -0.07])


def test_pushed_in_off_the_axis_the_hand_is_lined_up_before_it_goes_deeper() -> None:
    guide, down, e = _vertical_guide(), np.array([0.0, -0.1]), 0.01
    # 1 cm to the side, 3 cm back (where the fade-in alone would correct a third of the motion
    # across): held at its depth, the full feedback onto the axis.
    np.testing.assert_allclose(guide.apply(_at(e, 0.03), down, 0, 1.0), [-GAIN * e, 0.0])
    # Before the pre-grasp pose the fingers are still far from the target: nothing is lined up.
    np.testing.assert_allclose(guide.apply(_at(e, DEPTH + 0.005), down, 0, 1.0), down)
    # Half the assistance weight: half way, across and along.
    np.testing.assert_allclose(guide.apply(_at(e, 0.03), down, 0, 0.5), [-0.5 * GAIN * e, -0.05])
    # Lined up (within LINE_UP_M), the push goes in at full speed.
    np.testing.assert_allclose(guide.apply(_at(0.5 * LINE_UP_M, 0.03), down, 0, 1.0)[1], -0.1)
    # Moving out or sideways is not lined up: the fade-in lets the user leave.
    side = np.array([0.1, 0.0])
    fade = (0.03 - FULL_GUIDE_M) / (DEPTH - FULL_GUIDE_M)
    out = guide.apply(_at(e, 0.03), side, 0, 1.0)
    np.testing.assert_allclose(out, [0.1 + (1 - fade) * (-GAIN * e - 0.1), 0.0])


def test_the_guide_across_fades_in_from_the_pregrasp_pose() -> None:
    guide, v = _vertical_guide(), np.array([0.1, 0.0])
    assert guide.apply(_at(0.0, DEPTH), v, 0, 1.0)[0] == pytest.approx(0.1)  # at the pre-grasp: free
    assert guide.apply(_at(0.0, FULL_GUIDE_M), v, 0, 1.0)[0] == pytest.approx(0.0)  # fully guided
    mid = 0.5 * (DEPTH + FULL_GUIDE_M)
    assert guide.apply(_at(0.0, mid), v, 0, 1.0)[0] == pytest.approx(0.05)


def test_the_hand_goes_no_deeper_than_the_grasp_and_backs_out_freely() -> None:
    guide = _vertical_guide()
    down, up = np.array([0.0, -0.1]), np.array([0.0, 0.1])
    np.testing.assert_allclose(guide.apply(_at(0.0, 0.002), down, 0, 1.0), [0.0, -GAIN * 0.002])
    np.testing.assert_allclose(guide.apply(_at(0.0, 0.03), down, 0, 1.0), down)  # far: full speed
    np.testing.assert_allclose(guide.apply(_at(0.0, -0.003), down, 0, 1.0), [0.0, GAIN * 0.003])
    np.testing.assert_allclose(guide.apply(_at(0.0, 0.002), up, 0, 1.0), up)


def test_a_hand_still_turning_waits_at_the_pregrasp_pose() -> None:
    guide, down = _vertical_guide(), np.array([0.0, -0.1])
    off = ALIGN_RAD + 0.01
    # Above the pre-grasp pose it may come down to it; below it, it is held where it is.
    np.testing.assert_allclose(guide.apply(_at(0.0, DEPTH + 0.005, off), down, 0, 1.0), [0.0, -GAIN * 0.005])
    np.testing.assert_allclose(guide.apply(_at(0.0, 0.03, -off), down, 0, 1.0), [0.0, 0.0])
    np.testing.assert_allclose(guide.apply(_at(0.0, 0.03, ALIGN_RAD - 0.01), down, 0, 1.0), down)


def test_the_corridor_of_a_planned_bank_is_its_approach_leg() -> None:
    _, bank = bank_on(0)
    guide = ApproachGuide.from_bank(bank)
    np.testing.assert_allclose(guide.depth_m, DEFAULT_PREGRASP_M, atol=1e-9)
    thetas = np.array([g.pose[2] for g in bank.grasps])
    np.testing.assert_allclose(guide.axis, approach_axis(thetas))
    np.testing.assert_array_equal(guide.theta_rad, thetas)
    np.testing.assert_allclose(np.einsum("ij,ij->i", guide.axis, guide.across), 0.0, atol=1e-12)


def _press(bank, k: int, key: np.ndarray, *, guide: bool, late_s: float = 0.0, steps: int = 200, **options):
    """A kinematic hand on candidate k's trajectory to 3 cm short of its grasp, then ``key`` held
    (0.1 m/s) until the grasp is passed or reached, ``late_s`` longer, then released; returns
    the poses and whether and where it closed."""
    assistant = Assistant(bank, "greedy", guide=guide, **options)
    n = int(bank.lengths[k])
    grasp = bank.grasps[k].pose
    axis = approach_axis(grasp[2])
    i0 = n - 1 - round(0.03 / (0.1 * bank.dt_s))
    assistant.reset(bank.states[k, 0], 0.08)
    for i in range(i0):  # carried along the trajectory: the intent settles on k
        assistant.step(bank.states[k, i], bank.velocities[k, i])
    pose, poses, release_at = bank.states[k, i0].copy(), [], math.inf
    for i in range(steps):
        t = i * bank.dt_s
        if release_at == math.inf and float((pose[:2] - grasp[:2]) @ axis) >= -0.002:
            release_at = t + late_s
        user = key if t < release_at else np.zeros(2)
        command, _ = assistant.step(pose, user)
        if command.closing:
            return np.array(poses), pose
        pose = np.array([*(pose[:2] + command.velocity * bank.dt_s), command.theta_rad])
        poses.append(pose)
    return np.array(poses), None


def test_a_diagonal_press_stays_on_the_approach_and_closes_at_the_grasp() -> None:
    _, bank = bank_on(0)
    k = next(k for k in range(len(bank)) if abs(bank.grasps[k].pose[2]) < 0.2)  # near top-down
    grasp = bank.grasps[k].pose
    across = np.array([math.cos(grasp[2]), math.sin(grasp[2])])
    diagonal = 0.1 * np.array([1.0, -1.0]) / math.sqrt(2.0)
    guided, closed = _press(bank, k, diagonal, guide=True)
    free, _ = _press(bank, k, diagonal, guide=False)
    # Guided: within 1.5 mm of the approach line in the last 2 cm, closed within 1.5 mm of the grasp.
    last = guided[np.hypot(*(guided[:, :2] - grasp[:2]).T) < 0.02]
    assert np.abs((last[:, :2] - grasp[:2]) @ across).max() < 0.0015
    assert closed is not None and np.hypot(*(closed[:2] - grasp[:2])) < 0.0015
    # Unguided, the same press slides the hand more than 5 mm sideways on the way down.
    assert np.abs((free[:, :2] - grasp[:2]) @ across).max() > 0.005


def test_a_late_release_stops_at_the_grasp_not_past_it() -> None:
    _, bank = bank_on(0)
    k = next(k for k in range(len(bank)) if abs(bank.grasps[k].pose[2]) < 0.2)
    grasp = bank.grasps[k].pose
    axis = approach_axis(grasp[2])
    down = 0.1 * axis
    # A close tolerance nothing meets: the hand is left to where the press takes it.
    never = {"close_tolerance_m": 1e-9, "steps": 40}
    guided, _ = _press(bank, k, down, guide=True, late_s=0.3, **never)
    free, _ = _press(bank, k, down, guide=False, late_s=0.3, **never)
    assert ((guided[:, :2] - grasp[:2]) @ axis).max() < 0.001  # never more than 1 mm past the grasp
    assert ((free[:, :2] - grasp[:2]) @ axis).max() > 0.01  # 0.3 s late at 0.1 m/s: 2-3 cm past
    # With the usual tolerance the late press confirms the grasp and the fingers close on it.
    _, closed = _press(bank, k, down, guide=True, late_s=0.3)
    assert closed is not None and np.hypot(*(closed[:2] - grasp[:2])) < 0.0015


def test_grasps_on_one_approach_line_merge_into_the_best_ranked() -> None:
    best = _grasp(0.0, 0.05, 0.0, 1)
    deeper = _grasp(0.0, 0.025, 0.0, 1)  # 2.5 cm down the same line: one grasp to the user
    higher = _grasp(0.003, 0.08, 0.0, 1)  # 3 cm up, 3 mm across: merged too
    too_deep = _grasp(0.0, 0.015, 0.0, 1)  # 3.5 cm: kept
    beside = _grasp(0.015, 0.05, 0.0, 1)  # 1.5 cm across: kept
    assert merge_near_duplicates([best, deeper, higher, too_deep, beside]) == [best, too_deep, beside]
    # The line is the better-ranked candidate's: a tilted approach runs along its own axis.
    tilted = _grasp(0.0, 0.05, math.radians(30.0), 1)
    along = _grasp(*(np.array([0.0, 0.05]) - 0.02 * approach_axis(math.radians(30.0))), math.radians(30.0), 1)
    assert merge_near_duplicates([tilted, along]) == [tilted]


def test_a_grasp_with_another_further_in_on_its_line_is_marked() -> None:
    down, right = np.array([0.0, -1.0]), np.array([1.0, 0.0])
    # Candidate 0 at the origin; 1 3 cm further in on its line; 2 beside it, 3 cm off the line.
    guide = ApproachGuide(
        np.array([[0.0, 0.0], [0.001, -0.03], [0.03, -0.03]]),
        np.zeros(3),
        np.stack([down] * 3),
        np.stack([right] * 3),
        np.full(3, DEPTH),
        RADIUS,
        GAIN,
    )
    np.testing.assert_array_equal(guide.line_goes_on(), [True, False, False])
