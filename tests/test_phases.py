"""The grip -> lift -> hold sequence (mjassist.experiment.phases): its order and timing against
known truth on a kinematic hand, the verdict, the two hold laws and clocks, and that trials,
the tasks and the scripted policy all step the one machine."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import mjassist.tasks as tasks
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment import phases, trial
from mjassist.experiment.operators import ScriptedOperator
from mjassist.experiment.phases import (
    HOLD_S,
    LIFT_M,
    LIFT_SPEED_M_S,
    MIN_RISE,
    SETTLE_GRIP_S,
    SUCCESS_RISE_M,
    TASK_HOLD_GAIN_PER_S,
    TASK_PHASES,
    TRIAL_PHASES,
    Clock,
    Phase,
    PhaseMachine,
    PhaseOrderError,
    PhaseSettings,
    Verdict,
)
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial import run_trial

DT = 0.04
ROOT = Path(__file__).resolve().parents[1]


def kinematic_run(
    settings: PhaseSettings, *, dt: float = DT, close_step: int = 0, sink_m_s: float = 0.0, steps: int = 200
) -> tuple[list[Phase], np.ndarray]:
    """Step a machine on a hand that moves exactly as commanded (less ``sink_m_s`` down), closed
    at control step ``close_step`` at (0, 0.1 m); the phase after each step and the TCP (n, 3)."""
    machine, tcp = PhaseMachine(dt, settings), np.array([0.0, 0.1, 0.3])
    seen, path = [], []
    for k in range(close_step, close_step + steps):
        now = k * dt
        if k == close_step:
            machine.close(tcp, now)
        else:
            machine.advance(tcp, now)
        v = machine.velocity(tcp)
        seen.append(machine.phase)
        path.append(tcp.copy())
        tcp[:2] += (v - [0.0, sink_m_s]) * dt
    return seen, np.array(path)


def runs(seen: list[Phase]) -> list[tuple[Phase, int]]:
    """(phase, steps spent in it) in order."""
    out: list[tuple[Phase, int]] = []
    for p in seen:
        if out and out[-1][0] is p:
            out[-1] = (p, out[-1][1] + 1)
        else:
            out.append((p, 1))
    return out


@pytest.mark.parametrize("settings", [TRIAL_PHASES, TASK_PHASES], ids=["trial", "task"])
def test_the_sequence_and_its_timing_on_a_kinematic_hand(settings: PhaseSettings) -> None:
    """grip SETTLE_GRIP_S still, lift LIFT_M at LIFT_SPEED_M_S (LIFT_M / LIFT_SPEED_M_S = 0.25 s),
    hold HOLD_S, then done; the hand rose LIFT_M (to within a step) and did not move sideways."""
    seen, path = kinematic_run(settings)
    order = runs(seen)
    assert [p for p, _ in order] == [Phase.GRIP, Phase.LIFT, Phase.HOLD, Phase.DONE]
    (_, grip), (_, lift), (_, hold), _ = order
    assert grip == round(SETTLE_GRIP_S / DT) == 5
    assert lift == math.ceil(LIFT_M / LIFT_SPEED_M_S / DT) == 7  # 0.25 s at 40 ms steps
    assert hold == math.ceil(HOLD_S / DT) == 3
    rise = path[-1, 1] - path[0, 1]
    assert LIFT_M <= rise < LIFT_M + LIFT_SPEED_M_S * DT
    np.testing.assert_array_equal(path[:, 0], 0.0)
    np.testing.assert_array_equal(path[:grip, 1], path[0, 1])  # still while gripping


def test_the_lift_speed_and_duration_at_a_fine_control_step() -> None:
    """At 2 ms steps the hand goes up LIFT_M at LIFT_SPEED_M_S in LIFT_M / LIFT_SPEED_M_S (0.25 s),
    to within a step (the step that reaches the height ends the lift)."""
    dt = 0.002
    machine, tcp = PhaseMachine(dt, TASK_PHASES), np.array([0.0, 0.0, 0.0])
    machine.close(tcp)
    lifting = 0
    while machine.phase is not Phase.DONE:
        machine.advance(tcp)
        v = machine.velocity(tcp)
        if machine.phase is Phase.LIFT:
            lifting += 1
            np.testing.assert_array_equal(v, [0.0, LIFT_SPEED_M_S])
        tcp[:2] += v * dt
    assert LIFT_M / LIFT_SPEED_M_S <= lifting * dt <= LIFT_M / LIFT_SPEED_M_S + dt + 1e-9
    assert LIFT_M <= tcp[1] < LIFT_M + LIFT_SPEED_M_S * dt


@pytest.mark.parametrize(
    ("rise", "held", "verdict"),
    [
        (MIN_RISE * LIFT_M, True, Verdict.SUCCESS),
        (LIFT_M, True, Verdict.SUCCESS),
        (np.nextafter(MIN_RISE * LIFT_M, 0.0), True, Verdict.FAILED),
        (LIFT_M, False, Verdict.FAILED),
        (0.0, False, Verdict.FAILED),
    ],
)
def test_the_verdict_is_success_iff_the_target_rose_min_rise_of_the_lift_held(
    rise: float, held: bool, verdict: Verdict
) -> None:
    assert pytest.approx(0.04) == SUCCESS_RISE_M and TASK_PHASES.success_rise_m == SUCCESS_RISE_M
    assert TRIAL_PHASES.verdict(rise, held) is verdict
    machine = PhaseMachine(DT)
    machine.close([0.0, 0.1, 0.0], 0.0)
    assert machine.judge(rise, held) is verdict and machine.verdict is verdict
    assert machine.phase is Phase.DONE and machine.advance([0.0, 0.2, 0.0], DT) == ()
    aloft = TASK_PHASES.held_aloft(np.array([rise, rise, 0.0]), np.array([held, False, True]))
    np.testing.assert_array_equal(aloft, [verdict is Verdict.SUCCESS, False, False])


def lifted(settings: PhaseSettings, dt: float = DT) -> PhaseMachine:
    """A machine closed at z = 0 and driven to HOLD with the TCP at (0, LIFT_M)."""
    machine, k = PhaseMachine(dt, settings), 0
    machine.close([0.0, 0.0, 0.0], 0.0)
    while machine.phase is not Phase.HOLD:
        k += 1
        machine.advance([0.0, LIFT_M, 0.0], k * dt)
    np.testing.assert_array_equal(machine.hold_at, [0.0, LIFT_M])
    return machine


def test_the_hold_laws() -> None:
    """Trials: the lift's law goes on (up below the lift height, still at or above it, nothing
    sideways); tasks: a servo to where the lift ended, gain 5/s (at most 0.5 / dt), clipped to
    the lift speed, which keeps a hand that sinks 2.5 mm/s within its steady-state error of
    0.5 mm, and goes on once done."""
    machine = lifted(TRIAL_PHASES)
    np.testing.assert_array_equal(machine.velocity([0.0, LIFT_M - 1e-6, 0.0]), [0.0, LIFT_SPEED_M_S])
    np.testing.assert_array_equal(machine.velocity([0.003, LIFT_M + 1e-6, 0.0]), [0.0, 0.0])
    machine.judge(LIFT_M, True)
    np.testing.assert_array_equal(machine.velocity([0.0, 0.0, 0.0]), [0.0, 0.0])  # judged: let go
    coarse = lifted(TASK_PHASES, dt=0.2)  # the gain is capped at 0.5 / dt = 2.5/s
    np.testing.assert_allclose(coarse.velocity([0.01, LIFT_M, 0.0]), [-0.025, 0.0])
    np.testing.assert_allclose(coarse.velocity([1.0, LIFT_M, 0.0]), [-LIFT_SPEED_M_S, 0.0])  # clipped
    sink = 0.0025
    seen, path = kinematic_run(TASK_PHASES, sink_m_s=sink, steps=80)
    held = np.array([p in (Phase.HOLD, Phase.DONE) for p in seen])
    assert seen[-1] is Phase.DONE and held.sum() > 50
    error = path[held, 1] - path[held][0, 1]
    assert np.all(error <= 0.0) and np.all(error > -sink / TASK_HOLD_GAIN_PER_S)
    assert error[-1] == pytest.approx(-sink / TASK_HOLD_GAIN_PER_S, rel=1e-3)


def test_the_clocks() -> None:
    """STEPS: the 0.2 s grip always lasts 5 steps of 40 ms. READINGS (the trials'): as long as
    ``k dt - k0 dt >= 0.2`` takes in floating point from the close at step k0: 5 or 6 steps."""
    lengths: dict[Clock, set[int]] = {Clock.STEPS: set(), Clock.READINGS: set()}
    for k0 in range(60):
        truth = next(n for n in range(1, 20) if (k0 + n) * DT - k0 * DT >= SETTLE_GRIP_S)
        for clock in Clock:
            seen, _ = kinematic_run(dataclasses.replace(TRIAL_PHASES, clock=clock), close_step=k0, steps=12)
            grip = runs(seen)[0][1]
            lengths[clock].add(grip)
            if clock is Clock.READINGS:
                assert grip == truth, k0
    assert lengths == {Clock.STEPS: {5}, Clock.READINGS: {5, 6}}


def test_the_machine_is_driven_in_order_and_its_settings_checked() -> None:
    machine = PhaseMachine(DT, TRIAL_PHASES)
    with pytest.raises(PhaseOrderError, match="operator"):
        machine.velocity([0.0, 0.0, 0.0])
    assert machine.advance([0.0, 0.0, 0.0], 0.0) == ()  # nothing to do in the reach
    with pytest.raises(InvalidArgumentError, match="now_s"):
        machine.close([0.0, 0.0, 0.0])  # the trials' clock needs readings
    machine = PhaseMachine(DT, TRIAL_PHASES)
    machine.close([0.0, 0.0, 0.0], 0.0)
    with pytest.raises(PhaseOrderError, match="close"):
        machine.close([0.0, 0.0, 0.0], DT)
    for bad in ({"lift_m": 0.0}, {"hold_s": -1.0}, {"settle_grip_s": math.nan}, {"min_rise": 1.5}):
        with pytest.raises(InvalidArgumentError, match=next(iter(bad))):
            PhaseSettings(**bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="clock"):
        PhaseSettings(clock="readings-ish")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="dt_s"):
        PhaseMachine(0.0)


# -- one machine for trials, tasks and the scripted policy ------------------------------------------


def test_the_constants_are_defined_once() -> None:
    """The two settings in use differ only in the hold law and the clock; the names trials and
    tasks used to define are gone; no module of experiment/, teleop/ or tasks/ gives them a number."""
    assert (
        dataclasses.replace(TRIAL_PHASES, hold_gain_per_s=TASK_HOLD_GAIN_PER_S, clock=Clock.STEPS)
        == TASK_PHASES
    )
    assert not hasattr(trial, "LIFT_M") and not hasattr(tasks.planar_grasp, "HOLD_GAIN_PER_S")
    assert tasks.planar_grasp.SUCCESS_RISE_M == SUCCESS_RISE_M
    names = ("SETTLE_GRIP_S", "LIFT_M", "LIFT_SPEED_M_S", "HOLD_S", "MIN_RISE", "HOLD_GAIN_PER_S")
    pattern = re.compile(rf"^\w*({'|'.join(names)})\s*=\s*[-+.\d]", re.MULTILINE)  # given a number
    sources = [ROOT / "mjassist" / d for d in ("experiment", "teleop")] + [ROOT / "tasks"]
    defining = {p.name for d in sources for p in d.glob("*.py") if pattern.search(p.read_text())}
    assert defining == {Path(phases.__file__).name}, f"phase constants defined in {sorted(defining)}"


def test_trials_step_the_machine_with_the_trial_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    """A physics trial: the hand still for the grip, then up at LIFT_SPEED_M_S (the lift's law
    through the hold); ``TrialStepper`` steps a ``PhaseMachine`` with ``TRIAL_PHASES``."""
    seen: list[PhaseMachine] = []

    class Recorded(PhaseMachine):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            seen.append(self)

    monkeypatch.setattr(trial, "PhaseMachine", Recorded)
    log = run_trial(TrialSetup.prepare(0, 5), "bayes", ScriptedOperator(continuous=True))
    (machine,) = seen
    assert machine.settings is TRIAL_PHASES
    assert machine.verdict is Verdict.SUCCESS and machine.phase is Phase.DONE
    close = round(log.events_of("close")[0].time_s / log.dt_s)
    vz = log.command[close + 1 :, 1]
    grip = int(np.argmax(vz > 0.0)) + 1  # control steps from the close to the lift
    assert grip in (5, 6)  # SETTLE_GRIP_S on the trials' clock (test_the_clocks)
    lift = vz[grip:]
    assert np.all(np.isin(lift, [0.0, LIFT_SPEED_M_S])) and lift[0] == LIFT_SPEED_M_S
    assert log.tcp_pose[-1, 1] - log.tcp_pose[close, 1] >= LIFT_M - 1e-3


def test_the_task_and_the_scripted_policy_step_the_machine_with_the_task_settings() -> None:
    """In ``assisted`` the task's machine goes reach, grip (5 steps), lift, hold, done; in
    ``manual`` the scripted policy's machine does the same on what it observes, until the success
    (at 4 cm of the 5 cm lift, here) makes the task hold the hand and ignore the policy."""
    kwargs = {"random": 0, "n_objects": 2, "n_samples": 200, "time_limit": 5.0}
    for name in ("assisted", "manual"):
        env = tasks.load("planar_grasp", name, task_kwargs=kwargs)
        policy = tasks.planar_grasp.ScriptedPolicy(env)
        time_step, seen = env.reset(), []
        while not time_step.last():
            time_step = env.step(policy(time_step))
            owner = env.task if name == "assisted" else policy
            seen.append(owner.phases.phase)
        machine = owner.phases
        assert type(machine) is PhaseMachine and machine.settings is TASK_PHASES
        order = runs(seen)
        full = [Phase.REACH, Phase.GRIP, Phase.LIFT, Phase.HOLD, Phase.DONE]
        assert [p for p, _ in order] == (full if name == "assisted" else full[:3])
        assert order[1][1] == 5 and env.task.succeeded
