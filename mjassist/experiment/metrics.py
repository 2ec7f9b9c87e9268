"""Per-trial numbers, read from a ``TrialLog`` alone (the paper's accuracy and time, and more).

- ``position_error_mm`` / ``orientation_error_deg``: the TCP at the moment the fingers were told
  to close, against the operator's intended grasp (at the end of the reach if they never closed).
- ``execution_time_s``: from the first key press to the close (NaN if never closed).
- ``key_presses``: presses of a direction key (a change to a key other than 5).
- ``intent_switches``: ``switch`` events; ``time_to_correct_intent_s``: from the first key press
  to the first step the intended candidate was selected; ``correct_intent_fraction``: the share
  of steps from the first press to the close with it selected (both NaN in manual mode).
- ``outcome``: one of ``OUTCOMES``: success; failed_grasp (judged, not lifted); timeout (the reach
  ran out of time); abandoned (given up in the viewer before the verdict).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from mjassist.experiment.operators import STOP
from mjassist.experiment.strict import grasp_angle_rad
from mjassist.experiment.trial_log import TrialLog
from mjassist.geometry import se2
from mjassist.geometry.space import SE2, SE3

# ``abandoned``: a person gave the trial up before its verdict (restart, next target, new scene or
# quit in the viewer), which is not the operator running out of time
OUTCOMES = ("success", "failed_grasp", "timeout", "abandoned")


@dataclass(frozen=True)
class TrialMetrics:
    success: bool
    outcome: str
    position_error_mm: float
    orientation_error_deg: float
    execution_time_s: float
    key_presses: int
    intent_switches: int
    time_to_correct_intent_s: float
    correct_intent_fraction: float

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def metrics(log: TrialLog) -> TrialMetrics:
    """The numbers of one trial (see the module docstring)."""
    n = len(log)
    if n == 0:
        nan = math.nan
        return TrialMetrics(False, "timeout", nan, nan, nan, 0, 0, nan, nan)
    closes = log.events_of("close")
    close_i = min(n - 1, round(closes[0].time_s / log.dt_s)) if closes else None
    end = close_i if close_i is not None else _reach_end(log)
    pressed = np.flatnonzero(log.key != STOP)
    first = int(pressed[0]) if len(pressed) else 0
    tcp = log.tcp_pose[end]
    if tcp.shape == (3,):
        position_mm = 1e3 * float(SE2.translation_distance(tcp, log.intended_pose))
        turn_rad = se2.wrap_angle_scalar(float(SE2.angle(tcp) - SE2.angle(log.intended_pose)))
    else:  # the spatial world: as the strict metrics measure it
        position_mm = 1e3 * float(SE3.translation_distance(tcp, log.intended_pose))
        turn_rad = grasp_angle_rad(tcp, log.intended_pose)
    angle_deg = float(np.degrees(abs(turn_rad)))
    keys = log.key[: end + 1]
    presses = int(np.sum((keys != STOP) & (keys != np.r_[STOP, keys[:-1]])))
    if log.mode == "manual" or log.intended < 0:
        to_correct, fraction = math.nan, math.nan
    else:
        window = log.selected[first : end + 1]
        hits = np.flatnonzero(window == log.intended)
        to_correct = float(hits[0] * log.dt_s) if len(hits) else math.nan
        fraction = float(np.mean(window == log.intended)) if len(window) else math.nan
    success = bool(log.events_of("success"))
    if success:
        outcome = "success"
    elif log.abandoned and not log.events_of("grasp"):
        outcome = "abandoned"
    else:
        outcome = "failed_grasp" if closes else "timeout"
    return TrialMetrics(
        success=success,
        outcome=outcome,
        position_error_mm=position_mm,
        orientation_error_deg=angle_deg,
        execution_time_s=(end - first) * log.dt_s if closes else math.nan,
        key_presses=presses,
        intent_switches=len(log.events_of("switch")),
        time_to_correct_intent_s=to_correct,
        correct_intent_fraction=fraction,
    )


def _reach_end(log: TrialLog) -> int:
    """The last step of the reach: before a timeout event, or the last step."""
    timeouts = log.events_of("timeout")
    if timeouts:
        return max(0, min(len(log) - 1, round(timeouts[0].time_s / log.dt_s) - 1))
    return len(log) - 1
