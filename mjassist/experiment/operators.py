"""Operators: every source of user input behind one interface, as a person at the paper's keypad.

The numeric keypad (the paper's input): 8 up, 2 down, 4 left, 6 right, 7/9/1/3 the diagonals,
5 (or nothing) stop; every direction moves the hand at ``KEYPAD_SPEED_M_S``. In manual mode also
``+`` turns the hand counter-clockwise and ``-`` clockwise at ``KEYPAD_TURN_RAD_S``, and ``0``
closes the fingers (``.`` opens them). An operator sees only what a person would (``Observation``:
the time, the gripper, its own target), never the assistant's internals, and answers with the
keys it holds (``KeyInput``).

Operators: ``ScriptedOperator`` (perfect aim, optionally continuous instead of 8 directions),
``SimulatedParticipant`` (a person: noisy perception growing with distance, reaction delay, human
key-change rates, slips onto a neighbouring key, stops when it judges itself on target), and the
simulated pilots of Reddy, Dragan and Levine (2018) wrapping another operator: ``NoisyPilot``
(a random wrong key with probability 0.15), ``LaggyPilot`` (repeats its previous key with
probability 0.8), and ``GoalSwitchingOperator`` (changes target midway).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from typing import ClassVar, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.checks import flag as _flag
from mjassist.checks import real as _real
from mjassist.checks import real_array
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry.space import SE2
from mjassist.grasping.grasps import approach_axis

KEYPAD_SPEED_M_S = 0.1  # 4 mm per 40 ms control step: at or below the 5 mm a step that works best
KEYPAD_TURN_RAD_S = 1.0
STOP = 5
DIRECTIONS = {  # keypad digit -> unit direction in world (x, z)
    8: (0.0, 1.0),
    2: (0.0, -1.0),
    4: (-1.0, 0.0),
    6: (1.0, 0.0),
    7: (-np.sqrt(0.5), np.sqrt(0.5)),
    9: (np.sqrt(0.5), np.sqrt(0.5)),
    1: (-np.sqrt(0.5), -np.sqrt(0.5)),
    3: (np.sqrt(0.5), -np.sqrt(0.5)),
}
RING = (8, 9, 6, 3, 2, 1, 4, 7)  # the keys around 5, clockwise: a slip lands on a ring neighbour
APPROACH_OFFSET_M = 0.05  # a person comes down onto the object from above its grasp
TAP_MIN_S = 0.04  # the shortest key tap (one control step)
KEYS = (*sorted(DIRECTIONS), STOP)  # the keys a KeyInput may hold
MAX_ABS_POSITION_M = 1e3  # targets and observed poses lie within +-1 km in x and z


def _array(name: str, value: object, shape: tuple[int, ...], want: str) -> FloatArray:
    """``value`` as a finite float64 array of ``shape`` with positions within MAX_ABS_POSITION_M."""
    arr = real_array(value, name, shape, want)
    if not np.all(np.isfinite(arr)) or np.abs(SE2.translation(arr)).max() > MAX_ABS_POSITION_M:
        raise InvalidArgumentError(
            f"{name} must be {want}, |x|, |z| <= {MAX_ABS_POSITION_M:g} m; got {_brief(value)}"
        )
    return arr


def checked_target(name: str, value: object) -> FloatArray:
    return _array(name, value, (3,), "3 finite numbers (x, z, theta)")


def as_generator(rng: object) -> np.random.Generator:
    """A Generator as given, or one seeded from ``rng`` (an int >= 0, a sequence of them, a
    SeedSequence or a BitGenerator: what ``numpy.random.default_rng`` takes, but not None)."""
    if isinstance(rng, np.random.Generator):
        return rng
    want = "rng must be a numpy Generator or a seed (an int >= 0, a sequence of them or a SeedSequence)"
    if rng is None or isinstance(rng, bool | np.bool_ | float | str | bytes):
        raise InvalidTypeError(f"{want}; got {_brief(rng)}")
    try:
        return np.random.default_rng(rng)  # type: ignore[arg-type]  # checked by numpy: errors below
    except TypeError as err:
        raise InvalidTypeError(f"{want}; got {_brief(rng)}") from err
    except ValueError as err:
        raise InvalidArgumentError(f"{want}; got {_brief(rng)}") from err


P = TypeVar("P")


def scaled(params: P, *, noise: float = 1.0, delay: float = 1.0) -> P:
    """An operator's ``params`` (a frozen dataclass naming its ``NOISE_FIELDS`` and
    ``DELAY_FIELDS``) with its perception noise times ``noise`` and its delay times ``delay``
    (both >= 0; the result is range-checked like a drawn one). Sweeps move operators this way."""
    for name, v in (("noise", noise), ("delay", delay)):
        _real(name, v, 0.0, 100.0)
    if noise == 1.0 and delay == 1.0:
        return params
    changes = {f: getattr(params, f) * float(noise) for f in params.NOISE_FIELDS}  # type: ignore[attr-defined]
    changes |= {f: getattr(params, f) * float(delay) for f in params.DELAY_FIELDS}  # type: ignore[attr-defined]
    return dataclasses.replace(params, **changes)  # type: ignore[type-var]


def check_ranges(params: object, ranges: tuple[tuple[str, float, float, bool, str], ...]) -> None:
    """Each field of the frozen ``params`` named in ``ranges`` ((field, lo, hi, lo_open, unit))
    checked as a real number in its range and stored as a float."""
    for name, lo, hi, lo_open, unit in ranges:
        value = _real(name, getattr(params, name), lo, hi, lo_open=lo_open, unit=unit)
        object.__setattr__(params, name, value)


def require_generator(rng: object) -> np.random.Generator:
    """``rng`` if it is a numpy Generator (what a ``draw`` of parameters takes); InvalidTypeError else."""
    if not isinstance(rng, np.random.Generator):
        raise InvalidTypeError(f"rng must be a numpy Generator; got {type(rng).__name__}")
    return rng


def checked_observation(obs: object) -> Observation:
    if not isinstance(obs, Observation):
        raise InvalidTypeError(f"act takes an Observation; got {type(obs).__name__}")
    return obs


@dataclass(frozen=True)
class KeyInput:
    """Keys held this step: ``key`` a keypad digit (5 = none), ``turn`` -1/0/+1 (``-``/``+``),
    ``close``/``open`` the fingers (``0``/``.``)."""

    key: int = STOP
    turn: int = 0
    close: bool = False
    open: bool = False

    def __post_init__(self) -> None:
        key, turn = self.key, self.turn
        if isinstance(key, bool | np.bool_) or not isinstance(key, int | np.integer) or key not in KEYS:
            raise InvalidArgumentError(
                f"key must be a keypad digit in {list(KEYS)} (5 = none); got {_brief(key)}"
            )
        if (
            isinstance(turn, bool | np.bool_)
            or not isinstance(turn, int | np.integer)
            or turn not in (-1, 0, 1)
        ):
            raise InvalidArgumentError(f"turn must be -1, 0 or +1; got {_brief(turn)}")
        object.__setattr__(self, "key", int(self.key))
        object.__setattr__(self, "turn", int(self.turn))
        object.__setattr__(self, "close", _flag("close", self.close))
        object.__setattr__(self, "open", _flag("open", self.open))

    @property
    def velocity(self) -> FloatArray:
        """(2,) m/s commanded by the direction key."""
        return KEYPAD_SPEED_M_S * np.asarray(DIRECTIONS.get(self.key, (0.0, 0.0)))


@dataclass(frozen=True)
class Observation:
    """What an operator sees each step: ``time_s``, the gripper's ``tcp_pose`` (3,) and
    ``aperture_m``. Its own target it was told in ``reset``."""

    time_s: float
    tcp_pose: FloatArray
    aperture_m: float

    def __post_init__(self) -> None:
        _real("time_s", self.time_s, -math.inf, math.inf)
        object.__setattr__(self, "tcp_pose", checked_target("tcp_pose", self.tcp_pose))
        _real("aperture_m", self.aperture_m, -math.inf, math.inf)


def best_key(delta: FloatArray) -> int:
    """The direction key best aligned with ``delta`` (2,) finite, 5 for a zero vector."""
    delta = _array("delta", delta, (2,), "2 finite numbers (x, z)")
    n = float(np.hypot(*delta))
    if n == 0.0:
        return STOP
    return max(DIRECTIONS, key=lambda k: DIRECTIONS[k][0] * delta[0] + DIRECTIONS[k][1] * delta[1])


def aim_point(tcp: FloatArray, target: FloatArray, reached_above: bool) -> FloatArray:
    """Where a person aims: above the grasp along its approach axis first, then the grasp."""
    grasp = SE2.translation(target)
    return grasp if reached_above else grasp - APPROACH_OFFSET_M * approach_axis(SE2.angle(target))


class Operator:
    """Interface: ``reset(target)`` before a trial, ``act(observation)`` each control step."""

    name = "operator"

    def reset(self, target: FloatArray) -> None:
        raise NotImplementedError

    def act(self, obs: Observation) -> KeyInput:
        raise NotImplementedError

    def retarget(self, target: FloatArray) -> None:
        """A new target mid-trial (goal switching)."""
        self.reset(target)


@dataclass
class ScriptedOperator(Operator):
    """Perfect aim, no delay: above the grasp, then down onto it; stops within ``stop_m``. With
    ``continuous`` it moves in any direction (``velocity`` overrides the key), else 8 keys."""

    continuous: bool = False
    stop_m: float = 0.002
    name: str = "scripted"
    _above: bool = field(default=False, init=False)
    _target: FloatArray = field(default_factory=lambda: np.zeros(3), init=False)
    velocity: FloatArray | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.continuous = _flag("continuous", self.continuous)
        self.stop_m = _real("stop_m", self.stop_m, 0.0, 1.0, lo_open=True, unit="m")
        if not isinstance(self.name, str):
            raise InvalidTypeError(f"name must be a str; got {_brief(self.name)}")

    def reset(self, target: ArrayLike) -> None:
        self._target, self._above = checked_target("target", target), False

    def act(self, obs: Observation) -> KeyInput:
        obs = checked_observation(obs)
        aim = aim_point(obs.tcp_pose, self._target, self._above)
        tcp = SE2.translation(obs.tcp_pose)
        delta = aim - tcp
        dist = float(np.hypot(*delta))
        if not self._above and dist < 0.006:
            self._above = True
            delta = SE2.translation(self._target) - tcp
            dist = float(np.hypot(*delta))
        if self._above and dist < self.stop_m:
            self.velocity = np.zeros(2)
            return KeyInput(STOP, close=True)
        key = best_key(delta)
        self.velocity = delta / dist * KEYPAD_SPEED_M_S if self.continuous else None
        return KeyInput(key)


# (field, lo, hi, lo_open, unit): what a ParticipantParams accepts, far wider than ``draw`` gives.
PARTICIPANT_RANGES = (
    ("reaction_s", 0.0, 10.0, False, "s"),
    ("dwell_s", 0.0, 10.0, True, "s"),
    ("noise_base_m", 0.0, 1.0, False, "m"),
    ("noise_frac", 0.0, 1.0, False, ""),
    ("slip_p", 0.0, 1.0, False, ""),
    ("stop_m", 0.0, 1.0, True, "m"),
    ("turn_tol_rad", 0.0, math.pi, True, "rad"),
)


@dataclass(frozen=True)
class ParticipantParams:
    """One simulated person (drawn by ``ParticipantParams.draw``):

    - ``reaction_s`` ~ lognormal, median 0.25 s, sigma 0.3, clipped to [0.12, 0.6]: the delay
      between what it sees and the keys it presses;
    - ``dwell_s`` ~ normal(0.18, 0.04) s, at least 0.08 s: how long a key is held before the
      next decision (people change keys a few times a second);
    - ``noise_base_m`` ~ uniform(0.5, 1.5) mm and ``noise_frac`` ~ uniform(0.02, 0.06): the
      std of its estimate of where the target is, base + fraction of the distance to it;
    - ``slip_p`` ~ beta(2, 38) (mean 0.05): chance a press lands on a neighbouring key;
    - ``stop_m`` ~ uniform(2, 4) mm: it judges itself on target within this;
    - ``turn_tol_rad`` ~ uniform(3, 6) degrees: manual mode, it turns until this aligned.
    """

    NOISE_FIELDS: ClassVar[tuple[str, ...]] = ("noise_base_m", "noise_frac")  # for ``scaled``
    DELAY_FIELDS: ClassVar[tuple[str, ...]] = ("reaction_s",)

    reaction_s: float
    dwell_s: float
    noise_base_m: float
    noise_frac: float
    slip_p: float
    stop_m: float
    turn_tol_rad: float

    def __post_init__(self) -> None:
        check_ranges(self, PARTICIPANT_RANGES)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> ParticipantParams:
        rng = require_generator(rng)
        return cls(
            reaction_s=float(np.clip(0.25 * np.exp(rng.normal(0.0, 0.3)), 0.12, 0.6)),
            dwell_s=float(max(0.08, rng.normal(0.18, 0.04))),
            noise_base_m=float(rng.uniform(0.0005, 0.0015)),
            noise_frac=float(rng.uniform(0.02, 0.06)),
            slip_p=float(rng.beta(2.0, 38.0)),
            stop_m=float(rng.uniform(0.002, 0.004)),
            turn_tol_rad=float(np.deg2rad(rng.uniform(3.0, 6.0))),
        )


class SimulatedParticipant(Operator):
    """A person at the keypad; ``params`` from ``ParticipantParams.draw`` and its own ``rng``
    (seed or Generator) for perception noise and slips."""

    def __init__(
        self, params: ParticipantParams, rng: np.random.Generator | int, *, manual: bool = False
    ) -> None:
        if not isinstance(params, ParticipantParams):
            raise InvalidTypeError(f"params must be ParticipantParams; got {type(params).__name__}")
        self.params = params
        self.rng = as_generator(rng)
        self.manual = _flag("manual", manual)
        self.name = "participant"
        self.reset(np.zeros(3))

    def reset(self, target: ArrayLike) -> None:
        self._target = checked_target("target", target)
        self._seen: deque[tuple[Observation, FloatArray]] = deque()  # what it saw, and then did
        self._held = KeyInput()
        self._next_decision = 0.0
        self._release = [np.inf, np.inf]  # when the direction key and the turn key end a tap
        self._above = False

    def act(self, obs: Observation) -> KeyInput:
        obs = checked_observation(obs)
        p = self.params
        while len(self._seen) > 1 and self._seen[1][0].time_s <= obs.time_s - p.reaction_s:
            self._seen.popleft()
        h = self._held
        if obs.time_s >= self._release[0]:  # the end of a short tap
            h, self._release[0] = KeyInput(STOP, h.turn, h.close, h.open), np.inf
        if obs.time_s >= self._release[1]:
            h, self._release[1] = KeyInput(h.key, 0, h.close, h.open), np.inf
        self._held = h
        if obs.time_s >= self._next_decision and self._seen:
            late, _ = self._seen[0]  # what it saw a reaction time ago ...
            dt = obs.time_s - self._seen[-1][0].time_s if len(self._seen) > 1 else 0.0
            # ... plus where its own presses since then have taken the hand (an efference copy:
            # people do not wait to see the motion they commanded).
            moved = sum((v for _, v in list(self._seen)[1:]), np.zeros(3)) * dt
            self._held = self._decide(late.tcp_pose + moved, obs.time_s)
            self._next_decision = obs.time_s + p.dwell_s
        motion = np.append(self._held.velocity, self._held.turn * KEYPAD_TURN_RAD_S)
        self._seen.append((obs, motion))
        return self._held

    def _decide(self, tcp: FloatArray, now: float) -> KeyInput:
        p = self.params
        aim = aim_point(tcp, self._target, self._above)
        true_delta = aim - SE2.translation(tcp)
        dist = float(np.hypot(*true_delta))
        delta = true_delta + self.rng.normal(0.0, p.noise_base_m + p.noise_frac * dist, 2)
        seen = float(np.hypot(*delta))
        turn = 0
        if self.manual:
            err = float(SE2.angle_difference(SE2.angle(self._target), SE2.angle(tcp)))
            turn = int(np.sign(err)) if abs(err) > p.turn_tol_rad else 0
            self._release[1] = now + self._hold(abs(err) / KEYPAD_TURN_RAD_S) if turn else np.inf
        if not self._above and seen < max(0.006, p.stop_m):
            self._above = True
            return KeyInput(STOP, turn=turn)
        if self._above and seen < p.stop_m:
            return KeyInput(STOP, turn=turn, close=self.manual and turn == 0)
        key = best_key(delta)
        if self.rng.random() < p.slip_p:
            i = RING.index(key)
            key = RING[(i + (1 if self.rng.random() < 0.5 else -1)) % len(RING)]
        self._release[0] = now + self._hold(seen / KEYPAD_SPEED_M_S)
        return KeyInput(key, turn=turn)

    def _hold(self, needed_s: float) -> float:
        """How long to hold a key: a tap when less than a dwell is needed, else the dwell."""
        return max(TAP_MIN_S, needed_s) if needed_s < self.params.dwell_s else np.inf


class NoisyPilot(Operator):
    """Reddy et al.'s noisy pilot: the wrapped operator's key, replaced by a random other
    direction with probability ``p`` (0.15)."""

    def __init__(self, base: Operator, rng: np.random.Generator | int, p: float = 0.15) -> None:
        _check_base(base)
        _check_p(p)
        self.base, self.p = base, p
        self.rng = as_generator(rng)
        self.name = f"noisy({base.name})"

    def reset(self, target: FloatArray) -> None:
        self.base.reset(target)

    def act(self, obs: Observation) -> KeyInput:
        key = self.base.act(obs)
        if self.rng.random() < self.p:
            others = [k for k in RING if k != key.key]
            return KeyInput(int(others[self.rng.integers(len(others))]), key.turn, key.close, key.open)
        return key


class LaggyPilot(Operator):
    """Reddy et al.'s laggy pilot: repeats its previous keys with probability ``p`` (0.8)."""

    def __init__(self, base: Operator, rng: np.random.Generator | int, p: float = 0.8) -> None:
        _check_base(base)
        _check_p(p)
        self.base, self.p = base, p
        self.rng = as_generator(rng)
        self.name = f"laggy({base.name})"
        self._last = KeyInput()

    def reset(self, target: FloatArray) -> None:
        self.base.reset(target)
        self._last = KeyInput()

    def act(self, obs: Observation) -> KeyInput:
        fresh = self.base.act(obs)
        if self.rng.random() >= self.p:
            self._last = fresh
        return self._last


class GoalSwitchingOperator(Operator):
    """The wrapped operator heads for the trial's target until ``switch_at_s``, then for
    ``second`` (a grasp pose (3,)): a person who changes their mind midway."""

    def __init__(self, base: Operator, second: ArrayLike, switch_at_s: float) -> None:
        _check_base(base)
        switch_at_s = _real("switch_at_s", switch_at_s, 0.0, math.inf, unit="s")
        self.base, self.second, self.switch_at_s = base, checked_target("second", second), switch_at_s
        self.name = f"switching({base.name})"
        self.switched = False

    def reset(self, target: FloatArray) -> None:
        self.base.reset(target)
        self.switched = False

    def act(self, obs: Observation) -> KeyInput:
        if not self.switched and obs.time_s >= self.switch_at_s:
            self.base.reset(self.second)
            self.switched = True
        return self.base.act(obs)


def _check_p(p: float) -> None:
    _real("p (a probability)", p, 0.0, 1.0)


def _check_base(base: object) -> None:
    if not isinstance(base, Operator):
        raise InvalidTypeError(f"base must be an Operator; got {type(base).__name__}")
