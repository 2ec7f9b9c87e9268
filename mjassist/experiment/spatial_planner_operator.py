"""A person at the 3D keypad who plans their own path to the grasp (``SpatialPathPlanningOperator``).

The planar ``PathPlanningOperator`` in space, with the same ``PlannerParams`` and the same meaning
(read its module docstring first); what differs:

- The descent line runs along the grasp's approach axis: the clearance point is ``clearance_m``
  back along it from the grasp (straight above a vertical approach, as in the plane). The planar
  person comes down vertically even onto a tilted grasp; in space approaches tilt up to 60 degrees
  and a vertical descent would sweep the lower pad across the object, which a person who knows
  what they want to hold avoids by lining the fingers up behind it. It still never aims at the
  assistance's pre-grasp (5 cm back): it picks its own clearance, rises first if below it and off
  to the side, and aims straight at the grasp from wherever it is once descending.
- Blocked, it backs off ``backoff_m`` straight up (as in the plane: away from clutter whatever the
  tilt) and shifts its descent line sideways in the horizontal plane, along the horizontal part
  of the closing axis (the plane's x for a vertical approach; ``up x approach`` if the closing axis
  is vertical), by ``shift_m`` times 1, 1, 2, 2, ..., one way then the other.
- Its percepts are noisy in 3 positions (``noise_m`` each) and in rotation (a world rotation
  vector of std ``angle_noise_rad`` per axis); at rest it averages positions and rotation vectors.
- Manual mode: it turns toward the nearer of the target rotation and its half-turn (the pads are
  identical), pressing the world roll/pitch/yaw keys of the error's largest components
  (``spatial_operators.turn_keys``), each held or tapped for the time that axis needs.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.checks import flag as _flag
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.operators import KEYPAD_SPEED_M_S, KEYPAD_TURN_RAD_S, STOP, TAP_MIN_S, as_generator
from mjassist.experiment.planner_operator import (
    AVERAGE_S,
    CLOSED_DROP_M,
    LOOK_S,
    MOVING,
    NEAR_M,
    NO_GAIN_M,
    NO_GAIN_TRIES,
    REACH_M,
    STALL_FRACTION,
    Phase,
    PlannerParams,
)
from mjassist.experiment.spatial_keys import (
    SpatialKeyInput,
    SpatialObservation,
    SpatialOperator,
    best_spatial_key,
    checked_spatial_observation,
    checked_spatial_pose,
)
from mjassist.experiment.spatial_operators import IDENTITY_POSE, rotated, turn_error, turn_keys
from mjassist.geometry import se3
from mjassist.grasping.spatial_grasps import approach_axis

_Step = tuple[float, float, FloatArray, FloatArray]  # act time, seen time, percept (7,), rate held (6,)
UP = np.array([0.0, 0.0, 1.0])


def shift_direction(target: FloatArray) -> FloatArray:
    """(3,) the horizontal unit direction a blocked person shifts its descent line along: the
    closing axis's horizontal part, or ``up x approach`` when the closing axis is near vertical."""
    R = se3.rotation_matrix(target)
    side = np.array([R[0, 0], R[1, 0], 0.0])
    if float(np.linalg.norm(side)) < 0.1:
        side = np.cross(UP, -R[:, 2])
        side[2] = 0.0
    n = float(np.linalg.norm(side))
    return side / n if n > 0.0 else np.array([1.0, 0.0, 0.0])


class SpatialPathPlanningOperator(SpatialOperator):
    """A person who plans their own path (module docstring); ``params`` from ``PlannerParams.draw``,
    its own ``rng`` (seed or Generator) for perception noise; ``manual`` for manual mode."""

    def __init__(
        self, params: PlannerParams, rng: np.random.Generator | int, *, manual: bool = False
    ) -> None:
        if not isinstance(params, PlannerParams):
            raise InvalidTypeError(f"params must be PlannerParams; got {type(params).__name__}")
        self.params = params
        self.rng = as_generator(rng)
        self.manual = _flag("manual", manual)
        self.name = "planner"
        self.reset(IDENTITY_POSE)

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def retries(self) -> int:
        return self._retries

    def reset(self, target: ArrayLike) -> None:
        self._target = checked_spatial_pose("target", target)
        self._approach = approach_axis(self._target)
        self._side = shift_direction(self._target)
        self._phase = Phase.CLEAR
        self._seen: deque[tuple[float, FloatArray]] = deque()  # (time, observed pose), the last delay
        self._steps: deque[_Step] = deque()
        self._held = SpatialKeyInput()
        self._release = [math.inf] * 4  # when the direction keys and each turn key end a tap
        self._next_decision = -math.inf
        self._last_t = -math.inf
        self._retries, self._check_from = 0, -math.inf
        self._best_m, self._no_gain = math.inf, 0  # descending: its best perceived error, tries since
        self._goal = np.zeros(3)
        self._since, self._aperture0 = 0.0, math.inf

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        obs = checked_spatial_observation(obs)
        p, t = self.params, obs.time_s
        if t < self._last_t:
            raise InvalidArgumentError(f"time_s went back from {self._last_t} to {t}; reset first")
        # a tap ends at the control step nearest its planned release
        half = 0.5 * (t - self._last_t) if math.isfinite(self._last_t) else 0.0
        self._last_t = t
        self._seen.append((t, obs.tcp_pose.copy()))
        while len(self._seen) > 1 and self._seen[1][0] <= t - p.delay_s:
            self._seen.popleft()
        seen_t, seen = self._seen[0]
        z = self.rng.standard_normal(6)
        percept = rotated(seen, p.angle_noise_rad * z[3:])
        percept[:3] += p.noise_m * z[:3]
        h = self._held
        key, vertical = (STOP, 0) if t >= self._release[0] - half else (h.key, h.vertical)
        if key == STOP and vertical == 0:
            self._release[0] = math.inf
        turn = [0 if t >= self._release[1 + i] - half else h.turn[i] for i in range(3)]
        for i in range(3):
            if turn[i] == 0:
                self._release[1 + i] = math.inf
        h = SpatialKeyInput(key, vertical, (turn[0], turn[1], turn[2]))  # close is a one-step press
        if t >= self._next_decision:
            h = self._decide(t, seen_t, percept, obs.aperture_m)
            self._next_decision = t + p.dwell_s
        self._steps.append((t, seen_t, percept, np.concatenate([h.velocity, h.turn_rad_s])))
        keep = t - (p.delay_s + p.stall_s + AVERAGE_S + 0.2)
        while len(self._steps) > 1 and self._steps[0][0] < keep:
            self._steps.popleft()
        self._held = h
        return h

    def _estimate(self, t: float, seen_t: float, percept: FloatArray) -> tuple[FloatArray, float]:
        """Where it believes the hand is (7,), and for how long it has seen it at rest (s, < 0 if
        it sees it moving): then its percepts averaged, else the latest percept plus ``efference``
        of its presses' motion since."""
        steps, moved, end = self._steps, np.zeros(6), -math.inf
        for i, (ti, _, _, rate) in enumerate(steps):
            tn = steps[i + 1][0] if i + 1 < len(steps) else t
            if rate.any():
                end = tn
            if ti >= seen_t:
                moved += rate * (tn - ti)
        if seen_t >= end:
            still = np.array([*(pi for ti, si, pi, _ in steps if si >= end and ti >= t - AVERAGE_S), percept])
            est = np.array(percept)
            est[:3] = still[:, :3].mean(0)
            rel = se3.quat_log(se3.quat_multiply(still[:, 3:], se3.quat_conjugate(percept[3:])))
            return rotated(est, rel.mean(0)), seen_t - end
        est = rotated(percept, self.params.efference * moved[3:])
        est[:3] += self.params.efference * moved[:3]
        return est, -1.0

    def _blocked(self, t: float, seen_t: float, percept: FloatArray) -> bool:
        """Whether its presses over the last ``stall_s`` (up to what it can see) should have moved
        the hand at least half a ``stall_s`` at full speed, and it saw the hand move less than
        ``STALL_FRACTION`` of that along them."""
        start = seen_t - self.params.stall_s
        if start < self._check_from:
            return False
        steps, then, pressed = self._steps, None, np.zeros(3)
        for i, (ti, si, pi, rate) in enumerate(steps):
            if si <= start:
                then = pi
            if start <= ti < seen_t:
                tn = steps[i + 1][0] if i + 1 < len(steps) else t
                pressed += rate[:3] * (min(tn, seen_t) - ti)
        length = float(np.linalg.norm(pressed))
        if then is None or length < 0.5 * KEYPAD_SPEED_M_S * self.params.stall_s:
            return False
        return float(np.dot(percept[:3] - then[:3], pressed)) / length < STALL_FRACTION * length

    def _decide(self, t: float, seen_t: float, percept: FloatArray, aperture: float) -> SpatialKeyInput:
        p = self.params
        est, rest_s = self._estimate(t, seen_t, percept)
        pos, grasp = est[:3], self._target[:3]
        turn_err = turn_error(self._target, est) if self.manual else np.zeros(3)
        # once aligned and descending, it turns again only beyond twice its tolerance
        tol = p.turn_tol_rad * (2.0 if self._phase in (Phase.DESCEND, Phase.WAIT) else 1.0)
        aligned = float(np.linalg.norm(turn_err)) <= tol
        turn_err = np.zeros(3) if aligned else turn_err
        none = np.zeros(3)
        if self._phase in MOVING and (self._blocked(t, seen_t, percept) or self._no_gain >= NO_GAIN_TRIES):
            self._retries += 1
            self._check_from, self._best_m, self._no_gain = t, math.inf, 0
            if self._retries > p.max_retries:
                self._phase, self._since = Phase.GIVE_UP, t
                return SpatialKeyInput()
            self._phase, self._goal = Phase.BACKOFF, pos + p.backoff_m * UP
        if self._phase is Phase.CLEAR:
            goal = grasp - p.clearance_m * self._approach
            if np.linalg.norm(goal - pos) >= REACH_M:
                rise = pos[2] < goal[2] - REACH_M and math.hypot(*(pos[:2] - goal[:2])) > REACH_M
                return self._press(t, (np.array([pos[0], pos[1], goal[2]]) if rise else goal) - pos, turn_err)
            if not aligned:
                return self._press(t, none, turn_err)
            self._phase = Phase.DESCEND
        if self._phase is Phase.BACKOFF:
            if pos[2] < self._goal[2] - 0.5 * REACH_M:
                return self._press(t, (self._goal[2] - pos[2]) * UP, turn_err)
            k = self._retries
            offset = p.shift_m * math.ceil(k / 2) * (1.0 if k % 2 else -1.0)
            self._phase, self._goal = Phase.SHIFT, self._on_line(grasp + offset * self._side, pos)
        if self._phase is Phase.SHIFT:  # sideways until it sees the hand still within half a shift
            at = float(np.linalg.norm(self._goal - pos)) < 0.5 * p.shift_m
            if at and rest_s < 0.0:
                return self._press(t, none, turn_err)
            if not (at and aligned):
                return self._press(t, none if at else self._goal - pos, turn_err)
            self._phase = Phase.DESCEND
        if self._phase is Phase.DESCEND:
            delta = grasp - pos
            dist = float(np.linalg.norm(delta))
            if dist < NEAR_M and rest_s < LOOK_S:  # near: it looks at the still hand first
                return self._press(t, none, turn_err)
            if dist >= p.stop_m:
                stuck = dist >= NO_GAIN_M and dist > self._best_m - 0.001  # is it getting anywhere?
                self._best_m, self._no_gain = min(self._best_m, dist), self._no_gain + 1 if stuck else 0
                return self._press(t, delta, turn_err)
            if not aligned:
                return self._press(t, none, turn_err)
            self._phase, self._since, self._aperture0 = Phase.WAIT, t, aperture
            return SpatialKeyInput(close=self.manual)  # manual mode: it closes itself at once
        if self._phase is Phase.WAIT:
            if aperture < self._aperture0 - CLOSED_DROP_M:
                self._phase = Phase.DONE
            elif t - self._since >= p.wait_s:  # nothing happened: look again
                if np.linalg.norm(grasp - pos) >= p.stop_m or not aligned:
                    self._phase = Phase.DESCEND
                    return self._press(t, grasp - pos, turn_err)
                self._since = t
                return SpatialKeyInput(close=True)
        elif self._phase is Phase.GIVE_UP and t - self._since >= p.wait_s:
            self._phase = Phase.DONE
            return SpatialKeyInput(close=True)
        return SpatialKeyInput()

    def _on_line(self, end: FloatArray, pos: FloatArray) -> FloatArray:
        """(3,) where it moves to shift onto the descent line ending at ``end`` (3,): the line's point
        at the height of ``pos`` (3,), a horizontal move as in the plane (the nearest point of the
        line, at that height, for an approach that does not come down)."""
        a = self._approach
        if a[2] < -0.1:
            return end - max(0.0, float(pos[2] - end[2]) / -float(a[2])) * a
        goal = end - max(0.0, float(np.dot(end - pos, a))) * a
        goal[2] = pos[2]
        return goal

    def _press(self, t: float, delta: FloatArray, turn_err: FloatArray) -> SpatialKeyInput:
        """The keys toward ``delta`` (3,) (held, or tapped for the time it judges they need) and,
        for a nonzero ``turn_err`` (3,) (manual mode, misaligned), the turn keys likewise."""
        keys = SpatialKeyInput()
        dist = float(np.linalg.norm(delta))
        if dist > 0.0:
            keys = best_spatial_key(delta)
            self._release[0] = t + self._hold(dist / KEYPAD_SPEED_M_S)
        turn = turn_keys(turn_err, 0.0) if turn_err.any() else (0, 0, 0)
        for i in range(3):
            if turn[i]:
                self._release[1 + i] = t + self._hold(abs(float(turn_err[i])) / KEYPAD_TURN_RAD_S)
        return SpatialKeyInput(keys.key, keys.vertical, turn)

    def _hold(self, needed_s: float) -> float:
        """How long to hold a key: a tap when less than a dwell is needed, else until the next decision."""
        return max(TAP_MIN_S, needed_s) if needed_s < self.params.dwell_s else math.inf
