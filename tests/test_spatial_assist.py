"""The 3D assistant on constructed banks: intent, arbitration, the guide, the orientation and
the fingers set by the system, checked against closed forms and the planar rules they restate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjassist.assistance.arbitration import (
    ARBITRATIONS,
    ArbitrationSetup,
)
from mjassist.assistance.intent import IntentEstimator, IntentMode
from mjassist.assistance.lqr import PAPER_SCHEDULE, closed_form_gain, solve_gains
from mjassist.assistance.spatial_arbitration import SPATIAL_ARBITRATIONS
from mjassist.assistance.spatial_assist import SpatialAssistant
from mjassist.assistance.spatial_command import SpatialUserInput, integrate_world_rate
from mjassist.assistance.spatial_guide import SpatialApproachGuide
from mjassist.assistance.spatial_intent import SpatialIntentEstimator, quat_angle_rad
from mjassist.assistance.spatial_plan import merge_spatial_near_duplicates, nearer_twin
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.assistance.trajectory import TrajectoryBank
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.grasps import GraspCandidate, Method
from mjassist.grasping.spatial_filters import symmetric_rotation_distance
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate, approach_axis
from mjassist.names import Mode

DT = 0.04
STEP = 0.004
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _grasp(position, quat=IDENTITY, object_id=0, score=0.0) -> SpatialGraspCandidate:
    pose = np.concatenate([np.asarray(position, float), se3.quat_normalize(np.asarray(quat, float))])
    axis = -se3.rotation_matrix(pose)[:, 2]
    close = se3.rotation_matrix(pose)[:, 0]
    contacts = np.stack([pose[:3] - 0.02 * close, pose[:3] + 0.02 * close]) + 0.0 * axis
    return SpatialGraspCandidate(pose, 0.04, contacts, score, Method.KDE, object_id)


def _line(a, b) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(1, math.ceil(np.linalg.norm(b - a) / STEP - 1e-9))
    s = np.minimum(np.arange(1, n + 1) * STEP / np.linalg.norm(b - a), 1.0)
    return np.vstack([a, a + s[:, None] * (b - a)])


def _bank(start, grasps, start_quat=IDENTITY, pre_m=0.05) -> SpatialTrajectoryBank:
    """Straight to the pre-grasp pose, then along the approach; slerp over the first leg."""
    rows = []
    for g in grasps:
        pre = g.pregrasp_pose(pre_m)[:3]
        first, second = _line(start, pre), _line(pre, g.pose[:3])[1:]
        s = np.linspace(0.0, 1.0, len(first))
        q = np.vstack([se3.slerp(start_quat, g.pose[3:], s), np.repeat(g.pose[None, 3:], len(second), 0)])
        p = np.vstack([first, second])
        a = np.concatenate(
            [np.interp(s, [0, 1], [0.08, g.open_aperture_m]), np.full(len(second), g.open_aperture_m)]
        )
        rows.append((p, q, a))
    T = max(len(r[0]) for r in rows)
    m = len(rows)
    poses, vel, ap = np.zeros((m, T, 7)), np.zeros((m, T, 3)), np.zeros((m, T))
    lengths = np.zeros(m, np.int64)
    for k, (p, q, a) in enumerate(rows):
        n = len(p)
        lengths[k] = n
        poses[k, :n, :3], poses[k, :n, 3:], ap[k, :n] = p, q, a
        poses[k, n:] = poses[k, n - 1]
        ap[k, n:] = a[-1]
        vel[k, : n - 1] = np.diff(p, axis=0) / DT
    return SpatialTrajectoryBank(poses, vel, ap, lengths, DT, np.arange(m), tuple(grasps))


START = np.array([0.0, 0.0, 0.25])
TILT = se3.quat_exp(np.array([0.0, 0.5, 0.0]))
GRASPS = (
    _grasp([0.15, 0.0, 0.05], TILT, object_id=0),
    _grasp([-0.15, 0.05, 0.05], IDENTITY, object_id=1),
    _grasp([0.0, -0.15, 0.05], IDENTITY, object_id=2),
)


@pytest.fixture(scope="module")
def bank() -> SpatialTrajectoryBank:
    return _bank(START, GRASPS)


def _pose(p, q=IDENTITY) -> np.ndarray:
    return np.concatenate([p, q])


def _drive(
    assistant: SpatialAssistant, bank, k, steps=400, user_speed=0.1, pause_at_end=True, release_m=None
):
    """A kinematic loop: the user heads for candidate k's pre-grasp then its grasp at 0.1 m/s
    (letting go ``release_m`` before the grasp along its approach, if given); the hand follows the
    command exactly. Returns the infos, the commands and the final pose."""
    g = bank.grasps[k]
    aim = [g.pregrasp_pose(0.05)[:3], g.pose[:3]]
    p, q = START.copy(), IDENTITY.copy()
    assistant.reset(_pose(p, q), 0.08)
    infos, commands = [], []
    for _ in range(steps):
        # on to the grasp once at the pre-grasp point or nearer the grasp than it (carried there)
        if len(aim) > 1 and (np.linalg.norm(aim[0] - p) <= 0.004 or np.linalg.norm(aim[1] - p) < 0.05):
            aim = aim[1:]
        target = aim[0]
        d = target - p
        n = float(np.linalg.norm(d))
        released = release_m is not None and float((p - g.pose[:3]) @ approach_axis(g.pose)) >= -release_m
        u = (
            np.zeros(3)
            if len(aim) == 1 and ((n < 0.002 and pause_at_end) or released)
            else d / max(n, 1e-12) * min(user_speed, n / DT)
        )
        command, info = assistant.step(_pose(p, q), u)
        infos.append(info)
        commands.append(command)
        p = p + command.velocity * DT
        q = command.quaternion
        if command.closing:
            break
    return infos, commands, _pose(p, q)


# -- the LQR bank in 3D -------------------------------------------------------------------------


def test_gain_table_is_the_3d_matrix_riccati_solution_per_axis():
    """The full 3D recursion (state p (3), control v (3), B = dt I, Q dt, R dt as matrices) gives
    K = k I with k the shared table's; and that table meets the closed form as dt -> 0."""
    n = 400
    gains = solve_gains(PAPER_SCHEDULE, DT, n)
    P = PAPER_SCHEDULE.p_final * np.eye(3)
    B = DT * np.eye(3)
    for i in range(1, n):
        tau = i * DT
        Q = np.diag(PAPER_SCHEDULE.Q(tau)[[0, 1, 1]]) * DT
        R = np.diag(PAPER_SCHEDULE.R(tau)[[0, 1, 0]]) * DT
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P)
        P = Q + P - K.T @ B.T @ P
        assert np.allclose(K, gains.k_pos[i] * np.eye(3), rtol=1e-12, atol=1e-14)
    fine = solve_gains(PAPER_SCHEDULE, 1e-3, 20_000)
    tau = np.array([0.5, 2.0, 10.0, 19.0])
    assert np.allclose(
        fine.k_pos[np.round(tau / 1e-3).astype(int)], closed_form_gain(PAPER_SCHEDULE, tau), atol=2e-3
    )
    assert fine.k_pos[-1] == pytest.approx((1 + math.sqrt(5)) / 2, abs=2e-3)


@pytest.mark.parametrize("mode", ["greedy", "paper"])
def test_filter_feedback_is_minus_k_times_the_predicted_offset_on_every_axis(bank, mode):
    est_mode = IntentMode(mode)
    estimator = SpatialIntentEstimator(bank, est_mode)
    p = bank.positions[0, 20] + np.array([0.004, -0.003, 0.002])
    estimator.reset(_pose(p))
    est = estimator.update(_pose(p), np.zeros(3))
    gains = solve_gains(PAPER_SCHEDULE, DT, bank.poses.shape[1])
    rule = SPATIAL_ARBITRATIONS[Mode(mode)](ArbitrationSetup(bank, gains, pull=1.0, basin_m=1e6))
    velocity, weight = rule.arbitrate(np.zeros(3), est, 0)
    k = gains.gain(est.steps_to_go[0])
    assert weight == pytest.approx(1.0)
    assert np.allclose(velocity, -k * est.offset[0], atol=1e-15)
    # the error contracts by (1 - K dt) per step on each axis
    assert np.allclose(est.offset[0] + velocity * DT, (1 - k * DT) * est.offset[0])


def _embed(poses2: np.ndarray) -> np.ndarray:
    """Planar (x, z, theta) poses as spatial ones: y = 0, rotation theta about -y."""
    q = se3.quat_exp(
        np.stack([np.zeros_like(poses2[..., 2]), -poses2[..., 2], np.zeros_like(poses2[..., 2])], -1)
    )
    return np.concatenate([poses2[..., :1], np.zeros_like(poses2[..., :1]), poses2[..., 1:2], q], -1)


@pytest.mark.parametrize("mode", ["paper", "greedy", "bayes", "blend", "hindsight"])
def test_spatial_rules_reduce_to_the_planar_ones_in_the_plane(mode):
    """A planar bank embedded at y = 0: the 3D estimator and arbitration give the planar numbers."""
    rng = np.random.default_rng(3)
    m, T = 4, 60
    states = np.zeros((m, T, 3))
    for k in range(m):
        end = np.array([rng.uniform(-0.2, 0.2), rng.uniform(0.02, 0.1), rng.uniform(-1, 1)])
        s = np.linspace(0, 1, T)[:, None]
        states[k] = np.array([0.0, 0.3, 0.0]) * (1 - s) + end * s
    vel2 = np.zeros((m, T, 2))
    vel2[:, :-1] = np.diff(states[..., :2], axis=1) / DT
    ap = np.full((m, T), 0.05)
    lengths = np.full(m, T)
    grasps2 = tuple(
        GraspCandidate(states[k, -1], 0.04, np.zeros((2, 2)), 0.0, Method.KDE, k) for k in range(m)
    )
    planar = TrajectoryBank(states, vel2, ap, lengths, DT, np.arange(m), grasps2)
    poses3 = _embed(states)
    vel3 = np.zeros((m, T, 3))
    vel3[..., 0], vel3[..., 2] = vel2[..., 0], vel2[..., 1]
    grasps3 = tuple(_grasp(poses3[k, -1, :3], poses3[k, -1, 3:], object_id=k) for k in range(m))
    spatial = SpatialTrajectoryBank(poses3, vel3, ap, lengths, DT, np.arange(m), grasps3)
    intent = ARBITRATIONS[Mode(mode)].intent
    e2 = IntentEstimator(planar, intent)
    e3 = SpatialIntentEstimator(spatial, intent)
    gains = solve_gains(PAPER_SCHEDULE, DT, T)
    a2 = ARBITRATIONS[Mode(mode)](ArbitrationSetup(planar, gains))
    a3 = SPATIAL_ARBITRATIONS[Mode(mode)](ArbitrationSetup(spatial, gains))
    pose2 = np.array([0.01, 0.29, 0.1])
    e2.reset(pose2)
    e3.reset(_embed(pose2))
    for i in range(40):
        u2 = np.array([0.06 * math.cos(i / 7), -0.08])
        pose2 = pose2 + np.array([u2[0], u2[1], 0.0]) * DT
        est2 = e2.update(pose2, u2)
        est3 = e3.update(_embed(pose2), np.array([u2[0], 0.0, u2[1]]))
        assert np.array_equal(est2.phase, est3.phase)
        assert est2.selected == est3.selected
        assert np.allclose(est2.costs, est3.costs, rtol=1e-9, atol=1e-12)
        assert np.allclose(est2.belief, est3.belief, rtol=1e-6, atol=1e-9)
        v2, w2 = a2.arbitrate(u2, est2, est2.selected)
        v3, w3 = a3.arbitrate(np.array([u2[0], 0.0, u2[1]]), est3, est3.selected)
        assert w3 == pytest.approx(w2, rel=1e-6, abs=1e-12)
        assert np.allclose(v3[[0, 2]], v2, atol=1e-9) and abs(v3[1]) < 1e-12


# -- intent ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["greedy", "bayes", "hindsight"])
@pytest.mark.parametrize("k", [0, 1, 2])
def test_heading_for_a_candidate_selects_it(bank, mode, k):
    assistant = SpatialAssistant(bank, mode)
    infos, _, _ = _drive(assistant, bank, k, steps=40)
    assert infos[-1].selected == k


def test_bayes_belief_concentrates_and_relaxes_when_idle(bank):
    est = SpatialIntentEstimator(bank, IntentMode.BAYES)
    p = START.copy()
    est.reset(_pose(p))
    u = bank.velocities[1, 0]
    for _ in range(15):
        e = est.update(_pose(p), u)
        p = p + u * DT
    assert e.belief[1] == pytest.approx(0.99)
    before = e.belief[1]
    for _ in range(20):
        e = est.update(_pose(p), np.zeros(3))
    assert 1 / 3 < e.belief[1] < before


def test_estimator_rejects_bad_input(bank):
    est = SpatialIntentEstimator(bank)
    with pytest.raises(InvalidArgumentError, match="unit length"):
        est.update(np.array([0, 0, 0.2, 2.0, 0, 0, 0]), np.zeros(3))
    with pytest.raises(InvalidArgumentError, match="7 finite"):
        est.update(np.array([np.nan, 0, 0.2, 1.0, 0, 0, 0]), np.zeros(3))
    with pytest.raises(InvalidArgumentError, match="3 finite"):
        est.update(_pose(START), np.array([0.1, 0.0]))
    with pytest.raises(InvalidTypeError, match="SpatialTrajectoryBank"):
        SpatialIntentEstimator("bank")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="unknown intent mode"):
        SpatialIntentEstimator(bank, "psychic")


# -- the assistant --------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["paper", "greedy", "bayes", "blend", "hindsight"])
def test_assisted_modes_set_orientation_and_fingers_and_close_at_the_grasp(bank, mode):
    assistant = SpatialAssistant(bank, mode)
    k = 0  # the tilted grasp: the system must turn the hand 0.5 rad about y
    infos, commands, final = _drive(assistant, bank, k)
    assert commands[-1].closing, f"{mode}: never closed"
    assert "close" in infos[-1].events
    g = bank.grasps[k]
    assert np.linalg.norm(final[:3] - g.pose[:3]) <= 0.005
    assert float(quat_angle_rad(commands[-1].quaternion, g.pose[3:])) < 1e-6
    assert commands[-1].aperture_m == pytest.approx(bank.hand.min_aperture_m)
    # while reaching, the fingers were opened to the candidate's open aperture
    assert commands[-2].aperture_m == pytest.approx(g.open_aperture_m)


def test_orientation_turns_no_faster_than_the_turn_rate(bank):
    assistant = SpatialAssistant(bank, "greedy", turn_rate_rad_s=0.5)
    _, commands, _ = _drive(assistant, bank, 0, steps=60)
    q = np.array([IDENTITY] + [c.quaternion for c in commands])
    steps = [float(quat_angle_rad(q[i], q[i + 1])) for i in range(len(q) - 1)]
    assert max(steps) <= 0.5 * DT + 1e-9


def test_manual_mode_is_the_users_hand(bank):
    assistant = SpatialAssistant(bank, "manual")
    assistant.reset(_pose(START), 0.08)
    rate = np.array([0.0, 0.0, 1.0])
    command, info = assistant.step(_pose(START), SpatialUserInput(np.array([0.1, 0, 0]), rate))
    assert np.allclose(command.velocity, [0.1, 0, 0])
    assert float(quat_angle_rad(command.quaternion, se3.quat_exp(rate * DT))) < 1e-9
    assert info.mode is Mode.MANUAL and info.selected == -1
    command, info = assistant.step(_pose(START), SpatialUserInput(np.zeros(3), close=True))
    assert command.closing and "close" in info.events


def test_world_rate_integration_matches_the_exponential():
    q0 = se3.quat_exp(np.array([0.3, -0.2, 0.5]))
    w = np.array([0.4, 1.0, -0.7])
    q1 = integrate_world_rate(q0, w, 0.1)
    expected = se3.quat_multiply(se3.quat_exp(w * 0.1), q0)
    assert float(quat_angle_rad(q1, expected)) < 1e-9


def test_speed_is_capped_at_the_keypads(bank):
    assistant = SpatialAssistant(bank, "bayes", pull=100.0)
    assistant.reset(_pose(START + np.array([0.03, 0.03, 0.0])), 0.08)
    command, _ = assistant.step(_pose(START + np.array([0.03, 0.03, 0.0])), np.array([0.1, 0.0, 0.0]))
    assert np.linalg.norm(command.velocity) <= 0.1 * (1 + 1e-12)


def test_leaving_lets_go_and_switches(bank):
    """Head for candidate 0, then turn toward candidate 1: the selection follows the user."""
    assistant = SpatialAssistant(bank, "bayes")
    p = START.copy()
    assistant.reset(_pose(p), 0.08)
    events = []
    for i in range(120):
        goal = bank.grasps[0 if i < 25 else 1].pregrasp_pose(0.05)[:3]
        d = goal - p
        u = d / np.linalg.norm(d) * 0.1
        command, info = assistant.step(_pose(p, assistant.quaternion), u)
        events += list(info.events)
        p = p + command.velocity * DT
    assert info.selected == 1
    assert "switch" in events


def test_no_candidates_falls_back_to_manual():
    empty = SpatialTrajectoryBank.empty()
    assistant = SpatialAssistant(empty, "bayes")
    assistant.reset(_pose(START), 0.08)
    command, info = assistant.step(_pose(START), np.array([0.0, 0.1, 0.0]))
    assert info.events == ("no_candidates",)
    assert np.allclose(command.velocity, [0, 0.1, 0])


def test_assistant_rejects_bad_options(bank):
    with pytest.raises(InvalidTypeError, match="SpatialTrajectoryBank"):
        SpatialAssistant(None, "greedy")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="unknown mode"):
        SpatialAssistant(bank, "autopilot")
    with pytest.raises(InvalidTypeError, match="unknown SpatialAssistant option"):
        SpatialAssistant(bank, "bayes", bogus=1)
    with pytest.raises(InvalidArgumentError, match="pull"):
        SpatialAssistant(bank, "bayes", pull=-1.0)


# -- the guide and the plan's helpers ------------------------------------------------------------


def test_guide_removes_sideways_motion_near_the_grasp(bank):
    guide = SpatialApproachGuide.from_bank(bank)
    g = bank.grasps[1]  # straight down
    assert guide.depth_m[1] == pytest.approx(0.05, abs=1e-9)
    pose = _pose(g.pose[:3] + np.array([0.003, 0.0, 0.01]))
    v = guide.apply(pose, np.array([0.05, 0.02, -0.05]), 1, 1.0)
    # across the axis: the feedback onto it, -gain * e (x), nothing in y
    assert v[0] == pytest.approx(-8.0 * 0.003)
    assert v[1] == pytest.approx(0.0, abs=1e-12)
    # along it: no deeper than the grasp allows (-gain * s with s = -0.01)
    assert v[2] == pytest.approx(-0.05)
    far = _pose(g.pose[:3] + np.array([0.05, 0.0, 0.01]))
    assert np.array_equal(guide.apply(far, np.array([0.05, 0.02, -0.05]), 1, 1.0), [0.05, 0.02, -0.05])


def test_guide_lines_the_hand_up_before_it_goes_deeper(bank):
    guide = SpatialApproachGuide.from_bank(bank)
    g = bank.grasps[1]  # straight down, the corridor 5 cm deep
    down = np.array([0.0, 0.0, -0.1])
    e = np.array([0.006, -0.008, 0.0])  # 1 cm across, in x and y
    # 3 cm back (where the fade-in alone would correct two thirds of the motion across): held at its
    # depth, the full feedback onto the axis
    out = guide.apply(_pose(g.pose[:3] + e + np.array([0.0, 0.0, 0.03])), down, 1, 1.0)
    np.testing.assert_allclose(out, [-8.0 * 0.006, 8.0 * 0.008, 0.0], atol=1e-12)
    # half the assistance weight: half way, across and along
    half = guide.apply(_pose(g.pose[:3] + e + np.array([0.0, 0.0, 0.03])), down, 1, 0.5)
    np.testing.assert_allclose(half, [-4.0 * 0.006, 4.0 * 0.008, -0.05], atol=1e-12)
    # before the pre-grasp pose nothing is lined up
    above = _pose(g.pose[:3] + e + np.array([0.0, 0.0, 0.055]))
    np.testing.assert_allclose(guide.apply(above, down, 1, 1.0), down)
    # within LINE_UP_M (4 mm) the push goes in at full speed, with the full feedback across (the
    # fade-in would give two thirds of it here)
    near = guide.apply(_pose(g.pose[:3] + np.array([0.002, 0.0, 0.03])), down, 1, 1.0)
    np.testing.assert_allclose(near, [-8.0 * 0.002, 0.0, -0.1], atol=1e-12)
    # moving sideways is not lined up: the fade-in (two thirds, 3 cm back) lets the user leave
    side = np.array([0.1, 0.0, 0.0])
    out = guide.apply(_pose(g.pose[:3] + e + np.array([0.0, 0.0, 0.03])), side, 1, 1.0)
    fade = (0.05 - 0.03) / (0.05 - 0.02)
    np.testing.assert_allclose(out[:2], [0.1 + fade * (-8.0 * 0.006 - 0.1), fade * 8.0 * 0.008], atol=1e-12)


def test_released_on_the_approach_near_the_grasp_the_hand_finishes_the_reach(bank):
    k, g = 1, bank.grasps[1]  # straight down, the corridor 5 cm deep
    axis = approach_axis(g.pose)
    infos, _, final = _drive(SpatialAssistant(bank, "bayes"), bank, k, release_m=0.015)
    assert "close" in infos[-1].events, "released 1.5 cm before the grasp, the hand never closed"
    assert np.linalg.norm(final[:3] - g.pose[:3]) <= 0.005
    # released further back than FINISH_M (2 cm), it rests open near where it was let go
    infos, _, final = _drive(SpatialAssistant(bank, "bayes"), bank, k, release_m=0.03)
    assert not any("close" in i.events for i in infos)
    assert float((final[:3] - g.pose[:3]) @ axis) < -0.02
    # without homing the release confirms only at the grasp: nothing closes
    infos, _, _ = _drive(SpatialAssistant(bank, "bayes", home=False), bank, k, release_m=0.015)
    assert not any("close" in i.events for i in infos)
    # "lined up": within LINE_UP_M (4 mm) of the axis, at most the given depth before the grasp
    guide = SpatialApproachGuide.from_bank(bank)
    assert guide.lined_up(_pose(g.pose[:3] + np.array([0.003, 0.0, 0.015])), k, 0.02)
    assert not guide.lined_up(_pose(g.pose[:3] + np.array([0.003, 0.003, 0.015])), k, 0.02)
    assert not guide.lined_up(_pose(g.pose[:3] + np.array([0.0, 0.0, 0.025])), k, 0.02)


def test_nearer_twin_picks_the_half_turn_closer_to_the_start():
    yaw = se3.quat_exp(np.array([0.0, 0.0, 3.0]))  # nearly a half turn about the approach axis
    g = _grasp([0.1, 0.0, 0.05], yaw)
    twin = nearer_twin(g, IDENTITY)
    assert float(quat_angle_rad(IDENTITY, twin.pose[3:])) < 0.2
    assert float(symmetric_rotation_distance(g.pose, twin.pose)) < 1e-6
    assert np.allclose(twin.contacts, g.contacts[::-1])
    assert nearer_twin(twin, IDENTITY) is twin


def test_merge_keeps_distinct_grasps_and_drops_near_duplicates():
    a = _grasp([0.1, 0.0, 0.05], object_id=0)
    deeper = _grasp([0.1, 0.0, 0.03], object_id=0)  # 2 cm along the approach: one grasp to the user
    aside = _grasp([0.1, 0.035, 0.05], object_id=0)  # 3.5 cm across: another
    near = _grasp([0.1, 0.025, 0.05], object_id=0)  # 2.5 cm across: one grasp to a keypad user
    other = _grasp([0.1, 0.0, 0.05], object_id=1)
    # the same approach turned a quarter about it: the same path, one grasp to a position-only user
    turned = _grasp([0.1, 0.0, 0.05], se3.quat_exp(np.array([0.0, 0.0, np.pi / 2])), object_id=0)
    # approached 52 and 120 degrees apart, ending at the same place: one grasp to that user too
    tilted = _grasp([0.1, 0.0, 0.05], se3.quat_exp(np.array([0.0, 0.9, 0.0])), object_id=0)
    side = _grasp([0.1, 0.0, 0.05], se3.quat_exp(np.array([0.0, 2.1, 0.0])), object_id=0)
    # from the side, 3.5 cm away along the first one's approach axis: another place
    low = _grasp([0.1, 0.0, 0.015], se3.quat_exp(np.array([0.0, 2.1, 0.0])), object_id=0)
    kept = merge_spatial_near_duplicates([a, deeper, near, aside, other, turned, tilted, side])
    assert kept == [a, aside, other]
    assert merge_spatial_near_duplicates([a, low]) == [a, low]
    # the plane's bound on the approaches' angle, when asked for, keeps the tilted one apart
    bounded = merge_spatial_near_duplicates([a, turned, tilted, side], angle_rad=np.pi / 4)
    assert bounded == [a, tilted, side]
    # the dot product of exactly opposite approaches may round below -1: pi still merges them
    flipped = _grasp([0.1, 0.0, 0.05], se3.quat_exp(np.array([np.pi, 0.0, 0.0])), object_id=0)
    assert merge_spatial_near_duplicates([a, flipped]) == [a]


# -- the clearance guard -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def hand_model():
    from mjassist.scene.spatial_scene import SpatialScene

    scene = SpatialScene.generate(1, 3)  # a development seed
    return scene


def test_hand_boxes_contain_exactly_the_points_mujoco_finds_inside_the_hand(hand_model):
    """Random points near the open hand: inside a box by the guard iff MuJoCo's signed distance
    (mj_geomDistance against a tiny sphere) says the point is inside that geom."""
    import mujoco

    from mjassist.assistance.spatial_clearance import HandBoxes

    scene = hand_model
    boxes = HandBoxes(scene.model, scene.gripper)
    model, data = scene.model, scene.new_data()
    aperture = 0.06
    scene.gripper.set_pose(data, [0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], aperture)
    mujoco.mj_kinematics(model, data)
    rng = np.random.default_rng(0)
    points = rng.uniform([-0.07, -0.03, -0.03], [0.07, 0.03, 0.09], size=(400, 3))
    colliding = [g for g in scene.gripper.geom_ids if model.geom_contype[g] or model.geom_conaffinity[g]]
    expected = []
    for p in points:
        inside = False
        for g in colliding:
            R, c, h = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g], model.geom_size[g]
            local = R.T @ (p + np.array([0.0, 0.0, 0.5]) - c)
            inside |= bool(np.all(np.abs(local) <= h))
        expected.append(inside)
    got = [boxes.inside(p[None], aperture, 0.0) == 1 for p in points]
    assert got == expected and 20 < sum(expected) < 380


def test_clearance_guard_counts_as_every_point_tested_and_its_sphere_holds_the_hand(hand_model):
    """The guard's tree query loses no point: its count at random poses and apertures is that of
    the box test on every sensed point; the hull sphere holds every box corner, grown by the
    margin, at every aperture in range; and filtering is the same with a fresh guard each step
    (no free-space cache) as with one guard throughout."""
    from mjassist.assistance.spatial_clearance import ClearanceGuard, HandBoxes

    scene = hand_model
    boxes = HandBoxes(scene.model, scene.gripper)
    rng = np.random.default_rng(3)
    points = rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.15], size=(3000, 3))
    margin = 0.004
    guard = ClearanceGuard(points, boxes, margin_m=margin)
    lo, hi = scene.gripper.aperture_range_m
    counts = []
    for _ in range(150):
        position = rng.uniform([-0.15, -0.15, 0.0], [0.15, 0.15, 0.12])
        quat = se3.quat_exp(rng.normal(scale=1.0, size=3))
        aperture = float(rng.uniform(lo, hi))
        local = (points - position) @ se3.rotation_matrix(np.concatenate([position, quat]))
        expected = boxes.inside(local, aperture, margin)
        assert guard.count(position, quat, aperture) == expected
        counts.append(expected)
    assert sum(c > 0 for c in counts) > 50  # the poses do reach into the points
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T
    for aperture in np.linspace(lo, hi, 5):
        centres = boxes.centre_m + np.outer(boxes.side * aperture / 2.0, [1.0, 0.0, 0.0])
        corners = centres[:, None] + np.einsum(
            "bij,bkj->bki", boxes.rotation, signs * (boxes.half_m[:, None] + margin)
        )
        reach = np.linalg.norm(corners.reshape(-1, 3) - boxes.hull_centre_m, axis=1)
        assert reach.max() <= boxes.hull_radius_m + np.sqrt(3.0) * margin + 1e-12
    p = _pose(np.array([-0.15, 0.0, 0.1]))
    for _ in range(120):
        v = np.array([0.1, 0.0, -0.02])
        fresh = ClearanceGuard(points, boxes, margin_m=margin).filter(p, v, p[3:], 0.06, DT)
        kept = guard.filter(p, v, p[3:], 0.06, DT)
        assert np.array_equal(fresh, kept)
        p[:3] += kept * DT


def test_clearance_guard_goes_over_a_wall_and_never_holds_back_a_free_move(hand_model):
    from mjassist.assistance.spatial_clearance import ClearanceGuard, HandBoxes

    boxes = HandBoxes(hand_model.model, hand_model.gripper)
    # a sensed wall: the plane x = 0.1 between z 0 and 0.1, every 3 mm
    y, z = np.meshgrid(np.arange(-0.1, 0.1, 0.003), np.arange(0.0, 0.1, 0.003))
    wall = np.column_stack([np.full(y.size, 0.1), y.ravel(), z.ravel()])
    guard = ClearanceGuard(wall, boxes, margin_m=0.003)
    pose = _pose(np.array([0.02, 0.0, 0.08]))  # the fingertips 2 cm from the wall (reach 6.2 cm)
    toward = np.array([0.1, 0.0, 0.0])
    assert guard.count(pose[:3], pose[3:], 0.06) == 0
    # free moves pass untouched (the same array)
    away = np.array([-0.1, 0.0, 0.0])
    assert guard.filter(pose, away, pose[3:], 0.06, DT) is away
    # the hand driven at the wall: stepping it on until it would touch, then the guard turns it up
    p = pose.copy()
    for _ in range(200):
        v = guard.filter(p, toward, p[3:], 0.06, DT)
        assert guard.count(p[:3] + v * DT, p[3:], 0.06) == 0
        p[:3] += v * DT
    assert p[2] > 0.1 + boxes.centre_m[:, 2].min()  # it climbed over the wall's top
    assert p[0] > 0.1  # and went on past it
