"""What the viewer's session records, driven without a viewer: keys queued as the viewer's
callback queues them, control steps taken as the control thread takes them. A toggled trial is
recorded as the modes it ran in with its toggle events; a trial given up is ``abandoned`` with
its reason, not a timeout; a reach that runs out of time is a timeout; switch events say from
which candidate to which; the control loop's timing comes out of the state log."""

from __future__ import annotations

import functools
import io
import json
import time

import numpy as np
import pytest

import mjassist as mja
from mjassist.assistance.assist import Mode
from mjassist.experiment.metrics import metrics
from mjassist.teleop.media import ProgressLine
from mjassist.teleop.overlay import candidate_labels
from mjassist.teleop.session import _Session
from mjassist.teleop.timing import ControlTiming
from mjassist.teleop.trial import BINDINGS, TeleopTrial


@functools.cache
def setup2() -> mja.TrialSetup:
    return mja.TrialSetup.prepare(2, 6)


def code(name: str) -> int:
    return next(b.keycode for b in BINDINGS if b.name == name)


def session(mode: str = "manual", **options) -> tuple[_Session, io.StringIO]:
    s = _Session(setup2(), Mode(mode), 2, 6, **options)
    s.state_log = io.StringIO()
    return s, s.state_log


def steps(s: _Session, n: int) -> None:
    for _ in range(n):
        assert s._control_step(time.perf_counter()) is None


def test_a_toggled_trial_is_recorded_as_the_modes_it_ran_in() -> None:
    s, state = session("manual")
    s.keys.put(code("KP_2"))
    steps(s, 10)
    s.keys.put(code("Return"))  # assistance on: bayes from the next step
    steps(s, 8)
    s.keys.put(code("Return"))  # and off again
    steps(s, 5)
    s.keys.put(code("F8"))  # the next target: this trial is given up
    steps(s, 1)
    log = s.logs[0]
    assert list(log.modes) == ["manual"] * 10 + ["bayes"] * 8 + ["manual"] * 5
    on, off = log.events_of("assist_on"), log.events_of("assist_off")
    assert [(e.time_s, e.detail) for e in on] == [(pytest.approx(10 * log.dt_s), "bayes")]
    assert [e.time_s for e in off] == [pytest.approx(18 * log.dt_s)]
    assert [e.detail for e in log.events_of("abandoned")] == ["next_target"]
    assert log.abandoned and metrics(log).outcome == "abandoned"
    assert log.mode == "bayes"  # assisted at some point: labelled by the assisting mode
    rows = [json.loads(line) for line in state.getvalue().splitlines()]
    assert [r["mode"] for r in rows[:23]] == list(log.modes)
    assert "assist_on" in rows[10]["events"] and "Return" in rows[10]["pressed"]


@pytest.mark.parametrize(("action", "reason"), [("reset", "restart"), ("F9", "new_scene")])
def test_restart_and_new_scene_abandon_the_trial(action: str, reason: str) -> None:
    s, _ = session("greedy")
    s.keys.put(code("KP_2"))
    steps(s, 6)
    if action == "reset":
        s._reset.set()  # what the display thread sets when the viewer reset its data
        steps(s, 1)
        assert s.n_trials == 2 and len(s.trial.rec.time) == 1  # a fresh trial took the step
    else:
        s.keys.put(code(action))
        assert s._control_step(time.perf_counter()) == "scene"  # the display reopens the viewer
    (log,) = s.logs
    assert [e.detail for e in log.events_of("abandoned")] == [reason]
    assert metrics(log).outcome == "abandoned" and len(log) == 6


def test_a_reach_out_of_time_is_a_timeout_not_abandoned() -> None:
    s, _ = session("manual", timeout_s=0.4)
    s.keys.put(code("KP_6"))
    steps(s, 14)
    assert s.trial.over and s.trial.timed_out
    tcp = s.trial.grip.tcp_pose(s.data).copy()
    steps(s, 5)  # the hand stays where the time ran out
    np.testing.assert_allclose(s.trial.grip.tcp_pose(s.data)[:2], tcp[:2], atol=2e-3)
    s._end_trial("quit")
    (log,) = s.logs
    assert len(log) == 10 and log.timeout_s == 0.4
    assert not log.abandoned and metrics(log).outcome == "timeout"
    assert log.events_of("timeout")[0].time_s == pytest.approx(0.4)


def test_a_judged_trial_is_not_abandoned_by_the_next() -> None:
    setup = setup2()
    trial = TeleopTrial(setup, setup.scene.new_data(), Mode.BAYES, assisted=True)
    operator = mja.SimulatedParticipant(mja.ParticipantParams.draw(np.random.default_rng(0)), 1)
    operator.reset(setup.intended_pose)

    def keys() -> mja.KeyInput:
        t = trial.ticks * trial.dt
        tcp, aperture = trial.grip.tcp_pose(trial.data), trial.grip.aperture(trial.data)
        return operator.act(mja.Observation(t, tcp, aperture))

    while trial.verdict is None and trial.time_s < 20.0:
        trial.advance(trial.time_s + 0.2, keys, lambda record: None)
    assert trial.verdict == "success"
    trial.abandon("next_target")
    log = trial.log()
    assert log is not None and not log.abandoned and metrics(log).outcome == "success"
    with pytest.raises(mja.InvalidArgumentError, match="restart"):
        trial.abandon("bored")


def test_switch_events_name_the_candidates_they_switch_between() -> None:
    setup = mja.TrialSetup.prepare(0, 8)
    params = mja.ParticipantParams.draw(np.random.default_rng(3))
    switches = []
    for seed in range(4):
        log = mja.run_trial(setup, "greedy", mja.SimulatedParticipant(params, seed))
        for e in log.events_of("switch"):
            a, b = (int(v) for v in e.detail.split(" -> "))
            i = round(e.time_s / log.dt_s)
            assert (log.selected[i - 1], log.selected[i]) == (a, b) and a != b
            switches.append(e)
    assert switches, "no switch in four greedy trials: the test shows nothing"


def test_control_timing_summary_is_the_periods_it_saw() -> None:
    timing = ControlTiming(0.04)
    for wall in (0.0, 0.04, 0.08, 0.20, 0.24):
        timing.tick(wall)
    timing.pause()
    timing.tick(10.0)  # a new run: no period across the pause
    timing.tick(10.04)
    out = timing.summary()
    assert out["control_steps"] == 6
    assert out["control_period_max_ms"] == pytest.approx(120.0)
    assert out["control_period_p50_ms"] == pytest.approx(40.0)
    assert out["real_time_factor"] == pytest.approx(5 * 0.04 / 0.28)


def test_state_log_has_the_control_period() -> None:
    s, state = session("manual")
    for _ in range(6):
        s._control_step(time.perf_counter())
        time.sleep(0.01)
    rows = [json.loads(line) for line in state.getvalue().splitlines()]
    assert rows[0]["period_ms"] is None and all(r["period_ms"] >= 9.0 for r in rows[1:])


def test_progress_line_without_a_terminal_reports_quarters() -> None:
    seen: list[str] = []
    bar = ProgressLine("video 1 of 1", seen.append, stream=io.StringIO())
    for done in range(101):
        bar(done, 100)
    assert seen == [f"video 1 of 1: {n}/100 frames" for n in (0, 25, 50, 75, 100)]


def test_candidates_near_each_other_share_a_label() -> None:
    at = np.array([[0.0, 0, 0], [0.005, 0, 0], [0.1, 0, 0], [0.1, 0, 0.01]])
    labels = candidate_labels(at, intended=1)
    assert [text for _, text in labels] == ["0/1*", "2/3"]
    np.testing.assert_array_equal(labels[1][0], at[2])
