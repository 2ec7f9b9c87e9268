"""Spatial trials in physics: the 3D keypad through the spatial assistant, the grip, lift and
hold, the strict metrics read from the log, and the study and evaluation in the spatial world."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.evaluation import EvaluationConfig, run_evaluation
from mjassist.experiment.spatial_keys import SpatialKeyInput, SpatialOperator
from mjassist.experiment.spatial_operators import SpatialScriptedOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.spatial_trial import run_spatial_trial
from mjassist.experiment.strict import strict_metrics
from mjassist.experiment.study import StudyConfig, run_study
from mjassist.geometry import se3

SEED = 1  # a development seed


@pytest.fixture(scope="module")
def setup() -> SpatialTrialSetup:
    return SpatialTrialSetup.prepare(SEED)


@pytest.fixture(scope="module")
def bayes_log(setup):
    return run_spatial_trial(setup, "bayes", SpatialScriptedOperator(), timeout_s=20.0)


class Idle(SpatialOperator):
    name = "idle"

    def reset(self, target):
        pass

    def act(self, obs):
        return SpatialKeyInput()


def test_setup_plans_from_what_was_sensed_and_intends_a_grasp_that_holds(setup):
    bank = setup.plan.bank
    assert len(bank) > 0 and setup.targeted
    assert bank.grasps[setup.intended].object_id == setup.target_object
    # the assistant's candidates were never executed in physics
    assert all(g.verification is None for g in bank.grasps)
    assert setup.intended_pose.shape == (7,)


def test_assisted_trial_grasps_the_intended_grasp_and_holds_it(setup, bayes_log):
    log = bayes_log
    n, k = len(log), len(setup.scene.objects)
    assert log.tcp_pose.shape == (n, 7) and log.user_velocity.shape == (n, 3)
    assert log.command.shape == (n, 8) and log.object_pose.shape == (n, k, 7)
    kinds = [e.kind for e in log.events]
    assert kinds.index("close") < kinds.index("success")
    m = strict_metrics(log)
    assert m.closed and m.object_success and m.grasp_success
    assert m.position_error_mm < 10.0 and m.orientation_error_deg < 15.0
    assert m.held_s >= 1.0
    # the target is up in the air at the end: lifted the lift's success rise above its start
    z = log.object_pose[:, setup.target_object, 2]
    assert z[-1] - z[0] >= 0.04
    # the user only drove the position: every keypad velocity at most 0.1 m/s
    assert np.linalg.norm(log.user_velocity, axis=1).max() <= 0.1 + 1e-12


def test_the_system_set_the_orientation_to_the_grasps(setup, bayes_log):
    """The start orientation differs from the intended grasp's; the scripted user never turns."""
    log = bayes_log
    close = round(log.events_of("close")[0].time_s / log.dt_s)
    start_angle = float(se3.quat_angle(log.tcp_pose[0, 3:], setup.intended_pose[3:]))
    m = strict_metrics(log)
    assert math.degrees(start_angle) > m.orientation_error_deg
    assert close > 0


def test_trials_are_deterministic(setup, bayes_log):
    again = run_spatial_trial(setup, "bayes", SpatialScriptedOperator(), timeout_s=20.0)
    assert np.array_equal(again.qpos, bayes_log.qpos)
    assert again.events == bayes_log.events


def test_manual_trial_turns_and_closes_by_itself(setup):
    log = run_spatial_trial(setup, "manual", SpatialScriptedOperator(manual=True), timeout_s=20.0)
    m = strict_metrics(log)
    assert m.closed, [e.kind for e in log.events]
    assert m.orientation_error_deg < 15.0
    assert np.all(log.selected == -1)


def test_an_idle_operator_times_out(setup):
    log = run_spatial_trial(setup, "bayes", Idle(), timeout_s=1.0)
    m = strict_metrics(log)
    kinds = [e.kind for e in log.events]
    assert kinds[-1] == "timeout" and "close" not in kinds
    assert not m.closed and not m.object_success
    assert m.time_to_success_s == 1.0
    assert math.isnan(m.position_error_mm)


def test_orientation_error_counts_the_grippers_half_turn_as_the_same_grasp(bayes_log):
    """A constructed log: the close pose turned by pi about its approach axis is the same grasp."""
    log = bayes_log
    close = round(log.events_of("close")[0].time_s / log.dt_s)
    tcp = log.tcp_pose.copy()
    tcp[close, 3:] = se3.quat_multiply(tcp[close, 3:], np.array([0.0, 0.0, 0.0, 1.0]))
    flipped = dataclasses.replace(log, tcp_pose=tcp)
    assert strict_metrics(flipped).orientation_error_deg == pytest.approx(
        strict_metrics(log).orientation_error_deg, abs=1e-6
    )
    tcp[close, 3:] = se3.quat_multiply(tcp[close, 3:], se3.quat_exp(np.array([0.0, 0.0, 0.5])))
    turned = dataclasses.replace(log, tcp_pose=tcp)
    assert strict_metrics(turned).orientation_error_deg > 20.0


def test_run_spatial_trial_rejects_bad_input(setup):
    from mjassist.experiment.setup import TrialSetup

    with pytest.raises(InvalidTypeError, match="SpatialTrialSetup"):
        run_spatial_trial(object.__new__(TrialSetup), "bayes", Idle())  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="timeout_s"):
        run_spatial_trial(setup, "bayes", Idle(), timeout_s=math.nan)
    with pytest.raises(InvalidArgumentError, match="unknown mode"):
        run_spatial_trial(setup, "autopilot", Idle())


def test_spatial_evaluation_writes_strict_rows(tmp_path):
    config = EvaluationConfig(
        scenes=1, split="dev", modes=("manual", "bayes"), operators=("participant",), world="spatial"
    )
    summary = run_evaluation(config, tmp_path, progress=False)
    assert summary["n_trials"] == 2
    text = (tmp_path / "evaluation.json").read_text()
    assert '"world": "spatial"' in text
    rows = (tmp_path / "trials.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("scene,operator,mode")


def test_spatial_evaluation_rows_are_the_same_serial_and_in_processes_and_resume(tmp_path):
    config = EvaluationConfig(
        scenes=2, split="dev", modes=("manual", "bayes"), operators=("planner",), world="spatial"
    )
    run_evaluation(config, tmp_path / "serial", progress=False)
    run_evaluation(config, tmp_path / "pool", workers=2, progress=False)
    serial = (tmp_path / "serial" / "trials.csv").read_text()
    assert (tmp_path / "pool" / "trials.csv").read_text() == serial
    # an interrupted run (its last scene's rows lost) resumes to the same file
    lines = serial.splitlines(keepends=True)
    (tmp_path / "serial" / "trials.csv").write_text("".join(lines[:3]))
    run_evaluation(config, tmp_path / "serial", resume=True, progress=False)
    assert (tmp_path / "serial" / "trials.csv").read_text() == serial


def test_spatial_study_runs_paired_modes(tmp_path):
    config = StudyConfig(participants=1, trials=1, modes=("manual", "bayes"), world="spatial")
    run_study(config, tmp_path, progress=False)
    rows = (tmp_path / "trials.csv").read_text().splitlines()
    assert len(rows) == 3
    assert all(",participant," in r for r in rows[1:])
