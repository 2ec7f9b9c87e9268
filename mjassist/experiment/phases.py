"""After the close: grip, lift, hold and the verdict, written once.

Takes the TCP pose once per control step (and, for ``Clock.READINGS``, the caller's clock); gives
the hand's translational velocity command while the system grips, lifts and holds, and the
verdict. The trial runner (``experiment.trial``, and through it the viewer's teleop), the task
suite's assisted tasks and the scripted policy of its manual task (``mjassist.tasks``) all step a
``PhaseMachine``; nothing else writes the sequence.

The phases (``Phase``)::

    REACH --close()--> GRIP --SETTLE_GRIP_S--> LIFT --TCP LIFT_M above the close--> HOLD --HOLD_S--> DONE

- ``REACH``: the operator drives the hand (through the assistant); the machine commands nothing.
- ``GRIP``: the fingers close onto the object; the hand is still for ``SETTLE_GRIP_S``.
- ``LIFT``: straight up at ``LIFT_SPEED_M_S`` until the TCP is ``LIFT_M`` above where it closed.
- ``HOLD``: held there for ``HOLD_S``, so that an object that is slipping shows it.
- ``DONE``: the sequence is over (a trial is judged then; a task keeps holding).

The verdict (``PhaseSettings.held_aloft``): success iff the object rose at least
``MIN_RISE * LIFT_M`` (``SUCCESS_RISE_M``, 4 cm) with both fingertips on it. Orientation and
fingers are not the machine's: they stay as the last reach command set them (the close).

Up is the last translation coordinate of the pose space (world z in the plane's (x, z) and in
space's (x, y, z)), so the machine is written once for both worlds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError, MjassistError
from mjassist.geometry.space import SE2, PoseSpace

SETTLE_GRIP_S = 0.2  # after the close, the fingers come to rest on the object
LIFT_M = 0.05  # how far the TCP is lifted above where it closed
LIFT_SPEED_M_S = 0.2
HOLD_S = 0.1  # held still after the lift before the verdict, so a slipping object shows it
MIN_RISE = 0.8  # the object must rise this share of the lift
SUCCESS_RISE_M = MIN_RISE * LIFT_M  # 4 cm
# The tasks' hold servo: position error -> velocity, 1/s (a 0.2 s lag). See PhaseSettings.
TASK_HOLD_GAIN_PER_S = 5.0


class Phase(StrEnum):
    """Where a grasp is in the sequence (a ``str``: ``Phase.DONE == "done"``)."""

    REACH = "reach"
    GRIP = "grip"
    LIFT = "lift"
    HOLD = "hold"
    DONE = "done"


class Verdict(StrEnum):
    """How a grasp ended (``PhaseSettings.verdict``)."""

    SUCCESS = "success"
    FAILED = "failed"


class Clock(StrEnum):
    """How the machine measures how long it has been in a timed phase (GRIP, HOLD).

    - ``STEPS``: the control steps' durations summed within the phase (``dt_s`` per ``advance``).
      A phase lasts the same number of steps wherever it starts: the tasks' clock.
    - ``READINGS``: the difference of the caller's clock readings ``now_s`` (``k dt`` at control
      step ``k``) since the phase began: the trial runner's clock since the study's results were
      recorded. In floating point ``k dt - k0 dt`` depends on ``k0``: at 40 ms the 0.2 s grip
      settles for 5 or 6 steps, depending on the step the close came on. Kept so that trials
      (the study's ``trials.csv``) stay byte-identical; new callers should use ``STEPS``.
    """

    STEPS = "steps"
    READINGS = "readings"


class PhaseOrderError(MjassistError, RuntimeError):
    """A ``PhaseMachine`` was driven out of order (a close after the reach, a command in REACH)."""


@dataclass(frozen=True)
class PhaseSettings:
    """The sequence's timing and laws (``TRIAL_PHASES`` and ``TASK_PHASES`` are the two in use).

    ``settle_grip_s`` (s), ``lift_m`` (m), ``lift_speed_m_s`` (m/s), ``hold_s`` (s) and
    ``min_rise`` (share of the lift the object must rise) as the module constants.

    ``hold_gain_per_s`` (1/s) is how the hand is held after the lift:

    - 0 (trials): the lift's own law goes on: up at ``lift_speed_m_s`` whenever the TCP is below
      the lift height, no velocity otherwise (none sideways). Under a zero velocity command a
      hand that carries an object sinks (~2.5 mm/s), so it is nudged back up now and then. This
      is what ``run_trial`` has always done over its ``HOLD_S``; the study's results depend on it.
    - > 0 (tasks, ``TASK_HOLD_GAIN_PER_S``): every translation axis is servoed to where the lift
      ended, ``gain * error`` clipped to ``lift_speed_m_s``, the gain at most ``0.5 / dt`` so the
      loop is stable at any control step. The tasks need a hold that does not sink: their
      absorbing success holds the object to the time limit (seconds, not ``HOLD_S``), and the
      hold goes on in DONE.

    ``clock``: see ``Clock``.
    """

    settle_grip_s: float = SETTLE_GRIP_S
    lift_m: float = LIFT_M
    lift_speed_m_s: float = LIFT_SPEED_M_S
    hold_s: float = HOLD_S
    min_rise: float = MIN_RISE
    hold_gain_per_s: float = 0.0
    clock: Clock = Clock.READINGS

    def __post_init__(self) -> None:
        for name, lo, lo_open in (
            ("settle_grip_s", 0.0, False),
            ("lift_m", 0.0, True),
            ("lift_speed_m_s", 0.0, True),
            ("hold_s", 0.0, False),
            ("hold_gain_per_s", 0.0, False),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InvalidTypeError(f"{name} must be a number; got {value!r}")
            if not (math.isfinite(value) and (value > lo if lo_open else value >= lo)):
                bound = "> 0" if lo_open else ">= 0"
                raise InvalidArgumentError(f"{name} must be finite and {bound}; got {value}")
        if not (isinstance(self.min_rise, int | float) and 0.0 < self.min_rise <= 1.0):
            raise InvalidArgumentError(f"min_rise must be in (0, 1]; got {self.min_rise!r}")
        if not isinstance(self.clock, Clock):
            raise InvalidTypeError(f"clock must be one of {[c.value for c in Clock]}; got {self.clock!r}")

    @property
    def success_rise_m(self) -> float:
        """How far (m) the object must rise for a success: ``min_rise * lift_m``."""
        return self.min_rise * self.lift_m

    @property
    def after_close_s(self) -> float:
        """An upper bound (s) of the time from the close to DONE: the grip, the lift twice over
        (a loaded hand is slower than its command) and the hold."""
        return self.settle_grip_s + 2.0 * self.lift_m / self.lift_speed_m_s + self.hold_s

    def held_aloft(self, rise_m: ArrayLike, held: ArrayLike) -> NDArray[np.bool_]:
        """The success test, elementwise: the object rose ``rise_m`` (m) >= ``success_rise_m``
        and ``held`` (both fingertips on it)."""
        return np.logical_and(held, np.asarray(rise_m) >= self.min_rise * self.lift_m)

    def verdict(self, rise_m: float, held: bool) -> Verdict:
        """SUCCESS if ``held_aloft(rise_m, held)``, else FAILED."""
        return Verdict.SUCCESS if bool(self.held_aloft(rise_m, held)) else Verdict.FAILED

    def hold_velocity(self, at: FloatArray, now: FloatArray, dt_s: float) -> FloatArray:
        """The velocity (m/s, shape of ``at``) that servos the TCP translation ``now`` to ``at``
        with ``hold_gain_per_s`` (at most ``0.5 / dt_s``), clipped to ``lift_speed_m_s``."""
        gain = min(self.hold_gain_per_s, 0.5 / dt_s)  # stable at any control step
        error = at - now
        return np.asarray(np.clip(gain * error, -self.lift_speed_m_s, self.lift_speed_m_s), dtype=np.float64)


TRIAL_PHASES = PhaseSettings()
TASK_PHASES = PhaseSettings(hold_gain_per_s=TASK_HOLD_GAIN_PER_S, clock=Clock.STEPS)


class PhaseMachine:
    """One grasp's sequence, stepped once per control step of ``dt_s`` (s) on poses of ``space``.

    ``close(tcp)`` when the fingers are commanded shut (REACH -> GRIP); then every control step
    ``advance(tcp)`` (the transitions; returns the phases entered) and ``velocity(tcp)`` (the
    translational command, m/s). ``judge`` records the verdict and ends the sequence (also early:
    a trial whose time ran out). ``now_s`` (s, the caller's clock) is needed with
    ``Clock.READINGS`` only."""

    def __init__(
        self, dt_s: float, settings: PhaseSettings = TRIAL_PHASES, *, space: PoseSpace = SE2
    ) -> None:
        if isinstance(dt_s, bool) or not isinstance(dt_s, int | float) or not dt_s > 0 or dt_s == math.inf:
            raise InvalidArgumentError(f"dt_s must be a finite control step > 0 s; got {dt_s!r}")
        if not isinstance(settings, PhaseSettings):
            raise InvalidTypeError(f"settings must be a PhaseSettings; got {settings!r}")
        self.dt_s, self.settings, self.space = float(dt_s), settings, space
        self.phase = Phase.REACH
        self.verdict: Verdict | None = None
        self.lift_began = False
        self.closed_at: FloatArray | None = None  # the TCP translation at the close, m
        self.hold_at: FloatArray | None = None  # the TCP translation where the lift ended, m
        self._began_s = 0.0  # Clock.READINGS: the reading when the current phase began, s
        self._elapsed_s = 0.0  # Clock.STEPS: the steps' durations summed in the current phase, s

    def close(self, tcp: ArrayLike, now_s: float | None = None) -> None:
        """The fingers were commanded shut with the TCP at ``tcp``: REACH -> GRIP."""
        if self.phase is not Phase.REACH:
            raise PhaseOrderError(f"close() ends the reach; the machine is in {self.phase.value}")
        self.closed_at = self.space.translation(tcp)
        self._enter(Phase.GRIP, now_s)

    def advance(self, tcp: ArrayLike, now_s: float | None = None) -> tuple[Phase, ...]:
        """One control step's transitions with the TCP at ``tcp``; the phases entered, in order
        (several in one step if their conditions hold at once). None in REACH or DONE."""
        if self.phase in (Phase.REACH, Phase.DONE):
            return ()
        s, entered = self.settings, []
        self._elapsed_s += self.dt_s
        if self.phase is Phase.GRIP and self._in_phase_s(now_s) >= s.settle_grip_s:
            self.lift_began = True
            entered.append(self._enter(Phase.LIFT, now_s))
        translation = self.space.translation(tcp)
        if self.phase is Phase.LIFT and not self._below_lift_height(translation):
            self.hold_at = translation
            entered.append(self._enter(Phase.HOLD, now_s))
        if self.phase is Phase.HOLD and self._in_phase_s(now_s) >= s.hold_s:
            entered.append(self._enter(Phase.DONE, now_s))
        return tuple(entered)

    def velocity(self, tcp: ArrayLike) -> FloatArray:
        """The TCP's translational velocity command (m/s) in this phase, the TCP at ``tcp``: still
        in GRIP; up in LIFT; in HOLD held (``PhaseSettings.hold_gain_per_s``), and in DONE held on
        with a hold gain, else still."""
        if self.phase is Phase.REACH:
            raise PhaseOrderError("in the reach the operator commands the hand, not the machine")
        s, translation = self.settings, self.space.translation(tcp)
        if s.hold_gain_per_s > 0.0 and self.hold_at is not None and self.phase in (Phase.HOLD, Phase.DONE):
            return s.hold_velocity(self.hold_at, translation, self.dt_s)
        v = np.zeros_like(translation)
        if self.phase in (Phase.LIFT, Phase.HOLD):  # HOLD without a gain: the lift's law goes on
            v[-1] = s.lift_speed_m_s if self._below_lift_height(translation) else 0.0
        return v

    def judge(self, rise_m: float, held: bool) -> Verdict:
        """The verdict on an object that rose ``rise_m`` (m), with both fingertips on it or not
        (``held``); the machine is DONE after it."""
        self.verdict = self.settings.verdict(rise_m, held)
        self.phase = Phase.DONE
        return self.verdict

    # -- internals ------------------------------------------------------------------------------

    def _enter(self, phase: Phase, now_s: float | None) -> Phase:
        if self.settings.clock is Clock.READINGS:
            self._began_s = _reading(now_s)
        self.phase, self._elapsed_s = phase, 0.0
        return phase

    def _in_phase_s(self, now_s: float | None) -> float:
        if self.settings.clock is Clock.STEPS:
            return self._elapsed_s
        return _reading(now_s) - self._began_s

    def _below_lift_height(self, translation: FloatArray) -> bool:
        assert self.closed_at is not None
        return bool(translation[-1] < self.closed_at[-1] + self.settings.lift_m)


def _reading(now_s: float | None) -> float:
    if now_s is None:
        raise InvalidArgumentError("Clock.READINGS measures phases on the caller's clock: pass now_s (s)")
    return float(now_s)
