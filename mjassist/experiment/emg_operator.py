"""A person driving the hand by myoelectric (EMG) proportional control (``EmgOperator``).

The paper's future work names EMG: a continuous, noisy, low-dimensional input. Each control step
it sets ``velocity`` (2,) m/s, which overrides the key's (it answers ``KeyInput`` with key 5, plus
``turn`` while rotating and ``close`` for the close gesture). Its path: straight to a clearance point
``clearance_m`` above the grasp (rising first if it starts below it and off to the side), then
straight down onto the grasp. The velocity it intends is proportional to its perceived error
toward that aim (``gain_per_s``), saturated at the top speed; it has learnt the interface's
deadband and adds ``deadband_m_s`` to what it intends, so that motion is proportional above it.
What the interface makes of that (in order):

- signal-dependent noise: normal per axis, std ``signal_noise`` times the intended magnitude;
- tremor: ``tremor_m_s`` * sin(2 pi ``tremor_hz`` t + phase) per axis (phases uniform, drawn once
  per operator), plus white noise of std ``TREMOR_NOISE`` * ``tremor_m_s``;
- drift: a slow bias, an Ornstein-Uhlenbeck random walk per axis with stationary std ``drift_m_s``
  and correlation time ``DRIFT_TAU_S``;
- the deadband: the signal's magnitude less ``deadband_m_s`` (0 below it), so a relaxed hand is still;
- the cap: at most the fatigued top speed, never above ``KEYPAD_SPEED_M_S``.

Fatigue: the gain and the top speed are multiplied by (1 - ``fatigue``) ** (session time / 60 s).
The session clock, like tremor and drift, belongs to the person, not the trial: ``reset`` adds the
finished trial's last observed ``time_s`` to it (a new ``EmgOperator`` is a new session; ``retarget``
changes only the target). Perception: it sees the hand ``delay_s`` late with an AR(1) error per
coordinate (stationary std ``noise_m``, ``angle_noise_rad``; correlation time ``PERCEPT_TAU_S``), and
no efference copy: it reacts to what it sees.

Closing, the co-contraction gesture: once it perceives itself within ``near_m`` of the grasp it
relaxes (intends no motion; it tenses again beyond ``RELAX_HYSTERESIS`` * ``near_m``), and after
``close_dwell_s`` relaxed there it sets ``close`` for one step (and again after each further dwell).
Manual mode (``manual=True``): as in real myoelectric control, one signal drives one function at a
time. At the clearance point it switches to rotation (``switch_s`` of no output), turns the hand
proportionally (gain ``gain_per_s`` rad/s per rad; the ±1 turn key modulated as a duty cycle, a
sigma-delta of the rate) until aligned within ``turn_tol_rad`` for ``ALIGNED_S``, switches back
(``switch_s`` again) and descends.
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
from mjassist.checks import flag as _flag
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.operators import (
    KEYPAD_SPEED_M_S,
    KEYPAD_TURN_RAD_S,
    KeyInput,
    Observation,
    Operator,
    as_generator,
    check_ranges,
    checked_observation,
    checked_target,
    require_generator,
)
from mjassist.geometry.se2 import wrap_angle_scalar
from mjassist.geometry.space import SE2

FATIGUE_S = 60.0  # ``fatigue`` is the share of gain and top speed lost per this much session time
TREMOR_NOISE = 0.3  # white noise on the tremor, relative to its amplitude
DRIFT_TAU_S = 5.0  # the drift's correlation time
PERCEPT_TAU_S = 0.2  # the perception error's correlation time
SWITCH_M = 0.015  # the clearance point counts as reached within this
RELAX_HYSTERESIS = 2.0  # relaxed near the grasp, it tenses again beyond this times near_m
ALIGNED_S = 0.2  # manual mode: aligned this long, it switches back to translation

# (field, lo, hi, lo_open, unit): what EmgParams accepts, far wider than ``draw`` gives.
EMG_RANGES = (
    ("delay_s", 0.0, 10.0, False, "s"),
    ("noise_m", 0.0, 1.0, False, "m"),
    ("angle_noise_rad", 0.0, math.pi, False, "rad"),
    ("gain_per_s", 0.0, 100.0, True, "1/s"),
    ("signal_noise", 0.0, 2.0, False, ""),
    ("tremor_m_s", 0.0, 1.0, False, "m/s"),
    ("tremor_hz", 0.0, 100.0, True, "Hz"),
    ("drift_m_s", 0.0, 1.0, False, "m/s"),
    ("fatigue", 0.0, 0.9, False, ""),
    ("deadband_m_s", 0.0, 0.1, False, "m/s"),
    ("clearance_m", 0.0, 1.0, True, "m"),
    ("near_m", 0.0, 1.0, True, "m"),
    ("close_dwell_s", 0.0, 10.0, True, "s"),
    ("switch_s", 0.0, 10.0, False, "s"),
    ("turn_tol_rad", 0.0, math.pi, True, "rad"),
)


@dataclass(frozen=True)
class EmgParams:
    """One myoelectric user (drawn by ``EmgParams.draw``; every draw uniform):

    - ``delay_s`` ~ U(0.15, 0.3) s: it sees the hand this late;
    - ``noise_m`` ~ U(1, 2.5) mm and ``angle_noise_rad`` ~ U(0.5, 1.5) degrees: its perception
      error's stationary std (x and z; theta);
    - ``gain_per_s`` ~ U(1.5, 3) 1/s: intended speed per metre of perceived error (fresh);
    - ``signal_noise`` ~ U(0.1, 0.3): signal-dependent noise std per unit intended speed;
    - ``tremor_m_s`` ~ U(2, 5) mm/s at ``tremor_hz`` ~ U(8, 12) Hz;
    - ``drift_m_s`` ~ U(1, 3) mm/s: the drift's stationary std;
    - ``fatigue`` ~ U(0.05, 0.2): share of gain and top speed lost per 60 s of session;
    - ``deadband_m_s`` ~ U(8, 12) mm/s: the interface's deadband (it has learnt it);
    - ``clearance_m`` ~ U(3, 8) cm: its clearance point's height above the grasp;
    - ``near_m`` ~ U(3, 5) mm: it relaxes within this of the grasp;
    - ``close_dwell_s`` ~ U(0.3, 0.8) s: relaxed this long there, it makes the close gesture;
    - ``switch_s`` ~ U(0.3, 0.8) s: manual mode, a translate/rotate switch takes this long;
    - ``turn_tol_rad`` ~ U(2, 4) degrees: manual mode, it rotates until this aligned.
    """

    NOISE_FIELDS: ClassVar[tuple[str, ...]] = ("noise_m", "angle_noise_rad")  # for ``operators.scaled``
    DELAY_FIELDS: ClassVar[tuple[str, ...]] = ("delay_s",)

    delay_s: float
    noise_m: float
    angle_noise_rad: float
    gain_per_s: float
    signal_noise: float
    tremor_m_s: float
    tremor_hz: float
    drift_m_s: float
    fatigue: float
    deadband_m_s: float
    clearance_m: float
    near_m: float
    close_dwell_s: float
    switch_s: float
    turn_tol_rad: float

    def __post_init__(self) -> None:
        check_ranges(self, EMG_RANGES)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> EmgParams:
        rng = require_generator(rng)
        u = rng.uniform
        return cls(
            delay_s=float(u(0.15, 0.3)),
            noise_m=float(u(0.001, 0.0025)),
            angle_noise_rad=float(np.deg2rad(u(0.5, 1.5))),
            gain_per_s=float(u(1.5, 3.0)),
            signal_noise=float(u(0.1, 0.3)),
            tremor_m_s=float(u(0.002, 0.005)),
            tremor_hz=float(u(8.0, 12.0)),
            drift_m_s=float(u(0.001, 0.003)),
            fatigue=float(u(0.05, 0.2)),
            deadband_m_s=float(u(0.008, 0.012)),
            clearance_m=float(u(0.03, 0.08)),
            near_m=float(u(0.003, 0.005)),
            close_dwell_s=float(u(0.3, 0.8)),
            switch_s=float(u(0.3, 0.8)),
            turn_tol_rad=float(np.deg2rad(u(2.0, 4.0))),
        )


class EmgPhase(Enum):
    """Where an ``EmgOperator`` is on its path."""

    CLEAR = "clear"  # to the clearance point above the grasp
    TO_ROTATE = "to_rotate"  # manual mode: switching to rotation (no output)
    ROTATE = "rotate"
    TO_TRANSLATE = "to_translate"  # switching back (no output)
    DESCEND = "descend"  # down onto the grasp; relaxed and closing there


class EmgOperator(Operator):
    """A myoelectric user (module docstring); ``params`` from ``EmgParams.draw``, its own ``rng``
    (seed or Generator) for every noise; ``manual`` for manual mode (it also rotates the hand)."""

    def __init__(self, params: EmgParams, rng: np.random.Generator | int, *, manual: bool = False) -> None:
        if not isinstance(params, EmgParams):
            raise InvalidTypeError(f"params must be EmgParams; got {type(params).__name__}")
        self.params = params
        self.rng = as_generator(rng)
        self.manual = _flag("manual", manual)
        self.name = "emg"
        p = params
        # The person's own state, kept across trials: the clock, tremor, drift, perception error.
        self._clock_s = 0.0
        self._tremor_phase = self.rng.uniform(0.0, 2.0 * math.pi, 2)
        self._drift = p.drift_m_s * self.rng.standard_normal(2)
        self._sigma = np.array([p.noise_m, p.noise_m, p.angle_noise_rad])
        self._percept_error = self._sigma * self.rng.standard_normal(3)
        self._last_t: float | None = None
        self.reset(np.zeros(3))

    @property
    def phase(self) -> EmgPhase:
        return self._phase

    @property
    def session_s(self) -> float:
        """Session time (s) at the last observation: what its fatigue depends on."""
        return self._clock_s + (self._last_t or 0.0)

    def reset(self, target: ArrayLike) -> None:
        self._target = checked_target("target", target)
        self._clock_s += self._last_t or 0.0
        self._last_t = None
        self._seen: deque[tuple[float, FloatArray]] = deque()
        self.velocity: FloatArray = np.zeros(2)
        self._begin()

    def retarget(self, target: ArrayLike) -> None:
        """A new target mid-trial: the path starts again, the session goes on."""
        self._target = checked_target("target", target)
        self._begin()

    def _begin(self) -> None:
        self._phase = EmgPhase.CLEAR
        self._until = 0.0  # when a mode switch ends
        self._since: float | None = None  # relaxed near the grasp (or aligned) since
        self._relaxed = False
        self._duty = 0.0  # the turn key's sigma-delta accumulator

    def act(self, obs: Observation) -> KeyInput:
        obs = checked_observation(obs)
        p, t = self.params, obs.time_s
        if self._last_t is not None and t < self._last_t:
            raise InvalidArgumentError(
                f"observation time_s went back from {self._last_t} to {t}; reset first"
            )
        dt = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        session = self._clock_s + t
        z = self.rng.standard_normal(10)  # every step the same draws, whatever it does
        a = math.exp(-dt / PERCEPT_TAU_S)
        self._percept_error = a * self._percept_error + math.sqrt(1.0 - a * a) * self._sigma * z[:3]
        a = math.exp(-dt / DRIFT_TAU_S)
        self._drift = a * self._drift + math.sqrt(1.0 - a * a) * p.drift_m_s * z[3:5]
        self._seen.append((t, obs.tcp_pose.copy()))
        while len(self._seen) > 1 and self._seen[1][0] <= t - p.delay_s:
            self._seen.popleft()
        est = self._seen[0][1] + self._percept_error
        strength = (1.0 - p.fatigue) ** (session / FATIGUE_S)
        keys, intended = self._intend(t, est, p.gain_per_s * strength, KEYPAD_SPEED_M_S * strength, z[9])
        v = np.zeros(2)
        if self._phase in (EmgPhase.CLEAR, EmgPhase.DESCEND):  # the translation channel is live
            tremor = p.tremor_m_s * (np.sin(2.0 * math.pi * p.tremor_hz * session + self._tremor_phase))
            tremor = tremor + TREMOR_NOISE * p.tremor_m_s * z[5:7]
            v = intended + p.signal_noise * float(np.hypot(*intended)) * z[7:9] + tremor + self._drift
            speed = float(np.hypot(*v))
            out = max(0.0, speed - p.deadband_m_s)
            out = min(out, KEYPAD_SPEED_M_S * strength)
            v = v * (out / speed) if speed > 0.0 else np.zeros(2)
        self.velocity = v
        return keys

    def _intend(
        self, t: float, est: FloatArray, gain: float, vmax: float, rate_noise: float
    ) -> tuple[KeyInput, FloatArray]:
        """The keys and the (2,) velocity it intends (deadband offset included) this step."""
        p, none = self.params, np.zeros(2)
        xz, grasp = est[:2], SE2.translation(self._target)
        if self._phase is EmgPhase.CLEAR:
            goal = grasp + np.array([0.0, p.clearance_m])
            if float(np.hypot(*(goal - xz))) >= SWITCH_M:
                rise = xz[1] < goal[1] - SWITCH_M and abs(xz[0] - goal[0]) > SWITCH_M
                return KeyInput(), self._toward(
                    (np.array([xz[0], goal[1]]) if rise else goal) - xz, gain, vmax
                )
            if self.manual and abs(self._angle_error(est)) > p.turn_tol_rad:
                self._phase, self._until = EmgPhase.TO_ROTATE, t + p.switch_s
                return KeyInput(), none
            self._phase = EmgPhase.DESCEND
        if self._phase is EmgPhase.TO_ROTATE:
            if t < self._until:
                return KeyInput(), none
            self._phase, self._since, self._duty = EmgPhase.ROTATE, None, 0.0
        if self._phase is EmgPhase.ROTATE:
            return self._rotate(t, est, gain, rate_noise), none
        if self._phase is EmgPhase.TO_TRANSLATE:
            if t < self._until:
                return KeyInput(), none
            self._phase, self._since = EmgPhase.DESCEND, None
        delta = grasp - xz
        dist = float(np.hypot(*delta))
        self._relaxed = dist < p.near_m * (RELAX_HYSTERESIS if self._relaxed else 1.0)
        if not self._relaxed:
            self._since = None
            return KeyInput(), self._toward(delta, gain, vmax)
        if self._since is None:
            self._since = t
        if t - self._since >= p.close_dwell_s:  # the co-contraction gesture
            self._since = t
            return KeyInput(close=True), none
        return KeyInput(), none

    def _toward(self, delta: FloatArray, gain: float, vmax: float) -> FloatArray:
        """Proportional, saturated at ``vmax``, plus the learnt deadband offset."""
        dist = float(np.hypot(*delta))
        if dist == 0.0:
            return np.zeros(2)
        return delta * ((min(gain * dist, vmax) + self.params.deadband_m_s) / dist)

    def _angle_error(self, est: FloatArray) -> float:
        return wrap_angle_scalar(float(SE2.angle(self._target)) - float(est[2]))

    def _rotate(self, t: float, est: FloatArray, gain: float, rate_noise: float) -> KeyInput:
        """Proportional rotation through the ±1 turn key (a sigma-delta duty cycle); aligned for
        ``ALIGNED_S``, it switches back to translation."""
        p = self.params
        err = self._angle_error(est)
        rate = 0.0
        if abs(err) <= p.turn_tol_rad:
            self._since = t if self._since is None else self._since
            if t - self._since >= ALIGNED_S:
                self._phase, self._until = EmgPhase.TO_TRANSLATE, t + p.switch_s
        else:
            self._since = None
            rate = max(-1.0, min(1.0, gain * err / KEYPAD_TURN_RAD_S))
            rate *= 1.0 + p.signal_noise * rate_noise
        self._duty += rate
        turn = 0
        if self._duty >= 0.5:
            turn, self._duty = 1, self._duty - 1.0
        elif self._duty <= -0.5:
            turn, self._duty = -1, self._duty + 1.0
        return KeyInput(turn=turn)
