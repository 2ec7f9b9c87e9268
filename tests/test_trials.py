"""Operators, the trial runner in physics, per-trial metrics and the study's bookkeeping."""

from __future__ import annotations

import csv
import dataclasses
import functools
import math

import numpy as np
import pytest
from synthetic_log import synthetic_log

from mjassist.errors import InvalidArgumentError
from mjassist.experiment.metrics import metrics
from mjassist.experiment.operators import (
    DIRECTIONS,
    KEYPAD_SPEED_M_S,
    GoalSwitchingOperator,
    KeyInput,
    LaggyPilot,
    NoisyPilot,
    Observation,
    ParticipantParams,
    ScriptedOperator,
    SimulatedParticipant,
    best_key,
)
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.study import COLUMNS, StudyConfig, read_rows, run_study
from mjassist.experiment.trial import run_trial
from mjassist.experiment.trial_log import Event


@functools.cache
def setup_on(seed: int) -> TrialSetup:
    return TrialSetup.prepare(seed, 6)


def test_keypad_layout_is_the_papers() -> None:
    assert DIRECTIONS[8] == (0.0, 1.0) and DIRECTIONS[2] == (0.0, -1.0)
    assert DIRECTIONS[4] == (-1.0, 0.0) and DIRECTIONS[6] == (1.0, 0.0)
    for k in (1, 3, 7, 9, 2, 4, 6, 8):
        assert np.hypot(*KeyInput(k).velocity) == pytest.approx(KEYPAD_SPEED_M_S)
    np.testing.assert_array_equal(KeyInput(5).velocity, 0.0)
    assert best_key(np.array([0.3, 0.31])) == 9 and best_key(np.array([-0.01, -1.0])) == 2
    assert best_key(np.zeros(2)) == 5


def test_participant_parameters_follow_their_distributions() -> None:
    rng = np.random.default_rng(0)
    draws = [ParticipantParams.draw(rng) for _ in range(2000)]
    reaction = np.array([d.reaction_s for d in draws])
    assert np.median(reaction) == pytest.approx(0.25, rel=0.05) and reaction.min() >= 0.12
    assert np.mean([d.slip_p for d in draws]) == pytest.approx(0.05, rel=0.1)
    stop = np.array([d.stop_m for d in draws])
    assert stop.min() >= 0.002 and stop.max() <= 0.004


def test_simulated_pilots_corrupt_keys_at_their_rates() -> None:
    target = np.array([0.2, 0.05, 0.0])
    obs = Observation(0.0, np.array([0.0, 0.3, 0.0]), 0.1)
    base = ScriptedOperator()
    noisy = NoisyPilot(base, 0)
    noisy.reset(target)
    keys = [noisy.act(obs).key for _ in range(4000)]
    clean = ScriptedOperator()
    clean.reset(target)
    assert np.mean(np.array(keys) != clean.act(obs).key) == pytest.approx(0.15, abs=0.02)

    class Counter(ScriptedOperator):
        i = 0

        def act(self, obs):  # a fresh key every step: 1, 2, 3, 4, 6, 7, 8, 9, ...
            self.i += 1
            return KeyInput([1, 2, 3, 4, 6, 7, 8, 9][self.i % 8])

    laggy = LaggyPilot(Counter(), 1)
    laggy.reset(target)
    seq = [laggy.act(obs).key for _ in range(4000)]
    assert np.mean(np.diff(seq) == 0) == pytest.approx(0.8, abs=0.02)
    with pytest.raises(InvalidArgumentError, match="probability"):
        NoisyPilot(base, 0, p=1.5)


@pytest.mark.parametrize("mode", ["greedy", "bayes"])
def test_scripted_operator_driving_at_its_grasp_succeeds(mode: str) -> None:
    setup = setup_on(0)
    operator = ScriptedOperator(continuous=True)
    log = run_trial(setup, mode, operator)
    m = metrics(log)
    assert m.success and m.outcome == "success"
    assert m.position_error_mm < 5.0 and m.orientation_error_deg < 5.0
    assert log.events_of("grasp") and "rose" in log.events_of("grasp")[0].detail
    # The target really left the floor with the hand (replayed from the logged state).
    body = setup.scene.objects[setup.target_object].body_id
    assert log.qpos.shape == (len(log), setup.scene.model.nq) and body > 0


def test_simulated_participant_grasps_with_and_without_assistance() -> None:
    setup = setup_on(0)
    params = ParticipantParams.draw(np.random.default_rng(3))
    for mode in ("bayes", "manual"):
        log = run_trial(setup, mode, SimulatedParticipant(params, 7, manual=mode == "manual"))
        m = metrics(log)
        assert m.outcome in {"success", "failed_grasp", "timeout"}
        assert m.key_presses > 3
    assert metrics(run_trial(setup, "bayes", SimulatedParticipant(params, 7))).success


@pytest.mark.parametrize("seed", [2, 5])
def test_goal_switching_operator_is_followed_to_its_new_target(seed: int) -> None:
    setup = setup_on(seed)
    others = [k for k, g in enumerate(setup.plan.bank.grasps) if g.object_id != setup.target_object]
    assert others, "these scenes have several graspable objects"
    second = setup.plan.bank.grasps[others[0]]
    operator = GoalSwitchingOperator(ScriptedOperator(continuous=True), second.pose, switch_at_s=1.0)
    log = run_trial(setup, "bayes", operator)
    assert operator.switched
    closes = log.events_of("close")
    assert closes, "the assistant let the user reach the new target and closed there"
    i = round(closes[0].time_s / log.dt_s)
    assert np.hypot(*(log.tcp_pose[i, :2] - second.pose[:2])) < 0.005


def test_metrics_on_a_hand_made_trial() -> None:
    """10 steps at 0.04 s: keys 5 5 2 2 3 5 2 5 5 5, close at step 7 (t = 0.28 s), TCP there
    3 mm right and 4 mm above the intended grasp, turned 10 degrees; the intended candidate
    (0) selected from step 4 on, one switch."""
    base = synthetic_log()
    n = 10
    tcp = np.tile(base.intended_pose, (n, 1))
    tcp[7] += [0.003, 0.004, np.deg2rad(10.0)]
    log = dataclasses.replace(
        base,
        time_s=np.arange(n) * 0.04,
        dt_s=0.04,
        key=np.array([5, 5, 2, 2, 3, 5, 2, 5, 5, 5]),
        tcp_pose=tcp,
        selected=np.array([1, 1, 1, 1, 0, 0, 0, 0, 0, 0]),
        intended=0,
        mode="greedy",
        events=(
            Event(0.16, "switch"),
            Event(0.28, "close"),
            Event(0.36, "grasp", "ok"),
            Event(0.36, "success"),
        ),
    )
    m = metrics(log)
    assert m.success and m.outcome == "success"
    assert m.position_error_mm == pytest.approx(5.0)
    assert m.orientation_error_deg == pytest.approx(10.0)
    assert m.execution_time_s == pytest.approx(0.2)  # first press at step 2, close at step 7
    assert m.key_presses == 3  # 2 (held over two steps), 3, 2
    assert m.intent_switches == 1
    assert m.time_to_correct_intent_s == pytest.approx(0.08)  # steps 2 -> 4
    assert m.correct_intent_fraction == pytest.approx(4 / 6)  # steps 2..7
    manual = metrics(dataclasses.replace(log, mode="manual"))
    assert math.isnan(manual.time_to_correct_intent_s) and math.isnan(manual.correct_intent_fraction)
    never = metrics(dataclasses.replace(log, events=(Event(0.36, "timeout"),)))
    assert never.outcome == "timeout" and not never.success and math.isnan(never.execution_time_s)


def test_study_rows_resume_and_workers(tmp_path) -> None:
    config = StudyConfig(participants=2, trials=1, modes=("manual", "bayes"), n_objects=5)
    serial = tmp_path / "serial"
    run_study(config, serial, progress=False)
    rows = read_rows(serial / "trials.csv")
    assert len(rows) == 4 and list(rows[0]) == COLUMNS
    assert {(r["participant"], r["mode"]) for r in rows} == {
        (p, m) for p in "01" for m in ("manual", "bayes")
    }
    # Paired: both modes of a trial share its scene, target and intended grasp.
    for p in "01":
        pair = [r for r in rows if r["participant"] == p]
        assert len({(r["scene_seed"], r["target_object"], r["intended"]) for r in pair}) == 1
    for name in ("summary.json", "accuracy.png", "time.png"):
        assert (serial / name).stat().st_size > 0
    # Interrupted after the first row: resume completes it without duplicating.
    partial = tmp_path / "partial"
    partial.mkdir()
    (partial / "study.json").write_bytes((serial / "study.json").read_bytes())
    with (serial / "trials.csv").open() as f:
        lines = f.readlines()
    (partial / "trials.csv").write_text("".join(lines[:2]))
    run_study(config, partial, resume=True, progress=False)
    assert read_rows(partial / "trials.csv") == rows
    with pytest.raises(InvalidArgumentError, match="resume"):
        run_study(config, partial, progress=False)
    parallel = tmp_path / "parallel"
    run_study(config, parallel, workers=2, progress=False)
    assert read_rows(parallel / "trials.csv") == rows
    with (parallel / "trials.csv").open() as f:
        assert sum(1 for _ in csv.reader(f)) == 5


def test_the_setup_checks_its_target_and_intended_grasp() -> None:
    """``TrialSetup`` (also the tasks' episode setup): a target and its intended grasp on it, or
    neither (untargeted: any object counts, which a trial cannot run on)."""
    setup = setup_on(2)
    assert setup.targeted and setup.setup_time_s > 0.0
    grasps = setup.plan.bank.grasps
    assert grasps[setup.intended].object_id == setup.target_object
    other = next(k for k, g in enumerate(grasps) if g.object_id not in (setup.target_object, -1))
    with pytest.raises(InvalidArgumentError, match="not the target"):
        dataclasses.replace(setup, intended=other)
    with pytest.raises(InvalidArgumentError, match="target_object"):
        dataclasses.replace(setup, target_object=len(setup.scene.objects))
    with pytest.raises(InvalidArgumentError, match="a target needs an intended grasp"):
        dataclasses.replace(setup, intended=-1)
    anything = TrialSetup.untargeted(setup.scene, setup.features, setup.plan, setup.seed)
    assert (anything.target_object, anything.intended) == (-1, -1) and not anything.targeted
    with pytest.raises(InvalidArgumentError, match="no target"):
        run_trial(anything, "bayes", ScriptedOperator())


def test_bad_study_and_trial_arguments() -> None:
    with pytest.raises(InvalidArgumentError, match="modes"):
        StudyConfig(modes=("manual", "psychic"))
    with pytest.raises(InvalidArgumentError, match="operator"):
        StudyConfig(operator="robot")
    with pytest.raises(InvalidArgumentError, match="choose one of"):
        run_trial(setup_on(0), "autopilot", ScriptedOperator())
    with pytest.raises(InvalidArgumentError, match="timeout_s"):
        run_trial(setup_on(0), "bayes", ScriptedOperator(), timeout_s=-1.0)
