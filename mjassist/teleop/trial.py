"""The viewer-free half of teleoperation: the key map, what a key press does, and the trial.

Keys. The paper's numeric keypad drives the hand. A keyboard without a keypad has the same keys
on the navigation cluster (where the keypad's own NumLock-off labels put them: Home = 7, PgUp = 9,
End = 1, PgDn = 3, Insert = 0, Delete = .). The session's commands sit on keys the MuJoCo viewer
leaves unbound in passive mode: every letter toggles one of its visualisation flags, so none is
used. ``KEY_TABLE`` is the map as a person reads it (``keymap_text()`` prints it), ``BINDINGS`` /
``KEYMAP`` the GLFW keycodes the viewer's ``key_callback`` reports.

Press semantics (``HeldKeys``; the viewer reports presses only, no repeat, no release): a
direction press holds that direction until 5, another direction, or the same key again (which
stops); ``+`` / ``-`` hold a turn the same way (5 stops it too); ``0`` and ``.`` act once. The
viewer's own keys keep working (Tab and Shift+Tab its panels, F1-F7, Esc the free camera, ``[``
``]`` the cameras, Ctrl+Q quits); its Backspace (reset) restarts the trial.

The trial (``TeleopTrial``): ``run_trial``'s phases (reach; once the fingers closed the
automatic lift, the hold and the verdict), stepped to a clock by whoever holds the keys, logged
by the trial runner's recorder into a ``TrialLog``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Protocol

import mujoco
import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.assist import Assistant, Mode
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.operators import DIRECTIONS, STOP, KeyInput
from mjassist.experiment.phases import Phase, Verdict
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial import Recorder, TrialStepper
from mjassist.experiment.trial_log import ABANDON_REASONS, Event, TrialLog
from mjassist.scene.physics import check_health

OPERATOR = "keyboard"


class Action(StrEnum):
    MOVE = "move"  # a keypad digit: a direction, or 5 = stop
    TURN_CCW = "turn_ccw"
    TURN_CW = "turn_cw"
    CLOSE = "close"
    OPEN = "open"
    ASSIST = "assist"
    TARGET = "target"
    SCENE = "scene"
    HELP = "help"
    QUIT = "quit"


@dataclass(frozen=True)
class Binding:
    """A key: GLFW ``keycode``, its ``name`` (as xdotool spells it), the ``action`` and, for
    ``MOVE``, the keypad ``digit`` it stands for."""

    keycode: int
    name: str
    action: Action
    digit: int = STOP


def _keypad_digit(d: int) -> Binding:
    return Binding(320 + d, f"KP_{d}", Action.MOVE, d)


# GLFW keycodes: KP_0..KP_9 = 320..329, KP_DECIMAL 330, KP_DIVIDE 331, KP_MULTIPLY 332, KP_SUBTRACT
# 333, KP_ADD 334, KP_ENTER 335; RIGHT LEFT DOWN UP = 262..265, PAGE_UP PAGE_DOWN HOME END = 266..269,
# ENTER 257, INSERT 260, DELETE 261, F8..F11 = 297..300; printable keys are their ASCII codes.
_NAV_DIGITS = {"Right": (262, 6), "Left": (263, 4), "Down": (264, 2), "Up": (265, 8)}
_NAV_DIGITS |= {"Prior": (266, 9), "Next": (267, 3), "Home": (268, 7), "End": (269, 1), "space": (32, 5)}

BINDINGS: tuple[Binding, ...] = (
    *(_keypad_digit(d) for d in range(1, 10)),
    *(Binding(code, name, Action.MOVE, d) for name, (code, d) in _NAV_DIGITS.items()),
    Binding(334, "KP_Add", Action.TURN_CCW),
    Binding(61, "equal", Action.TURN_CCW),
    Binding(333, "KP_Subtract", Action.TURN_CW),
    Binding(45, "minus", Action.TURN_CW),
    Binding(320, "KP_0", Action.CLOSE),
    Binding(260, "Insert", Action.CLOSE),
    Binding(330, "KP_Decimal", Action.OPEN),
    Binding(261, "Delete", Action.OPEN),
    Binding(335, "KP_Enter", Action.ASSIST),
    Binding(257, "Return", Action.ASSIST),
    Binding(331, "KP_Divide", Action.TARGET),
    Binding(297, "F8", Action.TARGET),
    Binding(332, "KP_Multiply", Action.SCENE),
    Binding(298, "F9", Action.SCENE),
    Binding(300, "F11", Action.HELP),
    Binding(299, "F10", Action.QUIT),
)
KEYMAP: dict[int, Binding] = {b.keycode: b for b in BINDINGS}

KEY_TABLE = (  # (keypad, keyboard, action, the action in the viewer's overlay)
    ("8 2 4 6", "arrows", "move up / down / left / right (0.1 m/s)", "move"),
    ("7 9 1 3", "Home PgUp End PgDn", "move diagonally", "diagonals"),
    ("5", "Space", "stop (the turn too)", "stop"),
    ("+ -", "= -", "turn ccw / cw (manual mode)", "turn (manual)"),
    ("0 .", "Ins Del", "close / open the fingers (manual mode)", "close / open (manual)"),
    ("Enter", "Enter", "assistance on / off", "assistance on / off"),
    ("/", "F8", "next target (the trial restarts)", "next target"),
    ("*", "F9", "new scene (next seed)", "new scene"),
    ("", "F11", "key map: print, show / hide", "hide these keys"),
    ("", "F10", "quit (or close the window)", "quit"),
)


def keymap_text(table: Sequence[tuple[str, str, str, str]] = KEY_TABLE) -> str:
    """The key map ``table`` (rows as ``KEY_TABLE``'s) as a table, with the press semantics, for
    a terminal."""
    rows = [("keypad", "keyboard", "action"), *(row[:3] for row in table)]
    lines = [f"{a:<9}{b:<20}{c}" for a, b, c in rows]
    lines.append("A direction press holds it until 5, another direction, or the same key again.")
    lines.append("The viewer's Backspace (reset) restarts the trial.")
    return "\n".join(lines)


def overlay_columns(table: Sequence[tuple[str, str, str, str]] = KEY_TABLE) -> tuple[str, str]:
    """The key map ``table`` as the viewer's two overlay columns (keys, action)."""
    keys = [a if b in ("", a) else b if not a else f"{a}, {b}" for a, b, _, _ in table]
    return "\n".join(keys), "\n".join(row[3] for row in table)


class HeldKeys:
    """The keys an operator holds, built from presses alone (no repeat, no release events):
    ``press`` a binding, ``take`` the ``KeyInput`` of a control step (close / open only once)."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Nothing held (a new trial)."""
        self.key, self.turn = STOP, 0
        self._close = self._open = False

    def press(self, binding: Binding) -> None:
        """Apply one press; bindings other than motion and fingers are ignored here."""
        a = binding.action
        if a is Action.MOVE:
            if binding.digit == STOP:
                self.key, self.turn = STOP, 0
            else:
                assert binding.digit in DIRECTIONS, binding
                self.key = STOP if binding.digit == self.key else binding.digit
        elif a in (Action.TURN_CCW, Action.TURN_CW):
            turn = 1 if a is Action.TURN_CCW else -1
            self.turn = 0 if turn == self.turn else turn
        elif a is Action.CLOSE:
            self._close, self._open = True, False
        elif a is Action.OPEN:
            self._open, self._close = True, False

    def take(self) -> KeyInput:
        """This control step's keys; a pending close or open is consumed."""
        keys = KeyInput(self.key, self.turn, self._close, self._open)
        self._close = self._open = False
        return keys


class TeleopTrial(TrialStepper):
    """One teleoperated trial on ``setup`` in ``data`` (reset in place to the settled scene: the
    viewer holds it), ``TrialStepper``'s phases stepped to a clock. ``assist_mode`` acts while
    ``assisted``, otherwise manual; ``set_assisted`` switches mid-reach."""

    def __init__(
        self,
        setup: TrialSetup,
        data: mujoco.MjData,
        assist_mode: Mode,
        *,
        assisted: bool,
        timeout_s: float | None = None,
    ) -> None:
        scene = setup.scene
        mujoco.mj_resetData(scene.model, data)
        data.qpos[:], data.qvel[:], data.ctrl[:] = scene.qpos, scene.qvel, scene.ctrl
        mujoco.mj_forward(scene.model, data)
        self._assistants = {True: setup.plan.assistant(assist_mode), False: setup.plan.assistant(Mode.MANUAL)}
        self.assisted = self.ever_assisted = assisted
        super().__init__(setup, data, self._assistants[assisted])
        self.steps = 0  # physics steps
        self.timeout_s, self.timed_out = check_timeout(timeout_s), False
        self.assistant.reset(self.grip.tcp_pose(data), self.grip.aperture(data))

    @property
    def assistant(self) -> Assistant:
        return self._assistants[self.assisted]

    @property
    def time_s(self) -> float:
        return self.steps * self.model.opt.timestep

    @property
    def over(self) -> bool:
        """Whether the trial has ended: judged and observed, or out of time."""
        return self.finished or self.timed_out

    def set_assisted(self, on: bool) -> None:
        """Assistance on (``assist_mode``) or off (manual) from the next control step; the switch
        is an ``assist_on`` / ``assist_off`` event (the steps' modes record it too)."""
        if on != self.assisted:
            self.assisted = on
            self.ever_assisted |= on
            self.assistant.reset(self.grip.tcp_pose(self.data), self.grip.aperture(self.data))
            record_toggle(self, on)

    def abandon(self, reason: str) -> None:
        """The person gave the trial up (``ABANDON_REASONS``): an ``abandoned`` event, unless the
        trial already ended (a verdict, or out of time) or never took a step."""
        record_abandon(self, reason)

    def advance(self, until_s: float, keys: Callable[[], KeyInput], on_tick: Callable[[dict], None]) -> None:
        """Step the physics to ``until_s`` (trial time), a control step every ``n_sub`` steps
        with the ``keys`` then held; ``on_tick`` gets each control step's record."""
        ts = self.model.opt.timestep
        while (self.steps + 1) * ts <= until_s + 1e-9:
            if self.steps % self.n_sub == 0:
                record = self._tick(keys())
                if record is not None:
                    on_tick(record)
            self.step_physics(1)
            self.steps += 1
        check_health(self.model, self.data)

    def _tick(self, keys: KeyInput) -> dict | None:
        """One control step and its state-log record; None once the verdict is in."""
        if self.over or check_time(self, self.ticks * self.dt):
            return None
        t = self.ticks * self.dt
        tcp, aperture = self.grip.tcp_pose(self.data), self.grip.aperture(self.data)
        n_events = len(self.rec.events)
        reaching = self.phase == "reach"
        recorded = self.tick(keys)
        key, turn = (keys.key, keys.turn) if reaching and recorded else (STOP, 0)
        return self._record(t, tcp, aperture, key, turn, self.user, self.rec.events[n_events:])

    def _record(
        self,
        t: float,
        tcp: FloatArray,
        aperture: float,
        key: int,
        turn: int,
        user: FloatArray,
        events: list[Event],
    ) -> dict[str, object]:
        return {
            "t": round(float(t), 6),
            "phase": self.phase,
            "tcp": [float(v) for v in tcp],
            "aperture": float(aperture),
            "key": int(key),
            "turn": int(turn),
            "velocity": [float(v) for v in user],
            "mode": self.assistant.mode.value,
            "selected": int(self.selected),
            "weight": float(self.weight),
            "events": [e.kind for e in events],
        }

    def snapshot(self) -> dict:
        """The current state as a record (no step taken)."""
        tcp, aperture = self.grip.tcp_pose(self.data), self.grip.aperture(self.data)
        return self._record(self.time_s, tcp, aperture, STOP, 0, self.user, [])

    def log(self) -> TrialLog | None:
        """The trial's log (None if no control step was taken)."""
        if not self.rec.time:
            return None
        mode = self._assistants[True].mode if self.ever_assisted else Mode.MANUAL
        return self.trial_log(mode, OPERATOR, math.nan if self.timeout_s is None else self.timeout_s)


class _Teleoperated(Protocol):
    """What the helpers below read of either world's teleop trial."""

    rec: Recorder
    ticks: int
    dt: float
    timeout_s: float | None
    timed_out: bool
    user: FloatArray
    ctrl: FloatArray

    @property
    def assistant(self) -> Any: ...

    @property
    def phase(self) -> Phase: ...

    @property
    def verdict(self) -> Verdict | None: ...

    def timeout(self, timeout_s: float) -> None: ...


def check_timeout(timeout_s: float | None) -> float | None:
    """A teleop trial's reach time limit: None (none) or a number of seconds in (0, 600]."""
    if timeout_s is None:
        return None
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, int | float):
        raise InvalidTypeError(f"timeout_s must be a number of seconds or None; got {timeout_s!r}")
    if not (math.isfinite(timeout_s) and 0.0 < timeout_s <= 600.0):
        raise InvalidArgumentError(f"timeout_s must be in (0, 600] s; got {timeout_s}")
    return float(timeout_s)


def check_time(trial: _Teleoperated, t: float) -> bool:
    """Whether the reach ran out of time at ``t`` (s): then a ``timeout`` event, the hand stopped,
    and the trial is over (True)."""
    if trial.timeout_s is None or trial.phase != "reach" or t < trial.timeout_s - 1e-9:
        return False
    trial.timeout(trial.timeout_s)
    trial.timed_out = True
    trial.user = np.zeros_like(trial.user)
    trial.ctrl[: len(trial.user)] = 0.0  # the translational velocity: the hand stops where it is
    return True


def record_toggle(trial: _Teleoperated, on: bool) -> None:
    mode = trial.assistant.mode.value
    trial.rec.event(trial.ticks * trial.dt, "assist_on" if on else "assist_off", mode)


def record_abandon(trial: _Teleoperated, reason: str) -> None:
    if reason not in ABANDON_REASONS:
        raise InvalidArgumentError(f"unknown reason {reason!r}; choose one of {list(ABANDON_REASONS)}")
    given_up = any(e.kind == "abandoned" for e in trial.rec.events)
    if trial.verdict is None and not trial.timed_out and trial.rec.time and not given_up:
        trial.rec.event(trial.ticks * trial.dt, "abandoned", reason)
