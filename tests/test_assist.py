"""The assistant and intention detection, in kinematic closed loop with scripted operators on
generated candidates (the physics of trials comes with the trial runner)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from conftest import generated

import mjassist as mja
from mjassist.assistance.assist import MAX_SPEED_M_S, Assistant, Mode
from mjassist.assistance.command import UserInput
from mjassist.assistance.intent import IntentEstimator
from mjassist.assistance.trajectory import TrajectoryBank, plan_trajectories
from mjassist.errors import InvalidArgumentError
from mjassist.grasping.contact_model import ContactModel

SPEED = 0.1  # m/s: 4 mm per 0.04 s control step, the keypad's pace


@functools.cache
def bank_on(seed: int, n_objects: int = 8) -> tuple[mja.Scene, TrajectoryBank]:
    """Trajectories to the best KDE candidate of each object: which of two grasps on one object
    a user means cannot be told before their paths part (two grasps one above the other share
    the whole path to the upper one); ``test_full_bank_ends_on_the_intended_object`` covers the
    full set."""
    scene, full = full_bank_on(seed, n_objects)
    best: dict[int, int] = {}
    for k, g in enumerate(full.grasps):  # ranked best first
        best.setdefault(g.object_id, k)
    bank, _ = plan_trajectories(scene, [full.grasps[k] for k in sorted(best.values())])
    return scene, bank


@functools.cache
def full_bank_on(seed: int, n_objects: int = 8) -> tuple[mja.Scene, TrajectoryBank]:
    scene = generated(seed, n_objects)
    grasps = mja.generate_grasps(scene, mja.scan(scene), ContactModel.from_demo("pinch"), seed=seed)
    bank, _ = plan_trajectories(scene, grasps.candidates)
    return scene, bank


def head_for(pose: np.ndarray, bank: TrajectoryBank, k: int, reached_pre: bool) -> tuple[np.ndarray, bool]:
    """A user who aims straight at candidate k's pre-grasp pose, then down its approach."""
    grasp = bank.grasps[k]
    pre = grasp.pregrasp_pose(0.05)
    if not reached_pre and np.hypot(*(pose[:2] - pre[:2])) < 0.004:
        reached_pre = True
    goal = grasp.pose if reached_pre else pre
    d = goal[:2] - pose[:2]
    n = float(np.hypot(*d))
    if n < 1e-3:  # on target (within a millimetre): keys released
        return np.zeros(2), reached_pre
    return d / n * min(SPEED, n / bank.dt_s), reached_pre


def rollout(bank, mode, target, *, steps=250, switch_to=None, switch_at=None, start=None):
    """Kinematic closed loop: the hand follows the commanded velocity and theta exactly."""
    pose = np.array(bank.states[0, 0] if start is None else start, float)
    assistant = Assistant(bank, mode)
    assistant.reset(pose, 0.1)
    selected, infos, reached = [], [], False
    for i in range(steps):
        k = switch_to if switch_at is not None and i >= switch_at else target
        if switch_at is not None and i == switch_at:
            reached = False
        user, reached = head_for(pose, bank, k, reached)
        command, info = assistant.step(pose, user)
        pose = np.array([*(pose[:2] + command.velocity * bank.dt_s), command.theta_rad])
        selected.append(info.selected)
        infos.append(info)
        if command.closing:
            break
    return np.array(selected), infos, pose, command


@pytest.mark.parametrize("mode", ["greedy", "bayes"])
@pytest.mark.parametrize("seed", [0, 2, 4])
def test_selection_converges_to_the_candidate_the_user_heads_for(mode: str, seed: int) -> None:
    _, bank = bank_on(seed)
    assert len(bank) >= 3
    for k in range(len(bank)):
        selected, infos, pose, command = rollout(bank, mode, k)
        # Converged within 40 steps (1.6 s) and never left k afterwards; the grasp closed there.
        assert np.all(selected[40:] == k), (k, selected)
        assert command.closing and "close" in infos[-1].events
        assert np.hypot(*(pose[:2] - bank.grasps[k].pose[:2])) <= 0.005


@pytest.mark.parametrize("mode", ["greedy", "bayes"])
def test_full_bank_ends_on_the_intended_object(mode: str) -> None:
    """With every candidate in the bank, near-duplicates included, a user heading for one grasp
    closes on a grasp of the same object within 1.5 cm of it."""
    _, bank = full_bank_on(0)
    assert len(bank) >= 6
    for k in range(len(bank)):
        selected, _, _pose, command = rollout(bank, mode, k)
        final = bank.grasps[selected[-1]]
        assert command.closing and final.object_id == bank.grasps[k].object_id
        assert np.hypot(*(final.pose[:2] - bank.grasps[k].pose[:2])) <= 0.015


def test_paper_rule_as_written_is_recorded_not_tuned() -> None:
    """The paper's rule runs through the same loop; its success is recorded, not required."""
    _, bank = bank_on(0)
    outcomes = []
    for k in range(len(bank)):
        selected, _, pose, command = rollout(bank, "paper", k)
        assert selected.min() >= 0 and selected.max() < len(bank)
        outcomes.append(bool(command.closing) and np.hypot(*(pose[:2] - bank.grasps[k].pose[:2])) <= 0.005)
    assert len(outcomes) >= 3  # the figures are the study's (issue: trials), not a pass mark here


@pytest.mark.parametrize("mode", ["greedy", "bayes"])
def test_a_user_who_changes_target_midway_is_followed(mode: str) -> None:
    _, bank = bank_on(0)
    a, b = 0, 1
    selected, infos, pose, command = rollout(bank, mode, a, switch_to=b, switch_at=25, steps=400)
    assert np.any(selected[:25] == a)
    # Recovered within 2 s of the change, and the grasp closed on the new target.
    assert np.all(selected[25 + 50 :] == b)
    assert any("switch" in i.events for i in infos)
    assert command.closing and np.hypot(*(pose[:2] - bank.grasps[b].pose[:2])) <= 0.005


def test_input_along_the_trajectory_passes_and_input_off_it_is_corrected() -> None:
    _, bank = bank_on(0)
    k = 0
    i = bank.lengths[k] // 3
    on = bank.states[k, i]
    u_g = bank.velocities[k, i]
    assistant = Assistant(bank, "greedy")
    assistant.reset(bank.states[k, i - 1], 0.1)
    command, info = assistant.step(bank.states[k, i - 1], u_g)
    assert info.selected == k
    np.testing.assert_allclose(command.velocity, u_g, atol=1e-3 * SPEED)
    # One centimetre off, moving along: the command gains a component back toward the path.
    normal = np.array([-u_g[1], u_g[0]]) / np.hypot(*u_g)
    off = on.copy()
    off[:2] += 0.01 * normal
    command, info = assistant.step(off, u_g)
    correction = command.velocity - u_g
    assert info.weight > 0.5 and correction @ normal < -0.005
    # Far from every trajectory the weight falls to exactly 0 and the input passes unchanged.
    far = np.array([0.0, 0.55, 0.0])
    command, info = assistant.step(far, np.array([0.05, 0.0]))
    assert info.weight == 0.0 and "release" in info.events
    np.testing.assert_array_equal(command.velocity, [0.05, 0.0])


def test_perturbed_start_converges_onto_the_trajectory() -> None:
    _, bank = bank_on(0)
    k = 0
    start = bank.states[k, 0] + np.array([0.012, -0.008, 0.0])
    pose = start.copy()
    assistant = Assistant(bank, "greedy")
    assistant.reset(pose, 0.1)
    errors = []
    for _ in range(int(bank.lengths[k]) - 5):
        i = int(assistant.estimator.phase[k]) if assistant.estimator is not None else 0
        command, _info = assistant.step(pose, bank.velocities[k, i])
        pose = np.array([*(pose[:2] + command.velocity * bank.dt_s), command.theta_rad])
        errors.append(np.min(np.linalg.norm(bank.states[k, : bank.lengths[k], :2] - pose[:2], axis=1)))
    assert errors[0] > 0.01 and max(errors[-10:]) < 0.002


def test_theta_is_rate_limited_and_set_by_the_system() -> None:
    _, bank = bank_on(0)
    k = int(np.argmax([abs(g.pose[2]) for g in bank.grasps]))
    _, _infos, _, _ = rollout(bank, "greedy", k, steps=60)
    assistant = Assistant(bank, "greedy")
    pose = bank.states[k, 0].copy()
    assistant.reset(pose, 0.1)
    previous = pose[2]
    for _ in range(40):
        command, _ = assistant.step(pose, bank.velocities[k, 0])
        assert abs(command.theta_rad - previous) <= 2.0 * bank.dt_s + 1e-12
        previous = command.theta_rad
        pose = np.array([*(pose[:2] + command.velocity * bank.dt_s), command.theta_rad])


def test_manual_mode_passes_everything_through() -> None:
    _, bank = bank_on(0)
    assistant = Assistant(bank, "manual")
    assistant.reset(np.array([0.0, 0.3, 0.0]), 0.1)
    command, info = assistant.step(
        np.array([0.0, 0.3, 0.0]), UserInput(np.array([0.06, -0.08]), rotate_rad_s=1.0)
    )
    np.testing.assert_array_equal(command.velocity, [0.06, -0.08])  # at the top speed: as given
    assert command.theta_rad == pytest.approx(0.04) and command.aperture_m == 0.1 and info.weight == 0.0
    command, info = assistant.step(np.array([0.0, 0.3, 0.0]), UserInput(np.zeros(2), close=True))
    assert command.closing and command.aperture_m == pytest.approx(0.018) and "close" in info.events


def test_edge_inputs_give_sane_commands_and_bad_inputs_raise() -> None:
    _, bank = bank_on(0)
    for mode in Mode:
        assistant = Assistant(bank, mode)
        pose = bank.states[0, 0]
        assistant.reset(pose, 0.1)
        command, _ = assistant.step(pose, np.zeros(2))
        assert np.all(np.isfinite(command.ctrl))
        command, _ = assistant.step(pose, np.array([50.0, -50.0]))
        assert np.all(np.abs(command.velocity) <= MAX_SPEED_M_S)
        with pytest.raises(InvalidArgumentError, match="finite"):
            assistant.step(pose, np.array([np.nan, 0.0]))
        with pytest.raises(InvalidArgumentError, match="2 finite numbers"):
            assistant.step(pose, np.zeros(3))
        with pytest.raises(InvalidArgumentError, match="pose"):
            assistant.step(np.array([0.0, np.inf, 0.0]), np.zeros(2))
    with pytest.raises(InvalidArgumentError, match="choose one of"):
        Assistant(bank, "autopilot")
    with pytest.raises(InvalidArgumentError, match="choose one of"):
        IntentEstimator(bank, "psychic")


def test_empty_candidate_set_falls_back_to_manual() -> None:
    assistant = Assistant(TrajectoryBank.empty(), "bayes")
    assistant.reset(np.array([0.0, 0.3, 0.0]), 0.1)
    command, info = assistant.step(np.array([0.0, 0.3, 0.0]), np.array([0.1, 0.0]))
    assert "no_candidates" in info.events and info.mode is Mode.MANUAL and info.selected == -1
    np.testing.assert_array_equal(command.velocity, [0.1, 0.0])


def test_bayes_belief_is_capped_and_relaxes_while_idle() -> None:
    _, bank = bank_on(0)
    k = 0
    _, infos, _, _ = rollout(bank, "bayes", k, steps=60)
    beliefs = np.array([i.belief for i in infos])
    np.testing.assert_allclose(beliefs.sum(axis=1), 1.0)
    assert beliefs.max() <= 0.99 + 1e-12 and beliefs[-1, k] == pytest.approx(0.99)
    estimator = IntentEstimator(bank, "bayes")
    estimator.reset(bank.states[k, 0])
    for _ in range(30):
        estimator.update(bank.states[k, 0], bank.velocities[k, 0])
    peak = estimator.belief.max()
    for _ in range(100):
        est = estimator.update(bank.states[k, 0], np.zeros(2))
    assert est.belief.max() < peak and est.belief.max() - est.belief.min() < 0.2


def test_plan_assistance_bundles_the_bank_and_its_gains() -> None:
    scene = generated(2, 8)
    grasps = mja.generate_grasps(scene, mja.scan(scene), ContactModel.from_demo("pinch"), seed=2)
    plan = mja.plan_assistance(scene, grasps.candidates)
    merged = mja.merge_near_duplicates(grasps.candidates)
    assert len(plan.bank) + len(plan.rejections) == len(merged) < len(grasps)
    unmerged = mja.plan_assistance(scene, grasps.candidates, merge=False)
    assert len(unmerged.bank) + len(unmerged.rejections) == len(grasps)
    assert len(plan.gains) == plan.bank.states.shape[1]
    np.testing.assert_array_equal(
        plan.gains.k_pos, mja.solve_gains(mja.PAPER_SCHEDULE, 0.04, len(plan.gains)).k_pos
    )
    assistant = plan.assistant("bayes", pull=0.5)
    assert assistant.pull == 0.5 and assistant.gains is plan.gains


def test_pull_strength_scales_the_feedback() -> None:
    """pull = 0 leaves only the system's theta and fingers: the velocity is the user's."""
    _, bank = bank_on(0)
    pose = bank.states[0, bank.lengths[0] // 3] + np.array([0.01, 0.0, 0.0])
    # Half the trajectory's speed: the sum with the feedback stays below the top speed (no cap).
    user = 0.5 * bank.velocities[0, bank.lengths[0] // 3]
    corrections = []
    for pull in (0.0, 0.5, 1.0):
        assistant = Assistant(bank, "greedy", pull=pull)
        assistant.reset(pose, 0.1)
        command, info = assistant.step(pose, user)
        corrections.append(command.velocity - user)
        assert (
            info.weight == pytest.approx(pull * info.weight / max(pull, 1e-12))
            if pull
            else info.weight == 0.0
        )
    np.testing.assert_array_equal(corrections[0], 0.0)
    np.testing.assert_allclose(corrections[1], 0.5 * corrections[2], rtol=1e-9)


def test_blend_passes_input_through_until_one_candidate_leads() -> None:
    _, bank = bank_on(0)
    assistant = Assistant(bank, "blend")
    start = bank.states[0, 0]
    assistant.reset(start, 0.1)
    # At the shared start with no input every candidate explains the user equally: pass-through.
    command, info = assistant.step(start, np.zeros(2))
    assert info.weight == 0.0 and np.all(command.velocity == 0.0)
    _, infos, pose, command = rollout(bank, "blend", 0)
    weights = np.array([i.weight for i in infos])
    assert weights.max() > 0.3 and command.closing
    assert np.hypot(*(pose[:2] - bank.grasps[0].pose[:2])) <= 0.005
