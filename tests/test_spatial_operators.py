"""The spatial operators (``spatial_operators``, ``spatial_planner_operator``, ``spatial_emg_operator``)
in a kinematic closed loop (no physics): tcp += velocity dt each 0.04 s step, the rotation turned by
the world rate of the turn keys, the aperture fixed (nothing closes). Targets with a vertical and
a tilted approach; their behaviour, determinism and the refusal of bad input."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np
import pytest

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.emg_operator import EmgParams, EmgPhase
from mjassist.experiment.operators import (
    APPROACH_OFFSET_M,
    KEYPAD_SPEED_M_S,
    STOP,
    Observation,
    ParticipantParams,
)
from mjassist.experiment.planner_operator import Phase, PlannerParams
from mjassist.experiment.spatial_emg_operator import SpatialEmgOperator
from mjassist.experiment.spatial_keys import SpatialKeyInput, SpatialObservation, SpatialOperator
from mjassist.experiment.spatial_operators import (
    PREGRASP_REACH_M,
    SpatialGoalSwitchingOperator,
    SpatialLaggyPilot,
    SpatialNoisyPilot,
    SpatialParticipant,
    SpatialScriptedOperator,
    slips,
    turn_error,
    turn_keys,
)
from mjassist.experiment.spatial_planner_operator import SpatialPathPlanningOperator
from mjassist.geometry import se3
from mjassist.grasping.spatial_filters import symmetric_rotation_distance
from mjassist.grasping.spatial_grasps import approach_axis

DT = 0.04
LIMIT_STEPS = 500  # 20 s
START = np.array([-0.1, -0.08, 0.25, 1.0, 0.0, 0.0, 0.0])  # fingers down, 30 cm from the targets


def pose(position: tuple[float, float, float], rotvec: tuple[float, float, float]) -> np.ndarray:
    return np.concatenate([position, se3.quat_exp(np.array(rotvec))])


def _tilted() -> np.ndarray:
    tilt = se3.quat_exp(np.array([0.6, 0.8, 0.0]) * math.radians(40.0))  # 40 deg off vertical
    return np.concatenate([[0.05, 0.1, 0.06], se3.quat_multiply(tilt, se3.quat_exp([0.0, 0.0, -0.9]))])


TARGETS = {"vertical": pose((0.08, 0.06, 0.05), (0.0, 0.0, math.radians(30.0))), "tilted": _tilted()}


@dataclasses.dataclass
class Run:
    time: np.ndarray  # (n,)
    pose: np.ndarray  # (n, 7) what the operator was shown
    keys: list[SpatialKeyInput]
    velocity: np.ndarray  # (n, 3) what moved the hand
    phase: list[object]  # the operator's phase after each step (None if it has none)

    def first_close(self) -> int | None:
        return next((i for i, k in enumerate(self.keys) if k.close), None)

    def distance(self, target: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self.pose[:, :3] - target[:3], axis=1)


def kinematic(
    op: SpatialOperator,
    target: np.ndarray,
    *,
    steps: int = LIMIT_STEPS,
    floor_z: float = -math.inf,
) -> Run:
    """A kinematic hand from ``START``; one above ``floor_z`` cannot go below it (clutter)."""
    op.reset(target)
    x = START.copy()
    run = Run(np.arange(steps) * DT, np.zeros((steps, 7)), [], np.zeros((steps, 3)), [])
    for i, t in enumerate(run.time):
        k = op.act(SpatialObservation(float(t), x.copy(), 0.08))
        v = k.velocity if op.velocity is None else np.array(op.velocity, float)
        run.pose[i], run.velocity[i] = x, v
        run.keys.append(k)
        run.phase.append(getattr(op, "phase", None))
        above = x[2] >= floor_z
        x[:3] += v * DT
        if above:
            x[2] = max(x[2], floor_z)
        w = k.turn_rad_s
        if w.any():
            x[3:] = se3.quat_normalize(se3.quat_multiply(se3.quat_exp(w * DT), x[3:]))
    return run


def participant(seed: int, manual: bool = False, rng: int | None = None) -> SpatialParticipant:
    params = ParticipantParams.draw(np.random.default_rng(seed))
    return SpatialParticipant(params, seed if rng is None else rng, manual=manual)


def planner(
    seed: int, manual: bool = False, rng: int | None = None, **changes: Any
) -> SpatialPathPlanningOperator:
    params = dataclasses.replace(PlannerParams.draw(np.random.default_rng(seed)), **changes)
    return SpatialPathPlanningOperator(params, seed if rng is None else rng, manual=manual)


def emg(seed: int, manual: bool = False, rng: int | None = None, **changes: Any) -> SpatialEmgOperator:
    params = dataclasses.replace(EmgParams.draw(np.random.default_rng(seed)), **changes)
    return SpatialEmgOperator(params, seed if rng is None else rng, manual=manual)


MAKERS: dict[str, Any] = {"participant": participant, "planner": planner, "emg": emg}
SEEDS = (0, 1, 3, 4, 5)


@functools.cache
def trial(kind: str, seed: int, manual: bool, target: str) -> tuple[SpatialOperator, Run]:
    op = MAKERS[kind](seed, manual)
    return op, kinematic(op, TARGETS[target])


def angle_to(run_pose: np.ndarray, target: np.ndarray) -> float:
    return float(symmetric_rotation_distance(run_pose, target))


# --- the shared pieces -----------------------------------------------------------------------


def test_turn_error_heads_for_the_nearer_of_the_two_symmetric_rotations() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = pose(tuple(rng.normal(size=3)), tuple(rng.normal(size=3)))
        b = pose(tuple(rng.normal(size=3)), tuple(rng.normal(size=3)))
        err = turn_error(a, b)
        assert np.linalg.norm(err) == pytest.approx(angle_to(a, b), abs=1e-9)
        turned = b.copy()
        turned[3:] = se3.quat_multiply(se3.quat_exp(err), b[3:])
        assert angle_to(turned, a) < 1e-6  # arccos near 0: sqrt(eps)
    # a target yawed by 170 deg is 10 deg from the fingers-down hand: turn -10 deg, not +170
    err = turn_error(pose((0, 0, 0), (0, 0, math.radians(170.0))), START)
    np.testing.assert_allclose(err, [0.0, 0.0, math.radians(-10.0)], atol=1e-12)
    assert turn_keys(np.array([0.3, -0.2, 0.05]), 0.1) == (1, -1, 0)
    assert turn_keys(np.array([0.03, -0.02, 0.05]), 0.1) == (0, 0, 0)


def test_every_slip_lands_on_a_neighbouring_press() -> None:
    for key in (*range(1, 10),):
        for vertical in (-1, 0, 1):
            keys = SpatialKeyInput(key, vertical)
            options = slips(keys)
            assert (not options) == (not keys.moving)
            for k, v in options:
                d, e = keys.velocity, SpatialKeyInput(k, v).velocity
                off = math.degrees(math.acos(np.dot(d, e) / KEYPAD_SPEED_M_S**2))
                assert off == pytest.approx(45.0) or (
                    vertical and k != key and off == pytest.approx(31.4, abs=0.1)
                )


# --- scripted ----------------------------------------------------------------------------------


@pytest.mark.parametrize("target", sorted(TARGETS))
@pytest.mark.parametrize("continuous", [False, True])
@pytest.mark.parametrize("manual", [False, True])
def test_scripted_goes_through_the_pregrasp_onto_the_grasp_and_closes(
    target: str, continuous: bool, manual: bool
) -> None:
    goal = TARGETS[target]
    op = SpatialScriptedOperator(continuous=continuous, manual=manual)
    assert op.name == "scripted"
    run = kinematic(op, goal, steps=200)
    c = run.first_close()
    assert c is not None and run.distance(goal)[c] < op.stop_m
    pre = goal[:3] - APPROACH_OFFSET_M * approach_axis(goal)
    passed = np.linalg.norm(run.pose[:c, :3] - pre, axis=1)
    assert passed.min() < PREGRASP_REACH_M
    assert run.distance(goal)[: int(np.argmin(passed))].min() > APPROACH_OFFSET_M - PREGRASP_REACH_M
    assert np.linalg.norm(run.velocity, axis=1).max() <= KEYPAD_SPEED_M_S + 1e-12
    turned = any(any(k.turn) for k in run.keys)
    assert turned == manual
    if manual:
        assert angle_to(run.pose[c], goal) <= op.turn_tol_rad
    if continuous:  # any direction, not the keys': straight at the aim
        assert op.velocity is not None and not op.velocity.any()


def test_scripted_turns_the_short_way_to_a_target_yawed_half_round() -> None:
    goal = pose((0.0, 0.0, 0.1), (0.0, 0.0, math.radians(170.0)))
    op = SpatialScriptedOperator(manual=True)
    run = kinematic(op, goal, steps=200)
    yaw = [k.turn[2] for k in run.keys]
    assert set(yaw) == {0, -1} and yaw.count(-1) <= 5  # 10 deg at 1 rad/s: about 4 steps
    c = run.first_close()
    assert c is not None and angle_to(run.pose[c], goal) <= op.turn_tol_rad


# --- the participant ---------------------------------------------------------------------------


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_participant_reaches_the_grasp_through_the_pregrasp(target: str) -> None:
    goal = TARGETS[target]
    pre = goal[:3] - APPROACH_OFFSET_M * approach_axis(goal)
    for seed in SEEDS:
        op, run = trial("participant", seed, False, target)
        assert op.name == "participant"
        dist = run.distance(goal)
        assert dist[-1] < 0.01 and dist[-50:].max() < 0.015  # settled at the grasp by 20 s
        assert np.linalg.norm(run.pose[:, :3] - pre, axis=1).min() < 0.01
        assert np.linalg.norm(run.velocity, axis=1).max() <= KEYPAD_SPEED_M_S + 1e-12
        # assisted: it neither turns nor closes (the system does both)
        assert not any(k.close or any(k.turn) for k in run.keys)
        held = {k.code for k in run.keys}
        assert len(held) > 5 and any(code > 10 for code in held)


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_participant_turns_and_closes_itself_in_manual_mode(target: str) -> None:
    goal = TARGETS[target]
    closed = 0
    for seed in SEEDS:
        op, run = trial("participant", seed, True, target)
        assert any(any(k.turn) for k in run.keys)
        c = run.first_close()
        if c is None:  # a few people (small stop_m, large noise) keep correcting for > 20 s
            continue
        closed += 1
        assert angle_to(run.pose[c], goal) <= op.params.turn_tol_rad + math.radians(1.0)  # type: ignore[attr-defined]
        assert run.distance(goal)[c] < 0.01
    assert closed >= len(SEEDS) - 1


# --- the planner -------------------------------------------------------------------------------


@pytest.mark.parametrize("target", sorted(TARGETS))
@pytest.mark.parametrize("manual", [False, True])
def test_planner_reaches_the_grasp_along_its_approach_line_and_closes(target: str, manual: bool) -> None:
    goal = TARGETS[target]
    a = approach_axis(goal)
    for seed in SEEDS:
        op, run = trial("planner", seed, manual, target)
        assert op.name == "planner"
        p = op.params  # type: ignore[attr-defined]
        c = run.first_close()
        assert c is not None and run.distance(goal)[c] < 0.01
        assert np.linalg.norm(run.velocity, axis=1).max() <= KEYPAD_SPEED_M_S + 1e-12
        # to its own clearance point (back along the approach), then along the approach line
        clear = goal[:3] - p.clearance_m * a
        gap = np.linalg.norm(run.pose[:c, :3] - clear, axis=1)
        over = int(np.flatnonzero(gap < 0.015)[0])
        rel = run.pose[over:c, :3] - goal[:3]
        off_line = np.linalg.norm(rel - np.outer(rel @ a, a), axis=1)
        assert off_line.max() < 0.02
        assert run.phase[c] is Phase.WAIT
        if manual:  # aligned, and it closes at once
            assert angle_to(run.pose[c], goal) <= p.turn_tol_rad + math.radians(3.0)
            assert run.phase[c - 1] is Phase.DESCEND
        else:  # it stopped, waited wait_s for the system, then pressed close itself
            last_press = max(i for i in range(c) if run.keys[i].moving)
            assert run.time[c] - run.time[last_press] >= p.wait_s
            assert not any(any(k.turn) for k in run.keys)


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_planner_backs_off_up_when_blocked_shifts_sideways_and_gives_up(target: str) -> None:
    goal = TARGETS[target]
    op = planner(9)
    p = op.params
    floor = goal[2] + 0.025  # clutter 2.5 cm above the grasp
    run = kinematic(op, goal, floor_z=floor, steps=750)
    on_floor = np.flatnonzero(run.pose[:, 2] <= floor + 1e-9)
    assert len(on_floor), "it came down onto the clutter"
    backoff = [i for i, ph in enumerate(run.phase) if ph is Phase.BACKOFF]
    assert backoff and run.time[backoff[0]] - run.time[on_floor[0]] >= p.stall_s
    ups = [run.keys[i] for i in backoff if run.keys[i].moving]
    assert ups and all(k.key == STOP and k.vertical == 1 for k in ups)  # straight up
    # its retries descend on lines shifted sideways in the horizontal plane, one way then the other
    side = np.array([*op._side[:2], 0.0])  # the side it shifts along (horizontal)
    assert side[2] == 0.0
    rel = run.pose[backoff[0] :, :3] - goal[:3]
    shifted = (rel - np.outer(rel @ approach_axis(goal), approach_axis(goal))) @ side
    assert shifted.max() > 0.4 * p.shift_m and shifted.min() < -0.4 * p.shift_m
    assert op.retries == p.max_retries + 1 and op.phase is Phase.DONE
    c = run.first_close()
    assert c is not None and run.distance(goal)[c] > 0.02
    assert not any(k.moving for k in run.keys[c:])


# --- EMG ---------------------------------------------------------------------------------------


def test_emg_speed_never_exceeds_the_keypads() -> None:
    extreme: dict[str, Any] = {"gain_per_s": 50.0, "signal_noise": 2.0, "tremor_m_s": 0.5, "drift_m_s": 0.5}
    speeds = []
    for op in (emg(0), emg(1, manual=True), emg(2, **extreme), emg(3, deadband_m_s=0.0, **extreme)):
        speeds.append(np.linalg.norm(kinematic(op, TARGETS["tilted"], steps=250).velocity, axis=1))
        assert speeds[-1].max() <= KEYPAD_SPEED_M_S * (1.0 + 1e-12)
    assert speeds[-1].max() > 0.99 * KEYPAD_SPEED_M_S


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_emg_reaches_the_grasp_and_closes_by_dwelling_still(target: str) -> None:
    goal = TARGETS[target]
    for seed in SEEDS:
        op, run = trial("emg", seed, False, target)
        assert op.name == "emg"
        c = run.first_close()
        assert c is not None and run.distance(goal)[c] < op.params.near_m + 0.005  # type: ignore[attr-defined]
        assert run.keys[c] == SpatialKeyInput(close=True) and not run.velocity[c].any()
        assert not any(k.close for k in run.keys[:c])
        assert run.distance(goal)[-1] < 0.01
        # the noise acts on all three axes: the hand is not held to a line of keys
        assert np.abs(np.diff(run.velocity[: c // 2], axis=0)).min(0).max() > 0.0


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_emg_rotates_one_function_at_a_time_in_manual_mode(target: str) -> None:
    goal = TARGETS[target]
    for seed in SEEDS:
        op, run = trial("emg", seed, True, target)
        p = op.params  # type: ignore[attr-defined]
        turning = np.array([any(k.turn) for k in run.keys])
        moving = np.linalg.norm(run.velocity, axis=1) > 0.0
        assert turning.any() and not (turning & moving).any(), "one function at a time"
        first_turn, last_turn = np.flatnonzero(turning)[[0, -1]]
        assert run.time[first_turn] - run.time[np.flatnonzero(moving[:first_turn])[-1]] >= p.switch_s
        assert EmgPhase.ROTATE in run.phase
        c = run.first_close()
        assert c is not None and c > last_turn
        assert angle_to(run.pose[c], goal) <= p.turn_tol_rad + math.radians(3.0)


# --- determinism, pilots and bad input -------------------------------------------------------


@pytest.mark.parametrize("kind", sorted(MAKERS))
@pytest.mark.parametrize("manual", [False, True])
def test_same_params_and_seed_give_the_same_outputs_bit_for_bit(kind: str, manual: bool) -> None:
    make = MAKERS[kind]
    goal = TARGETS["tilted"]
    a, b = kinematic(make(3, manual), goal, steps=200), kinematic(make(3, manual), goal, steps=200)
    assert a.keys == b.keys
    np.testing.assert_array_equal(a.velocity, b.velocity)
    np.testing.assert_array_equal(a.pose, b.pose)
    other = kinematic(make(3, manual, rng=4), goal, steps=200)  # the same person, other noise
    assert a.keys != other.keys or not np.array_equal(a.velocity, other.velocity)


def test_pilots_wrap_a_spatial_operator() -> None:
    goal = TARGETS["vertical"]
    base = kinematic(SpatialScriptedOperator(), goal, steps=100)
    noisy = kinematic(SpatialNoisyPilot(SpatialScriptedOperator(), 0), goal, steps=100)
    changed = [k != n for k, n in zip(base.keys[:20], noisy.keys[:20], strict=True)]
    assert any(changed) and not all(changed)
    laggy = SpatialLaggyPilot(participant(0), 1)
    run = kinematic(laggy, goal, steps=100)
    assert laggy.name == "laggy(participant)" and run.distance(goal)[-1] < run.distance(goal)[0]
    assert SpatialNoisyPilot(participant(0), 0).name == "noisy(participant)"
    first, second = TARGETS["vertical"], TARGETS["tilted"]
    switching = SpatialGoalSwitchingOperator(
        SpatialEmgOperator(EmgParams.draw(np.random.default_rng(0)), 0), second, 1.0
    )
    run = kinematic(switching, first)
    assert switching.name == "switching(emg)" and switching.switched
    assert run.distance(second)[-1] < 0.01 and run.distance(first)[-1] > 0.05
    assert switching.base.session_s == pytest.approx(run.time[-1])  # type: ignore[attr-defined]  # retargeted, not reset
    with pytest.raises(InvalidArgumentError, match="second's quaternion must be unit length"):
        SpatialGoalSwitchingOperator(participant(0), np.zeros(7) + 0.1, 1.0)
    with pytest.raises(InvalidTypeError, match="base must be a SpatialOperator"):
        SpatialNoisyPilot(object(), 0)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="p \\(a probability\\) must be in"):
        SpatialLaggyPilot(participant(0), 0, p=1.5)


ALL: dict[str, Any] = {
    "scripted": lambda: SpatialScriptedOperator(),
    "participant": lambda: participant(1),
    "planner": lambda: planner(1),
    "emg": lambda: emg(1),
}


@pytest.mark.parametrize("kind", sorted(ALL))
def test_bad_targets_and_observations_are_refused(kind: str) -> None:
    op = ALL[kind]()
    with pytest.raises(InvalidArgumentError, match="target must be 7 finite numbers"):
        op.reset([0.0, math.nan, 0.1, 1.0, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="target's quaternion must be unit length; got norm 2"):
        op.reset([0.0, 0.0, 0.1, 2.0, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="target must be 7"):
        op.reset([0.0, 0.0, 0.0])  # a planar target
    op.reset(TARGETS["vertical"])
    with pytest.raises(InvalidTypeError, match="act takes a SpatialObservation; got Observation"):
        op.act(Observation(0.0, np.zeros(3), 0.08))
    op.act(SpatialObservation(1.0, START, 0.08))
    if kind in ("planner", "emg"):
        with pytest.raises(InvalidArgumentError, match=r"went back from 1\.0 to 0\.0"):
            op.act(SpatialObservation(0.0, START, 0.08))


def test_bad_parameters_and_flags_are_refused() -> None:
    with pytest.raises(InvalidArgumentError, match=r"stop_m must be in \(0\.0, 1\.0\] m"):
        SpatialScriptedOperator(stop_m=0.0)
    with pytest.raises(InvalidTypeError, match="continuous must be a bool"):
        SpatialScriptedOperator(continuous=1)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="manual must be a bool"):
        SpatialScriptedOperator(manual="yes")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="turn_tol_rad must be in"):
        SpatialScriptedOperator(turn_tol_rad=-1.0)
    drawn = {
        SpatialParticipant: ParticipantParams.draw(np.random.default_rng(0)),
        SpatialPathPlanningOperator: PlannerParams.draw(np.random.default_rng(0)),
        SpatialEmgOperator: EmgParams.draw(np.random.default_rng(0)),
    }
    for cls, params in drawn.items():
        wrong = drawn[SpatialEmgOperator if cls is not SpatialEmgOperator else SpatialParticipant]
        with pytest.raises(InvalidTypeError, match=f"params must be {type(params).__name__}; got"):
            cls(wrong, 0)
        for bad_rng in (None, "seed", 1.5):
            with pytest.raises(InvalidTypeError, match="rng must be a numpy Generator or a seed"):
                cls(params, bad_rng)
        with pytest.raises(InvalidArgumentError, match="rng must be"):
            cls(params, -1)
        with pytest.raises(InvalidTypeError, match="manual must be a bool; got 1"):
            cls(params, 0, manual=1)
