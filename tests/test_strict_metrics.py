"""Strict metrics against constructed trial logs with known answers."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

import mjassist as mja
from mjassist.errors import InvalidArgumentError
from mjassist.experiment.phases import TRIAL_PHASES
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.strict import MIN_HELD_S, strict_metrics
from mjassist.experiment.trial import OBSERVE_S, run_trial
from mjassist.experiment.trial_log import Event, TrialLog


@functools.cache
def _success() -> TrialLog:
    """A real trial that succeeds strictly: the scripted operator on a development scene."""
    setup = TrialSetup.prepare(2, 6)
    log = run_trial(setup, "greedy", mja.ScriptedOperator())
    assert strict_metrics(log).grasp_success
    return log


def _close_index(log: TrialLog) -> int:
    return round(log.events_of("close")[0].time_s / log.dt_s)


def test_a_clean_grasp_passes_every_check() -> None:
    log = _success()
    m = strict_metrics(log)
    assert m.closed and m.object_success and m.grasp_success and m.lenient_success
    assert m.position_error_mm < 5.0 and m.orientation_error_deg < 5.0
    assert m.max_displacement_mm < 10.0 and m.max_rotation_deg < 10.0
    # The log runs OBSERVE_S past the verdict, so the hold it shows is at least the strict 1 s.
    assert MIN_HELD_S <= m.held_s <= MIN_HELD_S + OBSERVE_S + 0.5
    close = _close_index(log)
    first = int(np.flatnonzero(log.key != 5)[0])
    assert m.time_to_success_s == pytest.approx((close - first) * log.dt_s)
    assert m.execution_time_s == m.time_to_success_s
    speed = np.hypot(*log.user_velocity[: close + 1].T)
    assert m.input_effort_m == pytest.approx(float(speed.sum() * log.dt_s))


def test_a_close_on_another_candidate_is_an_object_but_not_a_grasp_success() -> None:
    log = _success()
    close = _close_index(log)
    tcp = log.tcp_pose.copy()
    tcp[close, 0] += 0.012  # the hand closed 12 mm from the intended grasp: another candidate
    m = strict_metrics(dataclasses.replace(log, tcp_pose=tcp))
    assert m.object_success and not m.grasp_success
    assert m.position_error_mm > 10.0
    assert m.time_to_success_s == log.timeout_s  # not a success: counted at the timeout
    turned = log.tcp_pose.copy()
    turned[close, 2] += math.radians(20.0)
    assert not strict_metrics(dataclasses.replace(log, tcp_pose=turned)).grasp_success


def test_a_knocked_over_neighbour_fails_the_object_success() -> None:
    log = _success()
    close = _close_index(log)
    poses = log.object_pose.copy()
    other = next(k for k in range(poses.shape[1]) if k != log.target_object)
    poses[close // 2 :, other, 0] += 0.015  # pushed 15 mm halfway through the reach
    m = strict_metrics(dataclasses.replace(log, object_pose=poses))
    assert not m.object_success and not m.grasp_success and m.lenient_success
    assert m.max_displacement_mm == pytest.approx(15.0, abs=1.0)
    tipped = log.object_pose.copy()
    tipped[close // 2 :, other, 2] += math.radians(30.0)
    m = strict_metrics(dataclasses.replace(log, object_pose=tipped))
    assert not m.object_success and m.max_rotation_deg == pytest.approx(30.0, abs=2.0)
    # A neighbour moved after the close (lifted along, say) is not a disturbance of the reach.
    late = log.object_pose.copy()
    late[close + 1 :, other, 0] += 0.05
    assert strict_metrics(dataclasses.replace(log, object_pose=late)).object_success


def test_a_drop_after_half_a_second_fails() -> None:
    log = _success()
    close = _close_index(log)
    poses = log.object_pose.copy()
    z = poses[:, log.target_object, 1]
    lifted = np.flatnonzero(z - z[close] >= TRIAL_PHASES.success_rise_m)
    drop = lifted[0] + round(0.5 / log.dt_s)
    poses[drop:, log.target_object, 1] = z[close]  # back on the floor 0.5 s into the hold
    m = strict_metrics(dataclasses.replace(log, object_pose=poses))
    assert not m.object_success and not m.grasp_success and m.held_s == 0.0
    # Lifted again for the last 0.5 s only: still short of the 1 s hold.
    poses[-round(0.5 / log.dt_s) :, log.target_object, 1] = log.object_pose[-1, log.target_object, 1]
    m = strict_metrics(dataclasses.replace(log, object_pose=poses))
    assert not m.object_success and 0.4 <= m.held_s <= 0.5


def test_a_trial_that_never_closed() -> None:
    log = _success()
    close = _close_index(log)
    events = tuple(e for e in log.events if e.kind not in ("close", "success", "grasp", "contact"))
    cut = dataclasses.replace(
        log,
        events=(*events, Event(close * log.dt_s, "timeout", "constructed")),
    )
    m = strict_metrics(cut)
    assert not m.closed and not m.object_success and not m.lenient_success
    assert math.isnan(m.position_error_mm) and math.isnan(m.execution_time_s)
    assert m.time_to_success_s == log.timeout_s


def test_a_log_without_object_poses_is_refused() -> None:
    log = dataclasses.replace(_success(), object_pose=np.zeros((0, 0, 3)))
    with pytest.raises(InvalidArgumentError, match="object poses"):
        strict_metrics(log)
