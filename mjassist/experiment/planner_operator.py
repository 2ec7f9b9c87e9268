"""A person at the keypad who plans their own path to the grasp (``PathPlanningOperator``).

Written apart from the assistance planner: it knows its target grasp (``reset``), not the planner's
pre-grasp (it never aims back along the approach axis) nor the assistant's close tolerances. Path:
rise (only if below the clearance height and off to the side) and move to a clearance point straight
above the grasp, then descend onto it along that vertical line, with the 8 keys at
``KEYPAD_SPEED_M_S``. It decides every ``dwell_s``, holding its keys in between or tapping one for
the time it judges the distance needs. It sees the hand ``delay_s`` late, with noise (``noise_m`` per
axis each control step); it adds only an ``efference`` share of its own presses' motion to what it
sees, so it reacts late and overshoots; a hand it sees at rest it locates by averaging its percepts
(over at most ``AVERAGE_S``; within ``NEAR_M`` of the grasp it looks ``LOOK_S`` before acting).

Blocked (clutter): its presses over the last ``stall_s`` (as far as it sees) should have moved the
hand half a ``stall_s`` at full speed, but it moved less than ``STALL_FRACTION`` of that along them;
or ``NO_GAIN_TRIES`` corrections in a row in its descent, ``NO_GAIN_M`` or more from the grasp,
gained nothing. It backs off ``backoff_m`` straight up, shifts its descent line sideways
(``shift_m`` times 1, 1, 2, 2, ..., right then left; the descent aims at the grasp, so the line
merges into it at the end) and retries; after ``max_retries`` it gives up and, after ``wait_s``,
presses close where it is. At the grasp (perceived
error within ``stop_m``, the hand seen still) it waits for the system to close; if the fingers have
not closed after ``wait_s`` it looks again: off target it corrects, on target it presses close
(``KeyInput(close=True)``, one step) and waits again. With ``manual=True`` it also turns the hand
while it moves (the turn key held or tapped like a direction key), descends only once aligned
within ``turn_tol_rad`` and closes itself at once at the grasp.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.checks import flag as _flag
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.operators import (
    KEYPAD_SPEED_M_S,
    KEYPAD_TURN_RAD_S,
    STOP,
    TAP_MIN_S,
    KeyInput,
    Observation,
    Operator,
    as_generator,
    best_key,
    check_ranges,
    checked_observation,
    checked_target,
    require_generator,
)
from mjassist.geometry.se2 import wrap_angle_scalar
from mjassist.geometry.space import SE2

REACH_M = 0.01  # a waypoint on the way (not the grasp) counts as reached within this
AVERAGE_S = 0.6  # a hand seen at rest is located by averaging the percepts of at most this long
NEAR_M = 0.02  # this near the grasp it moves and checks: it looks at the still hand before acting ...
LOOK_S = 0.3  # ... for this long
NO_GAIN_TRIES = 3  # descending, this many corrections in a row that gain < 1 mm also mean blocked ...
NO_GAIN_M = 0.006  # ... when this far or farther from the grasp (nearer, a tap's 4 mm limits gains)
STALL_FRACTION = 0.25  # blocked: the hand moved less than this share of what the presses should move
CLOSED_DROP_M = 0.003  # the system is closing: the aperture fell this much since it stopped

# (field, lo, hi, lo_open, unit): what PlannerParams accepts, far wider than ``draw`` gives.
PLANNER_RANGES = (
    ("delay_s", 0.0, 10.0, False, "s"),
    ("noise_m", 0.0, 1.0, False, "m"),
    ("angle_noise_rad", 0.0, math.pi, False, "rad"),
    ("efference", 0.0, 1.0, False, ""),
    ("dwell_s", 0.0, 10.0, True, "s"),
    ("clearance_m", 0.0, 1.0, True, "m"),
    ("stop_m", 0.0, 1.0, True, "m"),
    ("wait_s", 0.0, 60.0, False, "s"),
    ("stall_s", 0.0, 10.0, True, "s"),
    ("backoff_m", 0.0, 1.0, True, "m"),
    ("shift_m", 0.0, 1.0, True, "m"),
    ("turn_tol_rad", 0.0, math.pi, True, "rad"),
)
MAX_RETRIES = 100


@dataclass(frozen=True)
class PlannerParams:
    """One path-planning person (drawn by ``PlannerParams.draw``; every draw uniform):

    - ``delay_s`` ~ U(0.2, 0.3) s: it sees the hand this late;
    - ``noise_m`` ~ U(1.5, 3) mm: std of each percept of the hand's x and z, every control step;
    - ``angle_noise_rad`` ~ U(0.5, 1.5) degrees: the same for theta;
    - ``efference`` ~ U(0.5, 0.9): the share of its own presses' motion (since what it sees) that it
      accounts for (1 would cancel its delay while it moves);
    - ``dwell_s`` ~ U(0.2, 0.4) s: time between decisions (a few a second);
    - ``clearance_m`` ~ U(4, 10) cm: the clearance point's height above the grasp;
    - ``stop_m`` ~ U(2, 5) mm: it judges itself at the grasp within this;
    - ``wait_s`` ~ U(0.4, 1.2) s: how long it waits for the system to close before pressing close;
    - ``stall_s`` ~ U(0.4, 0.8) s: pressing this long without seeing motion means blocked;
    - ``backoff_m`` ~ U(1, 3) cm: how far it backs off upward when blocked;
    - ``shift_m`` ~ U(8, 20) mm: the sideways shift of its descent line per retry;
    - ``turn_tol_rad`` ~ U(2, 4) degrees: manual mode, it turns until this aligned;
    - ``max_retries`` ~ uniform integer in {1, 2, 3}: retries before it gives up moving.
    """

    NOISE_FIELDS: ClassVar[tuple[str, ...]] = ("noise_m", "angle_noise_rad")  # for ``operators.scaled``
    DELAY_FIELDS: ClassVar[tuple[str, ...]] = ("delay_s",)

    delay_s: float
    noise_m: float
    angle_noise_rad: float
    efference: float
    dwell_s: float
    clearance_m: float
    stop_m: float
    wait_s: float
    stall_s: float
    backoff_m: float
    shift_m: float
    turn_tol_rad: float
    max_retries: int

    def __post_init__(self) -> None:
        check_ranges(self, PLANNER_RANGES)
        r = self.max_retries
        if isinstance(r, bool | np.bool_) or not isinstance(r, int | np.integer):
            raise InvalidTypeError(f"max_retries must be an int; got {_brief(r)} of type {type(r).__name__}")
        if not 0 <= r <= MAX_RETRIES:
            raise InvalidArgumentError(f"max_retries must be in [0, {MAX_RETRIES}]; got {r}")
        object.__setattr__(self, "max_retries", int(r))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> PlannerParams:
        rng = require_generator(rng)
        u = rng.uniform
        return cls(
            delay_s=float(u(0.2, 0.3)),
            noise_m=float(u(0.0015, 0.003)),
            angle_noise_rad=float(np.deg2rad(u(0.5, 1.5))),
            efference=float(u(0.5, 0.9)),
            dwell_s=float(u(0.2, 0.4)),
            clearance_m=float(u(0.04, 0.10)),
            stop_m=float(u(0.002, 0.005)),
            wait_s=float(u(0.4, 1.2)),
            stall_s=float(u(0.4, 0.8)),
            backoff_m=float(u(0.01, 0.03)),
            shift_m=float(u(0.008, 0.02)),
            turn_tol_rad=float(np.deg2rad(u(2.0, 4.0))),
            max_retries=int(rng.integers(1, 4)),
        )


class Phase(Enum):
    """Where a ``PathPlanningOperator`` is on its path."""

    CLEAR = "clear"  # to the clearance point above the grasp (turning, in manual mode)
    DESCEND = "descend"  # down onto the grasp
    BACKOFF = "backoff"  # blocked: straight up
    SHIFT = "shift"  # sideways onto its shifted descent line
    WAIT = "wait"  # at the grasp, waiting for the system to close (or pressing close)
    GIVE_UP = "give_up"  # blocked too often: still, then close where it is
    DONE = "done"  # closed (or gave up and closed): still


MOVING = (Phase.CLEAR, Phase.DESCEND, Phase.BACKOFF, Phase.SHIFT)
_Step = tuple[float, float, FloatArray, FloatArray]  # act time, seen time, percept (3,), rate held (3,)


class PathPlanningOperator(Operator):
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
        self.reset(np.zeros(3))

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def retries(self) -> int:
        return self._retries

    def reset(self, target: ArrayLike) -> None:
        self._target = checked_target("target", target)
        self._phase = Phase.CLEAR
        self._seen: deque[tuple[float, FloatArray]] = deque()  # (time, observed pose), the last delay
        self._steps: deque[_Step] = deque()
        self._held = KeyInput()
        self._release = [math.inf, math.inf]  # when the direction key and the turn key end a tap
        self._next_decision = -math.inf
        self._last_t = -math.inf
        self._retries, self._offset_m, self._check_from = 0, 0.0, -math.inf
        self._best_m, self._no_gain = math.inf, 0  # descending: its best perceived error, tries since
        self._goal = np.zeros(2)
        self._since, self._aperture0 = 0.0, math.inf

    def act(self, obs: Observation) -> KeyInput:
        obs = checked_observation(obs)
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
        noise = self.rng.standard_normal(3) * np.array([p.noise_m, p.noise_m, p.angle_noise_rad])
        percept = seen + noise
        h = self._held
        key = STOP if t >= self._release[0] - half else h.key
        turn = 0 if t >= self._release[1] - half else h.turn
        if key == STOP:
            self._release[0] = math.inf
        if turn == 0:
            self._release[1] = math.inf
        h = KeyInput(key, turn)  # close is a one-step press
        if t >= self._next_decision:
            h = self._decide(t, seen_t, percept, obs.aperture_m)
            self._next_decision = t + p.dwell_s
        rate = np.append(h.velocity, h.turn * KEYPAD_TURN_RAD_S)
        self._steps.append((t, seen_t, percept, rate))
        keep = t - (p.delay_s + p.stall_s + AVERAGE_S + 0.2)
        while len(self._steps) > 1 and self._steps[0][0] < keep:
            self._steps.popleft()
        self._held = h
        return h

    def _estimate(self, t: float, seen_t: float, percept: FloatArray) -> tuple[FloatArray, float]:
        """Where it believes the hand is (3,), and for how long it has seen it at rest (s, < 0 if
        it sees it moving): then its percepts averaged, else the latest percept plus ``efference``
        of its presses' motion since."""
        steps, moved, end = self._steps, np.zeros(3), -math.inf
        for i, (ti, _, _, rate) in enumerate(steps):
            tn = steps[i + 1][0] if i + 1 < len(steps) else t
            if rate.any():
                end = tn
            if ti >= seen_t:
                moved += rate * (tn - ti)
        if seen_t >= end:
            still = [pi for ti, si, pi, _ in steps if si >= end and ti >= t - AVERAGE_S]
            rel = np.array([*still, percept]) - percept
            rel[:, 2] = [wrap_angle_scalar(float(a)) for a in rel[:, 2]]
            return percept + rel.mean(0), seen_t - end
        return percept + self.params.efference * moved, -1.0

    def _blocked(self, t: float, seen_t: float, percept: FloatArray) -> bool:
        """Whether its presses over the last ``stall_s`` (up to what it can see) should have moved
        the hand at least half a ``stall_s`` at full speed, and it saw the hand move less than
        ``STALL_FRACTION`` of that along them."""
        start = seen_t - self.params.stall_s
        if start < self._check_from:
            return False
        steps, then, pressed = self._steps, None, np.zeros(2)
        for i, (ti, si, pi, rate) in enumerate(steps):
            if si <= start:
                then = pi
            if start <= ti < seen_t:
                tn = steps[i + 1][0] if i + 1 < len(steps) else t
                pressed += rate[:2] * (min(tn, seen_t) - ti)
        length = float(np.hypot(*pressed))
        if then is None or length < 0.5 * KEYPAD_SPEED_M_S * self.params.stall_s:
            return False
        return float(np.dot(percept[:2] - then[:2], pressed)) / length < STALL_FRACTION * length

    def _decide(self, t: float, seen_t: float, percept: FloatArray, aperture: float) -> KeyInput:
        p = self.params
        est, rest_s = self._estimate(t, seen_t, percept)
        xz, grasp = est[:2], SE2.translation(self._target)
        turn_err = wrap_angle_scalar(float(SE2.angle(self._target)) - float(est[2])) if self.manual else 0.0
        # once aligned and descending, it turns again only beyond twice its tolerance
        aligned = abs(turn_err) <= p.turn_tol_rad * (
            2.0 if self._phase in (Phase.DESCEND, Phase.WAIT) else 1.0
        )
        turn_err = 0.0 if aligned else turn_err
        if self._phase in MOVING and (self._blocked(t, seen_t, percept) or self._no_gain >= NO_GAIN_TRIES):
            self._retries += 1
            self._check_from, self._best_m, self._no_gain = t, math.inf, 0
            if self._retries > p.max_retries:
                self._phase, self._since = Phase.GIVE_UP, t
                return KeyInput()
            self._phase, self._goal = Phase.BACKOFF, xz + np.array([0.0, p.backoff_m])
        if self._phase is Phase.CLEAR:
            goal = grasp + np.array([0.0, p.clearance_m])
            if np.hypot(*(goal - xz)) >= REACH_M:
                rise = xz[1] < goal[1] - REACH_M and abs(xz[0] - goal[0]) > REACH_M
                return self._press(t, (np.array([xz[0], goal[1]]) if rise else goal) - xz, turn_err)
            if not aligned:
                return self._press(t, np.zeros(2), turn_err)
            self._phase = Phase.DESCEND
        if self._phase is Phase.BACKOFF:
            if xz[1] < self._goal[1] - 0.5 * REACH_M:
                return self._press(t, np.array([0.0, self._goal[1] - xz[1]]), turn_err)
            k = self._retries
            self._offset_m = p.shift_m * math.ceil(k / 2) * (1.0 if k % 2 else -1.0)
            self._phase, self._goal = Phase.SHIFT, np.array([grasp[0] + self._offset_m, xz[1]])
        if self._phase is Phase.SHIFT:  # sideways until it sees the hand still within half a shift
            at = abs(self._goal[0] - xz[0]) < 0.5 * p.shift_m
            if at and rest_s < 0.0:
                return self._press(t, np.zeros(2), turn_err)
            if not (at and aligned):
                return self._press(t, np.zeros(2) if at else self._goal - xz, turn_err)
            self._phase = Phase.DESCEND
        if self._phase is Phase.DESCEND:
            delta = grasp - xz
            dist = float(np.hypot(*delta))
            if dist < NEAR_M and rest_s < LOOK_S:  # near: it looks at the still hand first
                return self._press(t, np.zeros(2), turn_err)
            if dist >= p.stop_m:
                stuck = dist >= NO_GAIN_M and dist > self._best_m - 0.001  # is it getting anywhere?
                self._best_m, self._no_gain = min(self._best_m, dist), self._no_gain + 1 if stuck else 0
                return self._press(t, delta, turn_err)
            if not aligned:
                return self._press(t, np.zeros(2), turn_err)
            self._phase, self._since, self._aperture0 = Phase.WAIT, t, aperture
            return KeyInput(close=self.manual)  # manual mode: it closes itself at once
        if self._phase is Phase.WAIT:
            if aperture < self._aperture0 - CLOSED_DROP_M:
                self._phase = Phase.DONE
            elif t - self._since >= p.wait_s:  # nothing happened: look again
                if np.hypot(*(grasp - xz)) >= p.stop_m or not aligned:
                    self._phase = Phase.DESCEND
                    return self._press(t, grasp - xz, turn_err)
                self._since = t
                return KeyInput(close=True)
        elif self._phase is Phase.GIVE_UP and t - self._since >= p.wait_s:
            self._phase = Phase.DONE
            return KeyInput(close=True)
        return KeyInput()

    def _press(self, t: float, delta: FloatArray, turn_err: float) -> KeyInput:
        """The key toward ``delta`` (2,) (held, or tapped for the time it judges it needs) and, for a
        nonzero ``turn_err`` (manual mode, misaligned), the turn key likewise."""
        key, turn = STOP, 0
        dist = float(np.hypot(*delta))
        if dist > 0.0:
            key = best_key(delta)
            self._release[0] = t + self._hold(dist / KEYPAD_SPEED_M_S)
        if turn_err != 0.0:
            turn = 1 if turn_err > 0.0 else -1
            self._release[1] = t + self._hold(abs(turn_err) / KEYPAD_TURN_RAD_S)
        return KeyInput(key, turn)

    def _hold(self, needed_s: float) -> float:
        """How long to hold a key: a tap when less than a dwell is needed, else until the next decision."""
        return max(TAP_MIN_S, needed_s) if needed_s < self.params.dwell_s else math.inf
