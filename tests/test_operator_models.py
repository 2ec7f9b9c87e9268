"""The structurally different operator models: the path-planning keypad user
(``PathPlanningOperator``) and the myoelectric user (``EmgOperator``). Determinism, their parameters,
their behaviour on constructed observation streams (a kinematic integrator, no physics) and, at the
end of the file (marked ``PHYSICS``), a few trials in physics."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np
import pytest

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.emg_operator import EmgOperator, EmgParams, EmgPhase
from mjassist.experiment.metrics import OUTCOMES, metrics
from mjassist.experiment.operators import (
    APPROACH_OFFSET_M,
    KEYPAD_SPEED_M_S,
    KEYPAD_TURN_RAD_S,
    STOP,
    KeyInput,
    Observation,
    Operator,
    ParticipantParams,
    SimulatedParticipant,
)
from mjassist.experiment.planner_operator import PathPlanningOperator, Phase, PlannerParams
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial import run_trial
from mjassist.grasping.grasps import approach_axis

DT = 0.04
START = (0.0, 0.3, 0.0)
TARGET = np.array([0.1, 0.06, 0.6])  # tilted: its pre-grasp lies 28 mm left of the vertical line


@dataclasses.dataclass
class Run:
    time: np.ndarray  # (n,)
    tcp: np.ndarray  # (n, 3) what the operator was shown
    keys: list[KeyInput]
    velocity: np.ndarray  # (n, 2) what moved the hand
    phase: list[object]  # the operator's phase after each step (None if it has none)

    def first_close(self) -> int:
        return next(i for i, k in enumerate(self.keys) if k.close)


def kinematic(
    op: Operator,
    target: np.ndarray = TARGET,
    *,
    steps: int = 400,
    floor_z: float = -math.inf,
) -> Run:
    """A kinematic hand from ``START``: tcp += velocity dt (the continuous velocity, else the
    key's), theta += turn rate dt; a hand above ``floor_z`` cannot go below it (held: blocked)."""
    op.reset(target)
    tcp = np.array(START, float)
    run = Run(np.arange(steps) * DT, np.zeros((steps, 3)), [], np.zeros((steps, 2)), [])
    for i, t in enumerate(run.time):
        k = op.act(Observation(float(t), tcp.copy(), 0.08))
        v = getattr(op, "velocity", None)
        v = k.velocity if v is None else np.array(v, float)
        run.tcp[i], run.velocity[i] = tcp, v
        run.keys.append(k)
        run.phase.append(getattr(op, "phase", None))
        tcp = tcp + np.append(v, k.turn * KEYPAD_TURN_RAD_S) * DT
        if run.tcp[i, 1] >= floor_z:
            tcp[1] = max(tcp[1], floor_z)
    return run


def planner(seed: int, manual: bool = False, rng: int | None = None, **changes: Any) -> PathPlanningOperator:
    params = dataclasses.replace(PlannerParams.draw(np.random.default_rng(seed)), **changes)
    return PathPlanningOperator(params, seed if rng is None else rng, manual=manual)


def emg(seed: int, manual: bool = False, rng: int | None = None, **changes: Any) -> EmgOperator:
    params = dataclasses.replace(EmgParams.draw(np.random.default_rng(seed)), **changes)
    return EmgOperator(params, seed if rng is None else rng, manual=manual)


MAKERS = {"planner": planner, "emg": emg}


@pytest.mark.parametrize("kind", sorted(MAKERS))
@pytest.mark.parametrize("manual", [False, True])
def test_same_params_and_seed_give_the_same_outputs_bit_for_bit(kind: str, manual: bool) -> None:
    make = MAKERS[kind]
    a, b = kinematic(make(3, manual)), kinematic(make(3, manual))
    assert a.keys == b.keys
    np.testing.assert_array_equal(a.velocity, b.velocity)
    np.testing.assert_array_equal(a.tcp, b.tcp)
    other = kinematic(make(3, manual, rng=4))  # the same person, other noise
    assert a.keys != other.keys or not np.array_equal(a.velocity, other.velocity)
    op = make(3, manual)
    kinematic(op, steps=50)
    with pytest.raises(InvalidArgumentError, match="went back"):
        op.act(Observation(0.0, np.array(START), 0.08))


PLANNER_DRAWS = {  # the ranges PlannerParams.draw documents (SI units)
    "delay_s": (0.2, 0.3),
    "noise_m": (0.0015, 0.003),
    "angle_noise_rad": (np.deg2rad(0.5), np.deg2rad(1.5)),
    "efference": (0.5, 0.9),
    "dwell_s": (0.2, 0.4),
    "clearance_m": (0.04, 0.10),
    "stop_m": (0.002, 0.005),
    "wait_s": (0.4, 1.2),
    "stall_s": (0.4, 0.8),
    "backoff_m": (0.01, 0.03),
    "shift_m": (0.008, 0.02),
    "turn_tol_rad": (np.deg2rad(2.0), np.deg2rad(4.0)),
    "max_retries": (1, 3),
}
EMG_DRAWS = {
    "delay_s": (0.15, 0.3),
    "noise_m": (0.001, 0.0025),
    "angle_noise_rad": (np.deg2rad(0.5), np.deg2rad(1.5)),
    "gain_per_s": (1.5, 3.0),
    "signal_noise": (0.1, 0.3),
    "tremor_m_s": (0.002, 0.005),
    "tremor_hz": (8.0, 12.0),
    "drift_m_s": (0.001, 0.003),
    "fatigue": (0.05, 0.2),
    "deadband_m_s": (0.008, 0.012),
    "clearance_m": (0.03, 0.08),
    "near_m": (0.003, 0.005),
    "close_dwell_s": (0.3, 0.8),
    "switch_s": (0.3, 0.8),
    "turn_tol_rad": (np.deg2rad(2.0), np.deg2rad(4.0)),
}


@pytest.mark.parametrize(("cls", "ranges"), [(PlannerParams, PLANNER_DRAWS), (EmgParams, EMG_DRAWS)])
def test_draws_lie_in_their_documented_ranges(cls: Any, ranges: dict[str, tuple[float, float]]) -> None:
    rng = np.random.default_rng(0)
    draws = [cls.draw(rng) for _ in range(200)]
    assert set(ranges) == {f.name for f in dataclasses.fields(cls)}
    for name, (lo, hi) in ranges.items():
        values = np.array([getattr(d, name) for d in draws])
        assert values.min() >= lo and values.max() <= hi, name
        assert values.max() - values.min() > 0.8 * (hi - lo), f"{name} spans its range"
    assert {d.max_retries for d in draws} == {1, 2, 3} if cls is PlannerParams else True
    with pytest.raises(InvalidTypeError, match="Generator"):
        cls.draw(0)


@pytest.mark.parametrize("cls", [PlannerParams, EmgParams])
def test_bad_parameters_and_inputs_are_refused(cls: Any) -> None:
    good = cls.draw(np.random.default_rng(1))
    with pytest.raises(InvalidArgumentError, match="delay_s must be in"):
        dataclasses.replace(good, delay_s=-0.1)
    with pytest.raises(InvalidArgumentError, match="clearance_m"):
        dataclasses.replace(good, clearance_m=math.nan)
    with pytest.raises(InvalidTypeError, match="real number"):
        dataclasses.replace(good, noise_m="1 mm")
    with pytest.raises(InvalidTypeError, match="real number"):
        dataclasses.replace(good, turn_tol_rad=True)
    if cls is PlannerParams:
        with pytest.raises(InvalidTypeError, match="max_retries must be an int"):
            dataclasses.replace(good, max_retries=2.0)
        with pytest.raises(InvalidArgumentError, match="max_retries"):
            dataclasses.replace(good, max_retries=-1)
    op_cls: Any = PathPlanningOperator if cls is PlannerParams else EmgOperator
    with pytest.raises(InvalidTypeError, match="params must be"):
        op_cls(ParticipantParams.draw(np.random.default_rng(0)), 0)
    for bad_rng in (None, "seed", 1.5):
        with pytest.raises(InvalidTypeError, match="rng must be"):
            op_cls(good, bad_rng)
    with pytest.raises(InvalidArgumentError, match="rng must be"):
        op_cls(good, -1)
    with pytest.raises(InvalidTypeError, match="manual must be a bool"):
        op_cls(good, 0, manual="yes")
    op = op_cls(good, np.random.default_rng(2))
    with pytest.raises(InvalidArgumentError, match="target"):
        op.reset([0.0, math.inf, 0.0])
    with pytest.raises(InvalidTypeError, match="Observation"):
        op.act((0.0, np.zeros(3), 0.08))


def test_planner_rises_above_the_grasp_then_descends_vertically_and_closes_after_its_wait() -> None:
    x, z = TARGET[:2]
    for seed in (0, 1, 2):
        op = planner(seed)
        p = op.params
        run = kinematic(op)
        c = run.first_close()
        tcp = run.tcp[: c + 1]
        # first, to its clearance point straight above the grasp (reached within its lag) ...
        gap = np.hypot(tcp[:, 0] - x, tcp[:, 1] - (z + p.clearance_m))
        over = int(np.flatnonzero(gap < 0.015)[0])
        assert tcp[:over, 1].min() > z + 0.5 * p.clearance_m
        # ... then straight down: x at the target's all the way (its overshoots included), z falling
        final = tcp[over:]
        below = final[:, 1] < z + p.clearance_m - 0.015  # past its overshoot of the clearance point
        assert np.abs(final[below, 0] - x).max() < 0.02
        assert final[-1, 1] < final[0, 1] - 0.5 * p.clearance_m
        assert np.hypot(*(final[-1, :2] - TARGET[:2])) < 0.006
        pressed = [k.key for k in run.keys[over:c] if k.key != STOP]
        assert max(set(pressed), key=pressed.count) == 2
        # it never went for the planner's pre-grasp, 5 cm back along the approach axis
        pre = TARGET[:2] - APPROACH_OFFSET_M * approach_axis(TARGET[2])
        assert np.hypot(*(tcp[:, :2] - pre).T).min() > 0.015
        # nothing closed: it stopped, waited wait_s, then pressed close itself (one step)
        last_press = max(i for i, k in enumerate(run.keys[:c]) if k.key != STOP)
        assert run.time[c] - run.time[last_press] >= p.wait_s
        assert not run.keys[c + 1].close and run.keys[c].key == STOP
        assert run.phase[c] is Phase.WAIT
    # The project's participant, on the same stream, does go through the pre-grasp.
    participant = SimulatedParticipant(ParticipantParams.draw(np.random.default_rng(0)), 0)
    tcp = kinematic(participant).tcp
    assert np.hypot(*(tcp[:, :2] - pre).T).min() < 0.01


def test_planner_turns_before_descending_and_closes_itself_in_manual_mode() -> None:
    op = planner(4, manual=True)
    run = kinematic(op)
    c = run.first_close()
    assert abs(run.tcp[c, 2] - TARGET[2]) <= op.params.turn_tol_rad + np.deg2rad(3.0)
    turning = [i for i, k in enumerate(run.keys) if k.turn]
    assert turning and run.tcp[turning[-1], 1] > TARGET[1] + 0.5 * op.params.clearance_m
    # it closes as soon as it judges itself at the grasp: it does not wait for a system to
    assert run.phase[c] is Phase.WAIT and run.phase[c - 1] is Phase.DESCEND
    assert np.hypot(*(run.tcp[c, :2] - TARGET[:2])) < 0.006


def test_planner_backs_off_upward_when_blocked_then_retries_shifted_and_finally_gives_up() -> None:
    op = planner(5)
    p = op.params
    floor = TARGET[1] + 0.025  # clutter 2.5 cm above the grasp
    run = kinematic(op, floor_z=floor, steps=1000)
    keys = [k.key for k in run.keys]
    on_floor = np.flatnonzero(run.tcp[:, 1] <= floor + 1e-9)
    assert len(on_floor), "it came down onto the clutter"
    first_up = next(i for i in range(on_floor[0], len(keys)) if keys[i] == 8)
    # it kept pressing down while held fixed, then backed off upward
    held = [keys[i] for i in range(on_floor[0], first_up) if keys[i] != STOP]
    assert held and set(held) <= {1, 2, 3}
    assert run.time[first_up] - run.time[on_floor[0]] >= p.stall_s
    assert run.tcp[first_up:, 1].max() >= floor + 0.5 * p.backoff_m
    # its retries descend on lines shifted sideways: right, then left
    shifted = run.tcp[first_up:, 0] - TARGET[0]
    assert shifted.max() > 0.4 * p.shift_m
    assert shifted.min() < -0.4 * p.shift_m or p.max_retries == 1
    # after max_retries it gives up where it is and, after its wait, presses close there
    assert op.retries == p.max_retries + 1 and op.phase is Phase.DONE
    c = run.first_close()
    assert np.hypot(*(run.tcp[c, :2] - TARGET[:2])) > 0.02
    assert all(k.key == STOP for k in run.keys[c:])


def test_emg_speed_never_exceeds_the_keypads() -> None:
    extreme: dict[str, Any] = {"gain_per_s": 50.0, "signal_noise": 2.0, "tremor_m_s": 0.5, "drift_m_s": 0.5}
    for op in (emg(0), emg(1, manual=True), emg(2, **extreme), emg(3, deadband_m_s=0.0, **extreme)):
        speed = np.hypot(*kinematic(op, steps=300).velocity.T)
        assert speed.max() <= KEYPAD_SPEED_M_S * (1.0 + 1e-12)
    assert speed.max() > 0.99 * KEYPAD_SPEED_M_S


def quiet(**changes: Any) -> EmgOperator:
    """An EMG user with no perception noise, tremor, drift or fatigue unless asked."""
    base: dict[str, Any] = {
        "noise_m": 0.0,
        "angle_noise_rad": 0.0,
        "tremor_m_s": 0.0,
        "drift_m_s": 0.0,
        "fatigue": 0.0,
    }
    return emg(7, **{**base, "gain_per_s": 1.5, "clearance_m": 0.05, **changes})


def held_still(op: EmgOperator, tcp: np.ndarray, steps: int, t0: float = 0.0) -> np.ndarray:
    """(steps, 2) velocities with the hand shown fixed at ``tcp``."""
    return np.array([(op.act(Observation(t0 + i * DT, tcp, 0.08)), op.velocity)[1] for i in range(steps)])


def test_emg_noise_grows_with_the_commanded_speed() -> None:
    above = TARGET + np.array([0.0, 0.05, 0.0])  # the clearance point
    spread = {}
    for where, height in (("far", 0.08), ("near", 0.025)):
        op = quiet(signal_noise=0.3)
        op.reset(TARGET)
        v = held_still(op, above + np.array([0.0, height, 0.0]), 1500)
        assert op.phase is EmgPhase.CLEAR and np.mean(v[:, 1]) < 0.0  # heading down to it
        spread[where] = float(np.sqrt(v.var(0).sum()))
    intended = {"far": KEYPAD_SPEED_M_S, "near": 1.5 * 0.025}
    assert spread["far"] > 1.5 * spread["near"]
    for where in spread:  # about signal_noise times the (deadband-offset) intended speed
        assert 0.1 < spread[where] / intended[where] < 0.5


def test_emg_fatigue_lowers_its_top_speed_over_the_session_across_trials() -> None:
    op = quiet(fatigue=0.2)
    far = np.array([0.0, 0.3, 0.0])  # 15 cm above its clearance point: saturated
    op.reset(TARGET)
    v = np.hypot(*held_still(op, far, 3000).T)  # 0 .. 120 s
    early, late = v[:50].max(), v[-50:].max()
    assert early == pytest.approx(KEYPAD_SPEED_M_S, rel=0.01)
    assert late == pytest.approx(KEYPAD_SPEED_M_S * 0.8 ** (119.96 / 60.0), rel=0.01)
    op.retarget(TARGET)  # mid-trial: the session goes on
    assert op.session_s == pytest.approx(119.96)
    op.reset(TARGET)  # a new trial: its clock starts at 0, the session's goes on
    assert op.session_s == pytest.approx(119.96)
    again = np.hypot(*held_still(op, far, 50).T).max()
    assert again < 0.9 * early and again <= late


def test_emg_closes_by_dwelling_still_near_its_target() -> None:
    for seed in (0, 1, 2):
        op = emg(seed)
        run = kinematic(op)
        c = run.first_close()
        assert np.hypot(*(run.tcp[c, :2] - TARGET[:2])) < op.params.near_m + 0.004
        before = np.hypot(*run.velocity[c - int(0.8 * op.params.close_dwell_s / DT) : c].T)
        assert before.mean() < 0.005
        assert run.keys[c] == KeyInput(close=True) and not run.velocity[c].any()
        assert not any(k.close for k in run.keys[:c])


def test_emg_rotates_by_switching_modes_in_manual_mode() -> None:
    op = emg(3, manual=True)
    run = kinematic(op)
    turning = np.array([k.turn != 0 for k in run.keys])
    moving = np.hypot(*run.velocity.T) > 0.0
    assert turning.any() and not (turning & moving).any(), "one function at a time"
    first_turn, last_turn = np.flatnonzero(turning)[[0, -1]]
    assert run.time[first_turn] - run.time[np.flatnonzero(moving[:first_turn])[-1]] >= op.params.switch_s
    assert (
        run.time[np.flatnonzero(moving[last_turn:])[0] + last_turn] - run.time[last_turn]
        >= op.params.switch_s
    )
    c = run.first_close()
    assert abs(run.tcp[c, 2] - TARGET[2]) <= op.params.turn_tol_rad + np.deg2rad(3.0)


# ---------------------------------------------------------------------------------------------
# PHYSICS: full trials (TrialSetup.prepare + run_trial) on a few development scenes (seeds < 1000).
# About 10 s here; success is not asserted tightly (manual mode with a tilted grasp defeats
# every operator model in some scenes), only that each model succeeds somewhere in each mode.

PHYSICS_SEEDS = (2, 3, 5)


@functools.cache
def dev_setup(seed: int) -> TrialSetup:
    return TrialSetup.prepare(seed)


@pytest.mark.parametrize("kind", sorted(MAKERS))
@pytest.mark.parametrize("mode", ["manual", "greedy"])
def test_physics_each_model_completes_trials_and_succeeds_somewhere(kind: str, mode: str) -> None:
    outcomes = []
    for seed in PHYSICS_SEEDS:
        op = MAKERS[kind](seed, mode == "manual")
        log = run_trial(dev_setup(seed), mode, op)
        m = metrics(log)
        assert m.outcome in OUTCOMES and log.operator == kind
        outcomes.append(m.outcome)
    assert "success" in outcomes, outcomes
