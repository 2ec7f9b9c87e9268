"""The evaluation protocol's strict metrics, read from a ``TrialLog`` alone.

- ``object_success``: the fingers closed, the target then rose at least the lift's success rise
  (``TRIAL_PHASES.success_rise_m``, 4 cm) above where it was at the close and stayed there for the
  last ``MIN_HELD_S`` (1 s) or more of the log, and no other object moved more than
  ``DISPLACEMENT_LIMIT_M`` (10 mm) or turned more than ``ROTATION_LIMIT_RAD`` (10 degrees) from its
  settled pose before the close.
- ``grasp_success``: object success with the close within ``GRASP_POSITION_TOL_M`` (1 cm) and
  ``GRASP_ANGLE_TOL_RAD`` (15 degrees) of the operator's intended grasp.
- ``lenient_success``: the trial runner's own verdict (the target rose with both fingertips on it
  a moment after the lift, any candidate, neighbours ignored): the rule results were first
  reported on, kept so that the difference shows.
- ``position_error_mm`` / ``orientation_error_deg``: the TCP at the close against the intended
  grasp, for every trial that closed (NaN otherwise); in the spatial world the 3D distance and
  the rotation angle under the parallel gripper's half-turn symmetry about its approach axis.
- ``time_to_success_s``: from the first input to the close for a grasp success; the trial's
  timeout for any other trial (censored). ``execution_time_s``: first input to the close, NaN if
  it never closed.
- ``key_presses`` (presses of a direction key), ``input_effort_m`` (the path length the user's
  input commanded, m), ``intent_switches``, ``max_displacement_mm`` / ``max_rotation_deg`` (the
  most any other object moved before the close, or over the reach if none), ``held_s``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from mjassist.errors import InvalidArgumentError
from mjassist.experiment.operators import STOP
from mjassist.experiment.phases import TRIAL_PHASES
from mjassist.experiment.trial_log import TrialLog
from mjassist.geometry.space import SE2, SE3, PoseSpace

MIN_HELD_S = 1.0
DISPLACEMENT_LIMIT_M = 0.010
ROTATION_LIMIT_RAD = math.radians(10.0)
GRASP_POSITION_TOL_M = 0.010
GRASP_ANGLE_TOL_RAD = math.radians(15.0)


@dataclass(frozen=True)
class StrictMetrics:
    """One trial's numbers under the evaluation protocol (see the module docstring)."""

    closed: bool
    object_success: bool
    grasp_success: bool
    lenient_success: bool
    position_error_mm: float
    orientation_error_deg: float
    time_to_success_s: float
    execution_time_s: float
    key_presses: int
    input_effort_m: float
    intent_switches: int
    max_displacement_mm: float
    max_rotation_deg: float
    held_s: float

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def strict_metrics(log: TrialLog) -> StrictMetrics:
    """The strict numbers of one trial; InvalidArgumentError for a log without object poses."""
    n = len(log)
    if n == 0:
        raise InvalidArgumentError("the trial log has no steps")
    if log.object_pose.shape[:2] != (n, len(log.scene.objects)):
        raise InvalidArgumentError(
            f"the trial log has object poses of shape {log.object_pose.shape}, not ({n}, "
            f"{len(log.scene.objects)}, 3): strict metrics need every object's pose at every step"
        )
    if not 0 <= log.target_object < len(log.scene.objects):
        raise InvalidArgumentError(f"the trial log has no target object (target_object {log.target_object})")
    closes = log.events_of("close")
    close_i = min(n - 1, round(closes[0].time_s / log.dt_s)) if closes else None
    end = close_i if close_i is not None else _reach_end(log)
    first = _first_input(log, end)
    moved_m, turned_rad = _disturbance(log, end)
    tidy = moved_m <= DISPLACEMENT_LIMIT_M and turned_rad <= ROTATION_LIMIT_RAD
    held_s = _held_s(log, close_i) if close_i is not None else 0.0
    object_success = close_i is not None and tidy and held_s >= MIN_HELD_S - 1e-9
    if close_i is not None:
        tcp = log.tcp_pose[close_i]
        position_m = float(_space(log).translation_distance(tcp, log.intended_pose))
        angle_rad = abs(float(grasp_angle_rad(tcp, log.intended_pose)))
    else:
        position_m = angle_rad = math.nan
    grasp_success = bool(
        object_success and position_m <= GRASP_POSITION_TOL_M and angle_rad <= GRASP_ANGLE_TOL_RAD
    )
    execution_s = (close_i - first) * log.dt_s if close_i is not None else math.nan
    keys = log.key[: end + 1]
    presses = int(np.sum((keys != STOP) & (keys != np.r_[STOP, keys[:-1]])))
    speed = np.hypot(log.user_velocity[: end + 1, 0], log.user_velocity[: end + 1, 1])
    return StrictMetrics(
        closed=close_i is not None,
        object_success=bool(object_success),
        grasp_success=grasp_success,
        lenient_success=bool(log.events_of("success")),
        position_error_mm=1e3 * position_m,
        orientation_error_deg=math.degrees(angle_rad),
        time_to_success_s=execution_s if grasp_success else float(log.timeout_s),
        execution_time_s=execution_s,
        key_presses=presses,
        input_effort_m=float(np.sum(speed) * log.dt_s),
        intent_switches=len(log.events_of("switch")),
        max_displacement_mm=1e3 * moved_m,
        max_rotation_deg=math.degrees(turned_rad),
        held_s=held_s,
    )


def _space(log: TrialLog) -> PoseSpace:
    """The pose space of the log's world: SE(2) poses (3,) in the plane, SE(3) poses (7,) in space."""
    return SE2 if log.intended_pose.shape == (3,) else SE3


def grasp_angle_rad(tcp: np.ndarray, intended: np.ndarray) -> float:
    """Orientation error (rad) to the intended grasp; in space under the parallel gripper's
    symmetry (turned by pi about its approach axis, it is the same grasp with the pads swapped)."""
    if tcp.shape == (3,):
        return float(SE2.rotation_distance(tcp, intended))
    from mjassist.grasping.spatial_filters import symmetric_rotation_distance

    return float(symmetric_rotation_distance(tcp, intended))


def _reach_end(log: TrialLog) -> int:
    """The last step of the reach: before a timeout event, or the last step."""
    timeouts = log.events_of("timeout")
    if timeouts:
        return max(0, min(len(log) - 1, round(timeouts[0].time_s / log.dt_s) - 1))
    return len(log) - 1


def _first_input(log: TrialLog, end: int) -> int:
    """The first step with a key held or a velocity commanded (0 if none before ``end``)."""
    active = (log.key[: end + 1] != STOP) | np.any(log.user_velocity[: end + 1] != 0.0, axis=1)
    hits = np.flatnonzero(active)
    return int(hits[0]) if len(hits) else 0


def _disturbance(log: TrialLog, end: int) -> tuple[float, float]:
    """The most any object but the target moved (m) and turned (rad) from its pose at the start,
    over steps 0..``end``."""
    others = [k for k in range(log.object_pose.shape[1]) if k != log.target_object]
    if not others:
        return 0.0, 0.0
    poses = log.object_pose[: end + 1, others]  # (t, k, 3) or (t, k, 7)
    start = poses[:1]
    space = _space(log)
    moved = space.translation_distance(poses, start)
    turned = np.abs(space.rotation_distance(poses, start))
    return float(np.max(moved)), float(np.max(turned))


def _held_s(log: TrialLog, close_i: int) -> float:
    """How long (s) the target has been lifted at the end of the log: the last unbroken run of
    steps after the close with it at least the success rise above its height at the close."""
    z = _space(log).translation(log.object_pose[close_i:, log.target_object])[:, -1]
    lifted = z - z[0] >= TRIAL_PHASES.success_rise_m
    if not lifted[-1]:
        return 0.0
    dropped = np.flatnonzero(~lifted)
    start = int(dropped[-1]) + 1 if len(dropped) else 0
    times = log.time_s[close_i:]
    return float(times[-1] - times[start])
