"""What the evaluation protocol asks of the assistant: one top speed, a way out (close and open
in every mode), the ablations (no pull, no homing), near-duplicates merged, and Javdani et al.'s
hindsight belief and action against their definitions."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from test_api_validation import BANK, GOALS, START
from test_arbitration import estimate, setup

from mjassist.assistance.arbitration import HindsightArbitration
from mjassist.assistance.assist import TOP_SPEED_M_S, Assistant
from mjassist.assistance.command import UserInput
from mjassist.assistance.intent import IntentEstimator
from mjassist.assistance.plan import merge_near_duplicates
from mjassist.grasping.grasps import GraspCandidate, Method
from mjassist.names import MODES

ASSISTED = [m for m in MODES if m != "manual"]


@pytest.mark.parametrize("mode", MODES)
def test_every_mode_shares_the_keypads_top_speed(mode: str) -> None:
    assistant = Assistant(BANK, mode)
    pose = START.copy()
    assistant.reset(pose, 0.06)
    rng = np.random.default_rng(0)
    for _ in range(60):
        user = rng.uniform(-0.1, 0.1, 2)
        command, _ = assistant.step(pose + np.r_[rng.normal(0, 0.02, 2), 0.0], user)
        assert math.hypot(*command.velocity) <= TOP_SPEED_M_S * (1 + 1e-9)
    # A slower command keeps its value exactly; a faster one keeps its direction.
    fast = Assistant(BANK, "manual")
    fast.reset(START, 0.06)
    command, _ = fast.step(START, np.array([0.3, 0.4]))
    np.testing.assert_allclose(command.velocity, [0.06, 0.08])
    command, _ = fast.step(START, np.array([0.03, -0.04]))
    assert command.velocity.tolist() == [0.03, -0.04]


@pytest.mark.parametrize("mode", ASSISTED)
def test_the_user_can_close_and_open_in_every_mode(mode: str) -> None:
    assistant = Assistant(BANK, mode)
    assistant.reset(START, 0.06)
    command, info = assistant.step(START, UserInput(np.array([0.0, -0.1]), close=True))
    assert command.closing and "close" in info.events
    assert command.aperture_m == assistant.hand.min_aperture_m
    command, _ = assistant.step(START, UserInput(np.zeros(2), open=True))
    assert not command.closing


def _rest_at_goal(assistant: Assistant, k: int, steps: int = 40) -> tuple[list[tuple[str, ...]], bool]:
    """The hand carried along candidate k's waypoints with its velocities as the input (faster
    than the top speed: the hand is placed, not integrated), 2 mm short of the grasp at the end;
    then the keys released and the hand moved by the commands."""
    n = int(BANK.lengths[k])
    events, pose = [], BANK.states[k, 0].copy()
    assistant.reset(pose, 0.06)
    for i in range(n + steps):
        u = BANK.velocities[k, i] if i < n - 1 else np.zeros(2)
        command, info = assistant.step(pose, u)
        events.append(info.events)
        if command.closing:
            return events, True
        if i < n - 1:
            pose = BANK.states[k, i + 1] + np.array([0.0, 0.002 if i == n - 2 else 0.0, 0.0])
            pose[2] = command.theta_rad
        else:
            pose = np.array([*(pose[:2] + command.velocity * BANK.dt_s), command.theta_rad])
    return events, False


def test_without_homing_the_hand_closes_where_the_user_stopped() -> None:
    homing, closed = _rest_at_goal(Assistant(BANK, "greedy", close_precision_m=1e-9, settle_s=0.2), 1)
    plain, closed_plain = _rest_at_goal(Assistant(BANK, "greedy", home=False), 1)
    assert closed and closed_plain
    # With homing the close waits out the settle time; without it, it comes at once.
    assert len(plain) < len(homing)


def test_with_no_pull_the_system_still_sets_theta_and_the_fingers() -> None:
    assistant = Assistant(BANK, "bayes", pull=0.0)
    events, closed = _rest_at_goal(assistant, 0)
    assert closed
    assert assistant._theta == pytest.approx(GOALS[0, 2])  # turned to the grasp by the system
    assert all("engage" not in e for e in events)  # and no LQR pull ever engaged


def _grasp(x: float, z: float, theta: float, object_id: int) -> GraspCandidate:
    return GraspCandidate(
        np.array([x, z, theta]), 0.05, np.zeros((2, 2)), 0.0, Method.KDE, object_id=object_id
    )


def test_near_duplicates_on_one_object_merge_into_the_best_ranked() -> None:
    best = _grasp(0.0, 0.05, 0.0, 1)
    twin = _grasp(0.002, 0.05, math.radians(17.0), 1)  # 2 mm, 17 degrees: one grasp to a keypad
    other_side = _grasp(0.0, 0.05, math.radians(90.0), 1)  # another approach: kept
    far = _grasp(0.03, 0.05, 0.0, 1)  # 3 cm along: kept
    neighbour = _grasp(0.001, 0.05, 0.0, 2)  # on another object: kept
    assert merge_near_duplicates([best, twin, other_side, far, neighbour]) == [
        best,
        other_side,
        far,
        neighbour,
    ]
    assert merge_near_duplicates([twin, best]) == [twin]  # the better-ranked (first) survives


@functools.cache
def _estimator(beta: float = 100.0) -> IntentEstimator:
    return IntentEstimator(BANK, "hindsight", hindsight_beta_per_m=beta, cap=0.999999, hysteresis=0.0)


def _user_progress(hand: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """V_g(x + u dt) - V_g(x) per goal by its definition, both from the waypoint nearest the
    predicted position x + u dt: the path left from it cancels, the distances to it remain."""
    out = []
    for k in range(len(BANK)):
        xz = BANK.states[k, : BANK.lengths[k], :2]
        i = int(np.argmin(np.hypot(*(xz - predicted[:2]).T)))
        out.append(np.hypot(*(xz[i] - predicted[:2])) - np.hypot(*(xz[i] - hand[:2])))
    return np.array(out)


def test_the_hindsight_belief_is_the_soft_min_of_the_users_progress() -> None:
    est = _estimator(20.0)  # a belief short of the cap
    est.reset(START)
    pose, progress = START.copy(), np.zeros(len(BANK))
    for i in range(12):  # along candidate 2's line, at its own pace
        u = BANK.velocities[2, i]
        e = est.update(pose, u)
        progress += _user_progress(pose, pose[:2] + u * BANK.dt_s)
        pose = BANK.states[2, i + 1].copy()
    want = np.exp(-20.0 * (progress - progress.min()))
    np.testing.assert_allclose(e.costs, progress, atol=1e-9)
    np.testing.assert_allclose(e.belief, want / want.sum(), rtol=1e-9)
    assert e.selected == 2


def test_the_hindsight_belief_reads_the_users_input_not_the_assisted_motion() -> None:
    # The assistance has carried the hand to candidate 0's grasp; the user now presses toward
    # candidate 1's. The hand does not move (held there), yet the belief must follow the input.
    est = IntentEstimator(BANK, "hindsight", hysteresis=0.0)
    at_0 = BANK.grasps[0].pose.copy()
    est.reset(START)
    for i in range(BANK.lengths[0] - 1):
        est.update(BANK.states[0, i], BANK.velocities[0, i])
    assert est.selected == 0
    toward_1 = BANK.grasps[1].pose[:2] - at_0[:2]
    u = 0.1 * toward_1 / np.hypot(*toward_1)
    for _ in range(60):  # 2.4 s of pressing: the evidence of the 2 s reach to 0 is outweighed
        e = est.update(at_0, u)
    assert e.selected == 1 and e.belief[1] > 0.9


def test_the_hindsight_action_is_the_belief_weighted_action_toward_the_goals() -> None:
    rule = HindsightArbitration(setup())
    user = np.array([0.05, -0.02])
    # Uniform belief: nothing is known, the user drives.
    v, alpha = rule.arbitrate(user, estimate([1.0, 1.0, 1.0], belief=[1 / 3] * 3), 0)
    assert alpha == 0.0 and v.tolist() == user.tolist()
    # Certain of candidate 0: its trajectory velocity at the phase plus its LQR feedback.
    offset = [0.004 + 0.002j, 0j, 0j]
    est = estimate(
        [0.0, 1.0, 1.0], belief=[1.0, 0.0, 0.0], offset=offset, steps=[20, 20, 20], phase=[5, 5, 5]
    )
    v, alpha = rule.arbitrate(user, est, 0)
    gain = setup().gains.k_pos[20]
    want = BANK.velocities[0, 5] - gain * np.array([0.004, 0.002])
    assert alpha == 1.0
    np.testing.assert_allclose(v, want)
