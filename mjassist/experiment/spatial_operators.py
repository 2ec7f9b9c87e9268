"""Spatial operators: a person at the 3D keypad (``spatial_keys``), as the planar ``operators``.

The target given to ``reset`` is the intended grasp's TCP pose (7,); its approach axis (the way the
fingers point) is ``spatial_grasps.approach_axis``. A person aims first at the pre-grasp point
``APPROACH_OFFSET_M`` back along that axis, then at the grasp. The gripper's two pads are
identical, so a target rotation and its half-turn about the approach axis are the same grasp: a
person turning the hand (manual mode) turns toward the nearer of the two (``turn_error``), pressing
the turn keys of the error's largest world components (``turn_keys``).

- ``SpatialScriptedOperator``: perfect aim, no delay (optionally continuous: ``velocity`` toward
  the aim instead of the quantised keys); stops within ``stop_m`` and presses close.
- ``SpatialParticipant``: the planar ``SimulatedParticipant`` in 3D with the same
  ``ParticipantParams`` (reaction delay with an efference copy of its own presses, perception noise
  growing with distance, key changes every dwell or a tap, slips onto a neighbouring press (a
  ring neighbour, or the vertical key dropped or added: 31 to 45 degrees off), stops when it
  judges itself on target; manual mode: turns and closes; assisted: never turns nor closes).
- ``SpatialNoisyPilot``, ``SpatialLaggyPilot``: Reddy et al.'s pilots wrapping another operator;
  ``SpatialGoalSwitchingOperator``: the wrapped operator changes its target midway.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.checks import flag as _flag
from mjassist.checks import real as _real
from mjassist.errors import InvalidTypeError
from mjassist.experiment.operators import (
    APPROACH_OFFSET_M,
    KEYPAD_SPEED_M_S,
    KEYPAD_TURN_RAD_S,
    RING,
    STOP,
    TAP_MIN_S,
    ParticipantParams,
    as_generator,
)
from mjassist.experiment.spatial_keys import (
    SpatialKeyInput,
    SpatialObservation,
    SpatialOperator,
    best_spatial_key,
    checked_spatial_observation,
    checked_spatial_pose,
)
from mjassist.geometry import se3
from mjassist.grasping.spatial_grasps import approach_axis

PREGRASP_REACH_M = 0.006  # the pre-grasp point counts as passed within this (the planar 6 mm)
SECTOR = math.tan(math.pi / 8)  # the keypad's half-sector rule, as in ``best_spatial_key``
SCRIPTED_TURN_TOL_RAD = math.radians(3.0)  # above one step's turn (0.04 rad): bang-bang turns settle
_FLIP = np.array([0.0, 0.0, 0.0, 1.0])  # a half-turn about the TCP's z (the approach axis)
IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
# Every press but nothing: the 8 digits with or without + or -, and + or - alone (26).
_PRESSES = (*((d, v) for d in RING for v in (0, 1, -1)), (STOP, 1), (STOP, -1))
_PRESS_VELOCITIES = np.array([SpatialKeyInput(d, v).velocity for d, v in _PRESSES])  # (26, 3) m/s


def spatial_aim_point(target: FloatArray, reached_above: bool) -> FloatArray:
    """(3,) where a person aims: the pre-grasp point back along the approach, then the grasp."""
    grasp = np.array(target[:3], dtype=np.float64)
    return grasp if reached_above else grasp - APPROACH_OFFSET_M * approach_axis(target)


def turn_error(target: FloatArray, pose: FloatArray) -> FloatArray:
    """(3,) the world rotation vector (rad) turning ``pose``'s (7,) rotation onto the nearer of
    ``target``'s (7,) and its half-turn about the approach axis (the same grasp, pads swapped).
    Turning at world rate w changes it by about -w dt (exactly so along its own direction)."""
    inv = se3.quat_conjugate(pose[3:])
    goals = np.stack([target[3:], se3.quat_multiply(target[3:], _FLIP)])
    errs = se3.quat_log(se3.quat_multiply(goals, inv))
    return np.asarray(errs[int(np.argmin(np.linalg.norm(errs, axis=1)))])


def turn_keys(err: FloatArray, tol_rad: float) -> tuple[int, int, int]:
    """The (roll, pitch, yaw) turn keys for a rotation error ``err`` (3,) rad: none within
    ``tol_rad``, else the sign of each component at least ``SECTOR`` times the largest."""
    if float(np.linalg.norm(err)) <= tol_rad:
        return (0, 0, 0)
    big = float(np.abs(err).max())
    s = [int(np.sign(e)) if abs(e) >= SECTOR * big else 0 for e in err]
    return (s[0], s[1], s[2])


def rotated(pose: FloatArray, rotvec: FloatArray) -> FloatArray:
    """(7,) ``pose`` turned by the world rotation vector ``rotvec`` (3,) about its own position."""
    out = np.array(pose, dtype=np.float64)
    out[3:] = se3.quat_normalize(se3.quat_multiply(se3.quat_exp(rotvec), pose[3:]))
    return out


def nearest_press(delta: FloatArray, step_s: float) -> tuple[int, int] | None:
    """The press (digit, vertical) that brings the hand nearest ``delta`` (3,) m away after one
    step of ``step_s``; None if no press brings it nearer (it is as near as the keys allow)."""
    after = np.linalg.norm(delta - _PRESS_VELOCITIES * step_s, axis=1)
    i = int(np.argmin(after))
    return _PRESSES[i] if after[i] < float(np.linalg.norm(delta)) else None


def slips(keys: SpatialKeyInput) -> list[tuple[int, int]]:
    """(digit, vertical) presses a slip can land on: a neighbouring digit on the ring (45 degrees
    off, 31 with a vertical key held), or the vertical key dropped or added (45 degrees off; a
    lone vertical gains any digit). Empty for no press."""
    key, v = keys.key, keys.vertical
    if key == STOP:
        return [(d, v) for d in RING] if v else []
    i = RING.index(key)
    ring = [(RING[i - 1], v), (RING[(i + 1) % len(RING)], v)]
    return [*ring, (key, 0)] if v else [*ring, (key, 1), (key, -1)]


@dataclass
class SpatialScriptedOperator(SpatialOperator):
    """Perfect aim, no delay: to the pre-grasp point, then onto the grasp; stops within
    ``stop_m`` and presses close. With ``continuous`` it moves straight at its aim (``velocity``
    overrides the keys; slower only to land on it in one step); else it presses the keys that
    bring the hand nearest its aim after one control step (the last observation interval), and
    counts an aim as reached also when no press brings it nearer. With ``manual`` it also turns
    (until within ``turn_tol_rad``) and presses close only once aligned."""

    continuous: bool = False
    # 4 mm steps along 26 directions cannot always land within the planar 2 mm of a point, but
    # always within 2.3 mm (nearer than that, no press helps): so 3 mm, to end within stop_m
    stop_m: float = 0.003
    manual: bool = False
    turn_tol_rad: float = SCRIPTED_TURN_TOL_RAD
    name: str = "scripted"
    velocity: FloatArray | None = field(default=None, init=False)
    _above: bool = field(default=False, init=False)
    _target: FloatArray = field(default_factory=IDENTITY_POSE.copy, init=False)
    _last_t: float = field(default=math.nan, init=False)

    def __post_init__(self) -> None:
        self.continuous = _flag("continuous", self.continuous)
        self.manual = _flag("manual", self.manual)
        self.stop_m = _real("stop_m", self.stop_m, 0.0, 1.0, lo_open=True, unit="m")
        self.turn_tol_rad = _real("turn_tol_rad", self.turn_tol_rad, 0.0, math.pi, lo_open=True, unit="rad")
        if not isinstance(self.name, str):
            raise InvalidTypeError(f"name must be a str; got {_brief(self.name)}")

    def reset(self, target: ArrayLike) -> None:
        self._target, self._above = checked_spatial_pose("target", target), False
        self._last_t = math.nan

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        obs = checked_spatial_observation(obs)
        step = obs.time_s - self._last_t
        step = step if step > 0.0 else TAP_MIN_S  # the first step (nan): one control step
        self._last_t = obs.time_s
        tcp = obs.tcp_pose[:3]
        turn = (
            turn_keys(turn_error(self._target, obs.tcp_pose), self.turn_tol_rad) if self.manual else (0, 0, 0)
        )
        delta, dist, press, reached = self._aim(tcp, step)
        if not self._above and reached:
            self._above = True
            delta, dist, press, reached = self._aim(tcp, step)
        if self._above and reached:
            self.velocity = np.zeros(3) if self.continuous else None
            return SpatialKeyInput(turn=turn, close=not any(turn))
        if self.continuous:
            keys = best_spatial_key(delta)
            # at most what lands on the aim in one step: a continuous input need not overshoot
            self.velocity = delta * (min(KEYPAD_SPEED_M_S, dist / step) / dist)
            return SpatialKeyInput(keys.key, keys.vertical, turn)
        assert press is not None  # not reached: some press brings it nearer
        return SpatialKeyInput(press[0], press[1], turn)

    def _aim(self, tcp: FloatArray, step_s: float) -> tuple[FloatArray, float, tuple[int, int] | None, bool]:
        """(delta (3,) m to the aim, its length, the press toward it (None if continuous or if no
        press helps), whether the aim counts as reached)."""
        delta = spatial_aim_point(self._target, self._above) - tcp
        dist = float(np.linalg.norm(delta))
        press = None if self.continuous else nearest_press(delta, step_s)
        near = dist < (self.stop_m if self._above else PREGRASP_REACH_M)
        return delta, dist, press, near or (press is None and not self.continuous)


class SpatialParticipant(SpatialOperator):
    """A person at the 3D keypad; ``params`` from ``ParticipantParams.draw`` (the planar model's,
    with the same meaning) and its own ``rng`` (seed or Generator) for perception noise and
    slips. As the planar one, it presses close only in manual mode (the assisted modes close)."""

    def __init__(
        self, params: ParticipantParams, rng: np.random.Generator | int, *, manual: bool = False
    ) -> None:
        if not isinstance(params, ParticipantParams):
            raise InvalidTypeError(f"params must be ParticipantParams; got {type(params).__name__}")
        self.params = params
        self.rng = as_generator(rng)
        self.manual = _flag("manual", manual)
        self.name = "participant"
        self.reset(IDENTITY_POSE)

    def reset(self, target: ArrayLike) -> None:
        self._target = checked_spatial_pose("target", target)
        # what it saw, and then did: (6,) its keys' linear (m/s) and angular (rad/s) velocity
        self._seen: deque[tuple[SpatialObservation, FloatArray]] = deque()
        self._held = SpatialKeyInput()
        self._next_decision = 0.0
        self._release = [math.inf] * 4  # when the direction keys and each turn key end a tap
        self._above = False

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        obs = checked_spatial_observation(obs)
        p, now = self.params, obs.time_s
        while len(self._seen) > 1 and self._seen[1][0].time_s <= now - p.reaction_s:
            self._seen.popleft()
        h = self._held
        key, vertical, turn = h.key, h.vertical, list(h.turn)
        if now >= self._release[0]:  # the end of a short tap
            key, vertical, self._release[0] = STOP, 0, math.inf
        for i in range(3):
            if now >= self._release[1 + i]:
                turn[i], self._release[1 + i] = 0, math.inf
        self._held = SpatialKeyInput(key, vertical, (turn[0], turn[1], turn[2]), h.close, h.open)
        if now >= self._next_decision and self._seen:
            late, _ = self._seen[0]  # what it saw a reaction time ago ...
            dt = now - self._seen[-1][0].time_s if len(self._seen) > 1 else 0.0
            # ... plus where its own presses since then have taken the hand (an efference copy,
            # counted as the planar participant counts it)
            est = np.array(late.tcp_pose)
            for _, motion in list(self._seen)[1:]:
                est[:3] += motion[:3] * dt
                if motion[3:].any():
                    est = rotated(est, motion[3:] * dt)
            self._held = self._decide(est, now)
            self._next_decision = now + p.dwell_s
        self._seen.append((obs, np.concatenate([self._held.velocity, self._held.turn_rad_s])))
        return self._held

    def _decide(self, tcp: FloatArray, now: float) -> SpatialKeyInput:
        p = self.params
        true_delta = spatial_aim_point(self._target, self._above) - tcp[:3]
        dist = float(np.linalg.norm(true_delta))
        delta = true_delta + self.rng.normal(0.0, p.noise_base_m + p.noise_frac * dist, 3)
        seen = float(np.linalg.norm(delta))
        turn: tuple[int, int, int] = (0, 0, 0)
        if self.manual:
            err = turn_error(self._target, tcp)
            turn = turn_keys(err, p.turn_tol_rad)
            for i in range(3):
                needed = abs(float(err[i])) / KEYPAD_TURN_RAD_S
                self._release[1 + i] = now + self._hold(needed) if turn[i] else math.inf
        if not self._above and seen < max(PREGRASP_REACH_M, p.stop_m):
            self._above = True
            return SpatialKeyInput(turn=turn)
        if self._above and seen < p.stop_m:
            return SpatialKeyInput(turn=turn, close=self.manual and not any(turn))
        keys = best_spatial_key(delta)
        key, vertical = keys.key, keys.vertical
        if self.rng.random() < p.slip_p:
            options = slips(keys)
            key, vertical = options[int(self.rng.integers(len(options)))]
        self._release[0] = now + self._hold(seen / KEYPAD_SPEED_M_S)
        return SpatialKeyInput(key, vertical, turn)

    def _hold(self, needed_s: float) -> float:
        """How long to hold a key: a tap when less than a dwell is needed, else the dwell."""
        return max(TAP_MIN_S, needed_s) if needed_s < self.params.dwell_s else math.inf


class SpatialNoisyPilot(SpatialOperator):
    """Reddy et al.'s noisy pilot: the wrapped operator's direction keys replaced by a random
    other press (of the 26) with probability ``p`` (0.15); turn and finger keys kept."""

    def __init__(self, base: SpatialOperator, rng: np.random.Generator | int, p: float = 0.15) -> None:
        _check_spatial_base(base)
        _real("p (a probability)", p, 0.0, 1.0)
        self.base, self.p = base, p
        self.rng = as_generator(rng)
        self.name = f"noisy({base.name})"

    def reset(self, target: FloatArray) -> None:
        self.base.reset(target)

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        k = self.base.act(obs)
        if self.rng.random() < self.p:
            others = [press for press in _PRESSES if press != (k.key, k.vertical)]
            key, vertical = others[int(self.rng.integers(len(others)))]
            return SpatialKeyInput(key, vertical, k.turn, k.close, k.open)
        return k


class SpatialLaggyPilot(SpatialOperator):
    """Reddy et al.'s laggy pilot: repeats its previous keys with probability ``p`` (0.8)."""

    def __init__(self, base: SpatialOperator, rng: np.random.Generator | int, p: float = 0.8) -> None:
        _check_spatial_base(base)
        _real("p (a probability)", p, 0.0, 1.0)
        self.base, self.p = base, p
        self.rng = as_generator(rng)
        self.name = f"laggy({base.name})"
        self._last = SpatialKeyInput()

    def reset(self, target: FloatArray) -> None:
        self.base.reset(target)
        self._last = SpatialKeyInput()

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        fresh = self.base.act(obs)
        if self.rng.random() >= self.p:
            self._last = fresh
        return self._last


class SpatialGoalSwitchingOperator(SpatialOperator):
    """The wrapped operator heads for the trial's target until ``switch_at_s``, then for
    ``second`` (a grasp pose (7,)): a person who changes their mind midway (``retarget``, so that
    a person's session, such as an EMG user's fatigue, goes on)."""

    def __init__(self, base: SpatialOperator, second: ArrayLike, switch_at_s: float) -> None:
        _check_spatial_base(base)
        switch_at_s = _real("switch_at_s", switch_at_s, 0.0, math.inf, unit="s")
        self.base, self.switch_at_s = base, switch_at_s
        self.second = checked_spatial_pose("second", second)
        self.name = f"switching({base.name})"
        self.switched = False

    @property
    def velocity(self) -> FloatArray | None:  # type: ignore[override]  # the wrapped one's, if continuous
        return self.base.velocity

    def reset(self, target: FloatArray) -> None:
        self.base.reset(target)
        self.switched = False

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        if not self.switched and obs.time_s >= self.switch_at_s:
            self.base.retarget(self.second)
            self.switched = True
        return self.base.act(obs)


def _check_spatial_base(base: object) -> None:
    if not isinstance(base, SpatialOperator):
        raise InvalidTypeError(f"base must be a SpatialOperator; got {type(base).__name__}")
