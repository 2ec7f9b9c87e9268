"""A person driving the hand in 3D by myoelectric proportional control (``SpatialEmgOperator``).

The planar ``EmgOperator`` in space, with the same ``EmgParams`` and the same meaning (read its
module docstring first): it sets ``velocity`` (3,) m/s each step (overriding its keys, which are
nothing but ``turn`` while rotating and ``close`` for the co-contraction gesture). Signal-dependent
noise, tremor (a phase per axis, drawn once per person), drift and the perception error act on
all three axes; the deadband and the cap act on the velocity's magnitude. Path, as the spatial
planner's (``spatial_planner_operator``): to a clearance point ``clearance_m`` back along the
grasp's approach axis (straight above it for a vertical approach, as in the plane; rising first if
below it and off to the side), then straight onto the grasp. The perception error on rotation is
a world rotation vector, AR(1) per axis.

Manual mode, one function at a time as in the plane: at the clearance point it switches to
rotation (``switch_s`` of no output), turns proportionally toward the nearer of the target rotation
and its half-turn about the approach axis (the pads are identical): the world rate
``gain_per_s`` times the rotation error, scaled down as a whole so that no axis exceeds
``KEYPAD_TURN_RAD_S``, each axis's +-1 turn key modulated as a duty cycle (a sigma-delta per axis),
until aligned within ``turn_tol_rad`` for ``ALIGNED_S``; then it switches back and descends.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.checks import flag as _flag
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.emg_operator import (
    ALIGNED_S,
    DRIFT_TAU_S,
    FATIGUE_S,
    PERCEPT_TAU_S,
    RELAX_HYSTERESIS,
    SWITCH_M,
    TREMOR_NOISE,
    EmgParams,
    EmgPhase,
)
from mjassist.experiment.operators import KEYPAD_SPEED_M_S, KEYPAD_TURN_RAD_S, as_generator
from mjassist.experiment.spatial_keys import (
    SpatialKeyInput,
    SpatialObservation,
    SpatialOperator,
    checked_spatial_observation,
    checked_spatial_pose,
)
from mjassist.experiment.spatial_operators import IDENTITY_POSE, rotated, turn_error
from mjassist.grasping.spatial_grasps import approach_axis

_DRAWS = 18  # normal draws per step: percept 6, drift 3, tremor 3, signal 3, turn rate 3


class SpatialEmgOperator(SpatialOperator):
    """A myoelectric user in 3D (module docstring); ``params`` from ``EmgParams.draw``, its own
    ``rng`` (seed or Generator) for every noise; ``manual`` for manual mode (it also rotates)."""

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
        self._tremor_phase = self.rng.uniform(0.0, 2.0 * math.pi, 3)
        self._drift = p.drift_m_s * self.rng.standard_normal(3)
        self._sigma = np.repeat([p.noise_m, p.angle_noise_rad], 3)  # position (3), rotation vector (3)
        self._percept_error = self._sigma * self.rng.standard_normal(6)
        self._last_t: float | None = None
        self.reset(IDENTITY_POSE)

    @property
    def phase(self) -> EmgPhase:
        return self._phase

    @property
    def session_s(self) -> float:
        """Session time (s) at the last observation: what its fatigue depends on."""
        return self._clock_s + (self._last_t or 0.0)

    def reset(self, target: ArrayLike) -> None:
        self._set_target(target)
        self._clock_s += self._last_t or 0.0
        self._last_t = None
        self._seen: deque[tuple[float, FloatArray]] = deque()
        self.velocity: FloatArray = np.zeros(3)
        self._begin()

    def retarget(self, target: ArrayLike) -> None:
        """A new target mid-trial: the path starts again, the session goes on."""
        self._set_target(target)
        self._begin()

    def _set_target(self, target: ArrayLike) -> None:
        self._target = checked_spatial_pose("target", target)
        self._clearance = self._target[:3] - self.params.clearance_m * approach_axis(self._target)

    def _begin(self) -> None:
        self._phase = EmgPhase.CLEAR
        self._until = 0.0  # when a mode switch ends
        self._since: float | None = None  # relaxed near the grasp (or aligned) since
        self._relaxed = False
        self._duty = np.zeros(3)  # the turn keys' sigma-delta accumulators

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        obs = checked_spatial_observation(obs)
        p, t = self.params, obs.time_s
        if self._last_t is not None and t < self._last_t:
            raise InvalidArgumentError(
                f"observation time_s went back from {self._last_t} to {t}; reset first"
            )
        dt = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        session = self._clock_s + t
        z = self.rng.standard_normal(_DRAWS)  # every step the same draws, whatever it does
        a = math.exp(-dt / PERCEPT_TAU_S)
        self._percept_error = a * self._percept_error + math.sqrt(1.0 - a * a) * self._sigma * z[:6]
        a = math.exp(-dt / DRIFT_TAU_S)
        self._drift = a * self._drift + math.sqrt(1.0 - a * a) * p.drift_m_s * z[6:9]
        self._seen.append((t, obs.tcp_pose.copy()))
        while len(self._seen) > 1 and self._seen[1][0] <= t - p.delay_s:
            self._seen.popleft()
        est = rotated(self._seen[0][1], self._percept_error[3:])
        est[:3] += self._percept_error[:3]
        strength = (1.0 - p.fatigue) ** (session / FATIGUE_S)
        keys, intended = self._intend(t, est, p.gain_per_s * strength, KEYPAD_SPEED_M_S * strength, z[15:18])
        v = np.zeros(3)
        if self._phase in (EmgPhase.CLEAR, EmgPhase.DESCEND):  # the translation channel is live
            tremor = p.tremor_m_s * np.sin(2.0 * math.pi * p.tremor_hz * session + self._tremor_phase)
            tremor = tremor + TREMOR_NOISE * p.tremor_m_s * z[9:12]
            v = intended + p.signal_noise * float(np.linalg.norm(intended)) * z[12:15] + tremor + self._drift
            speed = float(np.linalg.norm(v))
            out = max(0.0, speed - p.deadband_m_s)
            out = min(out, KEYPAD_SPEED_M_S * strength)
            v = v * (out / speed) if speed > 0.0 else np.zeros(3)
        self.velocity = v
        return keys

    def _intend(
        self, t: float, est: FloatArray, gain: float, vmax: float, rate_noise: FloatArray
    ) -> tuple[SpatialKeyInput, FloatArray]:
        """The keys and the (3,) velocity it intends (deadband offset included) this step."""
        p, none = self.params, np.zeros(3)
        pos, grasp, goal = est[:3], self._target[:3], self._clearance
        if self._phase is EmgPhase.CLEAR:
            if float(np.linalg.norm(goal - pos)) >= SWITCH_M:
                rise = pos[2] < goal[2] - SWITCH_M and math.hypot(*(pos[:2] - goal[:2])) > SWITCH_M
                aim = np.array([pos[0], pos[1], goal[2]]) if rise else goal
                return SpatialKeyInput(), self._toward(aim - pos, gain, vmax)
            if self.manual and float(np.linalg.norm(turn_error(self._target, est))) > p.turn_tol_rad:
                self._phase, self._until = EmgPhase.TO_ROTATE, t + p.switch_s
                return SpatialKeyInput(), none
            self._phase = EmgPhase.DESCEND
        if self._phase is EmgPhase.TO_ROTATE:
            if t < self._until:
                return SpatialKeyInput(), none
            self._phase, self._since, self._duty = EmgPhase.ROTATE, None, np.zeros(3)
        if self._phase is EmgPhase.ROTATE:
            return self._rotate(t, est, gain, rate_noise), none
        if self._phase is EmgPhase.TO_TRANSLATE:
            if t < self._until:
                return SpatialKeyInput(), none
            self._phase, self._since = EmgPhase.DESCEND, None
        delta = grasp - pos
        dist = float(np.linalg.norm(delta))
        self._relaxed = dist < p.near_m * (RELAX_HYSTERESIS if self._relaxed else 1.0)
        if not self._relaxed:
            self._since = None
            return SpatialKeyInput(), self._toward(delta, gain, vmax)
        if self._since is None:
            self._since = t
        if t - self._since >= p.close_dwell_s:  # the co-contraction gesture
            self._since = t
            return SpatialKeyInput(close=True), none
        return SpatialKeyInput(), none

    def _toward(self, delta: FloatArray, gain: float, vmax: float) -> FloatArray:
        """Proportional, saturated at ``vmax``, plus the learnt deadband offset."""
        dist = float(np.linalg.norm(delta))
        if dist == 0.0:
            return np.zeros(3)
        return delta * ((min(gain * dist, vmax) + self.params.deadband_m_s) / dist)

    def _rotate(self, t: float, est: FloatArray, gain: float, rate_noise: FloatArray) -> SpatialKeyInput:
        """Proportional rotation through the +-1 turn keys (a sigma-delta duty cycle per axis);
        aligned for ``ALIGNED_S``, it switches back to translation."""
        p = self.params
        err = turn_error(self._target, est)
        rate = np.zeros(3)
        if float(np.linalg.norm(err)) <= p.turn_tol_rad:
            self._since = t if self._since is None else self._since
            if t - self._since >= ALIGNED_S:
                self._phase, self._until = EmgPhase.TO_TRANSLATE, t + p.switch_s
        else:
            self._since = None
            rate = gain * err / KEYPAD_TURN_RAD_S
            # scaled as a whole, not clipped per axis: the turn keeps its direction
            rate /= max(1.0, float(np.abs(rate).max()))
            rate *= 1.0 + p.signal_noise * rate_noise
        self._duty += rate
        turn = [0, 0, 0]
        for i in range(3):
            if self._duty[i] >= 0.5:
                turn[i], self._duty[i] = 1, self._duty[i] - 1.0
            elif self._duty[i] <= -0.5:
                turn[i], self._duty[i] = -1, self._duty[i] + 1.0
        return SpatialKeyInput(turn=(turn[0], turn[1], turn[2]))
