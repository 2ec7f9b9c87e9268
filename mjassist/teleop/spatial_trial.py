"""The viewer-free half of teleoperation in the spatial world: the 3D key map, what a press does,
and the trial (the planar ``teleop.trial``'s parts, on ``spatial_keys`` and ``SpatialTrialStepper``).

Keys (``SPATIAL_KEY_TABLE``; ``spatial_keymap_text()`` prints it). The motion keys are the planar
ones, laid in the horizontal plane as ``spatial_keys`` lays them (the keypad seen from above the
table, the user facing +y: 8 away, 2 toward the user, 4 left, 6 right, 7 9 1 3 the diagonals), with
the same fallbacks on the navigation cluster (arrows, Home PgUp End PgDn, Space = 5). ``+`` moves up
and ``-`` down: keypad Add / Subtract, or ``=`` / ``-`` on the main keyboard (where the planar map
turns). ``0`` / Insert close the fingers, ``.`` / Delete open them, and the session's commands are
the planar ones: Enter assistance on / off, ``/`` or F8 the next target, ``*`` or F9 a new scene,
F11 the key map, F10 quit, the viewer's Backspace (reset) restarts the trial.

Turning (manual mode), about world x, y and z (``SpatialKeyInput.turn``): roll ``7`` + / ``6`` -,
pitch ``9`` + / ``8`` -, both on the main keyboard's digit row, and yaw Pause + / Scroll Lock -
(above the navigation cluster); in each pair the right-hand key turns positively. Why these: in
passive mode the MuJoCo viewer binds every letter (visualisation and rendering flags), the digits
0-5 (geom groups; with Shift site groups), ``, ' ; ` \\ /`` (flags), ``[ ]`` (cameras), Tab,
Esc, Backspace, F1-F7 and Page Up (the selected body's parent), and the planar session holds
F8-F11. The viewer's ``key_callback`` reports a keycode alone (no modifiers, no release), so a
key "with a modifier" cannot be told from the key itself; main-row 6-9, Pause, Scroll Lock (and
F12) are what is left that every full keyboard has. ``SPATIAL_BINDINGS`` / ``SPATIAL_KEYMAP`` are
the GLFW keycodes.

Press semantics (``SpatialHeldKeys``; the viewer reports presses only): a direction press holds
that direction until 5, another direction, or the same key again (which stops it); ``+`` / ``-``
hold the vertical the same way, independently of the direction (another direction keeps it; the
other of the two reverses it); each turn key holds its axis' turn the same way, each axis on its
own; 5 stops everything (direction, vertical and turns); ``0`` and ``.`` act once.

The trial (``SpatialTeleopTrial``): ``run_spatial_trial``'s phases stepped to a clock by whoever
holds the keys, step for step as ``run_spatial_trial`` steps them (the targets applied once per
control step for the whole step, as ``SpatialTrialStepper.step_physics`` does, then the physics
one step at a time so that the viewer can follow), logged into a ``TrialLog``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import mujoco

from mjassist.arrays import FloatArray
from mjassist.assistance.spatial_assist import SpatialAssistant
from mjassist.experiment.operators import STOP
from mjassist.experiment.phases import Phase
from mjassist.experiment.spatial_keys import HORIZONTAL, SpatialKeyInput
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.spatial_trial import SpatialTrialStepper
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.names import Mode
from mjassist.scene.physics import check_health
from mjassist.scene.spatial_scene import SpatialScene
from mjassist.teleop.trial import (
    _NAV_DIGITS,
    OPERATOR,
    Action,
    check_time,
    check_timeout,
    keymap_text,
    overlay_columns,
    record_abandon,
    record_toggle,
)


class SpatialAction(StrEnum):
    """What the spatial map adds to the planar ``Action``s (which it uses for the rest)."""

    VERTICAL = "vertical"  # + (sign +1) or - (sign -1)
    TURN = "turn"  # a turn key: its axis (0 roll, 1 pitch, 2 yaw) and sign


@dataclass(frozen=True)
class SpatialBinding:
    """A key: GLFW ``keycode``, its ``name`` (as xdotool spells it), the ``action``; for
    ``MOVE`` the keypad ``digit``, for ``VERTICAL`` the ``sign``, for ``TURN`` the ``axis`` (0, 1,
    2: about world x, y, z) and the ``sign``."""

    keycode: int
    name: str
    action: Action | SpatialAction
    digit: int = STOP
    axis: int = -1
    sign: int = 0


def _keypad_digit(d: int) -> SpatialBinding:
    return SpatialBinding(320 + d, f"KP_{d}", Action.MOVE, d)


def _turn(keycode: int, name: str, axis: int, sign: int) -> SpatialBinding:
    return SpatialBinding(keycode, name, SpatialAction.TURN, axis=axis, sign=sign)


# GLFW keycodes: as ``teleop.trial``'s, and the main row's digits are their ASCII codes (6..9 =
# 54..57), SCROLL_LOCK 281, PAUSE 284.
SPATIAL_BINDINGS: tuple[SpatialBinding, ...] = (
    *(_keypad_digit(d) for d in range(1, 10)),
    *(SpatialBinding(code, name, Action.MOVE, d) for name, (code, d) in _NAV_DIGITS.items()),
    SpatialBinding(334, "KP_Add", SpatialAction.VERTICAL, sign=1),
    SpatialBinding(61, "equal", SpatialAction.VERTICAL, sign=1),
    SpatialBinding(333, "KP_Subtract", SpatialAction.VERTICAL, sign=-1),
    SpatialBinding(45, "minus", SpatialAction.VERTICAL, sign=-1),
    _turn(55, "7", 0, 1),
    _turn(54, "6", 0, -1),
    _turn(57, "9", 1, 1),
    _turn(56, "8", 1, -1),
    _turn(284, "Pause", 2, 1),
    _turn(281, "Scroll_Lock", 2, -1),
    SpatialBinding(320, "KP_0", Action.CLOSE),
    SpatialBinding(260, "Insert", Action.CLOSE),
    SpatialBinding(330, "KP_Decimal", Action.OPEN),
    SpatialBinding(261, "Delete", Action.OPEN),
    SpatialBinding(335, "KP_Enter", Action.ASSIST),
    SpatialBinding(257, "Return", Action.ASSIST),
    SpatialBinding(331, "KP_Divide", Action.TARGET),
    SpatialBinding(297, "F8", Action.TARGET),
    SpatialBinding(332, "KP_Multiply", Action.SCENE),
    SpatialBinding(298, "F9", Action.SCENE),
    SpatialBinding(300, "F11", Action.HELP),
    SpatialBinding(299, "F10", Action.QUIT),
)
SPATIAL_KEYMAP: dict[int, SpatialBinding] = {b.keycode: b for b in SPATIAL_BINDINGS}

SPATIAL_KEY_TABLE = (  # (keypad, keyboard, action, the action in the viewer's overlay)
    ("8 2 4 6", "arrows", "move away / toward you / left / right (0.1 m/s)", "move"),
    ("7 9 1 3", "Home PgUp End PgDn", "move diagonally", "diagonals"),
    ("+ -", "= -", "move up / down (alone or with a direction)", "up / down"),
    ("5", "Space", "stop (vertical and turns too)", "stop"),
    ("", "7 6 (digit row)", "roll + / - about x (manual mode)", "roll + / - (manual)"),
    ("", "9 8 (digit row)", "pitch + / - about y (manual mode)", "pitch + / - (manual)"),
    ("", "Pause ScrLk", "yaw + / - about z (manual mode)", "yaw + / - (manual)"),
    ("0 .", "Ins Del", "close / open the fingers (manual mode)", "close / open (manual)"),
    ("Enter", "Enter", "assistance on / off", "assistance on / off"),
    ("/", "F8", "next target (the trial restarts)", "next target"),
    ("*", "F9", "new scene (next seed)", "new scene"),
    ("", "F11", "key map: print, show / hide", "hide these keys"),
    ("", "F10", "quit (or close the window)", "quit"),
)


def spatial_keymap_text() -> str:
    """The spatial key map as a table, with the press semantics, for a terminal."""
    return (
        keymap_text(SPATIAL_KEY_TABLE)
        + "\n+ / - and each turn key hold the same way, each on its own; 5 stops them all."
    )


def spatial_overlay_columns() -> tuple[str, str]:
    """The spatial key map as the viewer's two overlay columns (keys, action)."""
    return overlay_columns(SPATIAL_KEY_TABLE)


class SpatialHeldKeys:
    """The keys an operator holds, built from presses alone (no repeat, no release events):
    ``press`` a binding, ``take`` the ``SpatialKeyInput`` of a control step (close / open once)."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Nothing held (a new trial)."""
        self.key, self.vertical = STOP, 0
        self.turn = [0, 0, 0]
        self._close = self._open = False

    def press(self, binding: SpatialBinding) -> None:
        """Apply one press; the session's commands are ignored here."""
        a = binding.action
        if a is Action.MOVE:
            if binding.digit == STOP:
                self.key, self.vertical, self.turn = STOP, 0, [0, 0, 0]
            else:
                assert binding.digit in HORIZONTAL, binding
                self.key = STOP if binding.digit == self.key else binding.digit
        elif a is SpatialAction.VERTICAL:
            self.vertical = 0 if binding.sign == self.vertical else binding.sign
        elif a is SpatialAction.TURN:
            held = self.turn[binding.axis]
            self.turn[binding.axis] = 0 if binding.sign == held else binding.sign
        elif a is Action.CLOSE:
            self._close, self._open = True, False
        elif a is Action.OPEN:
            self._open, self._close = True, False

    def take(self) -> SpatialKeyInput:
        """This control step's keys; a pending close or open is consumed."""
        roll, pitch, yaw = self.turn
        keys = SpatialKeyInput(self.key, self.vertical, (roll, pitch, yaw), self._close, self._open)
        self._close = self._open = False
        return keys


class SpatialTeleopTrial(SpatialTrialStepper):
    """One teleoperated spatial trial on ``setup`` in ``data`` (reset in place to the settled
    scene: the viewer holds it), ``SpatialTrialStepper``'s phases stepped to a clock.
    ``assist_mode`` acts while ``assisted``, otherwise manual; ``set_assisted`` switches mid-reach."""

    def __init__(
        self,
        setup: SpatialTrialSetup,
        data: mujoco.MjData,
        assist_mode: Mode,
        *,
        assisted: bool,
        timeout_s: float | None = None,
    ) -> None:
        scene: SpatialScene = setup.scene  # type: ignore[assignment]  # a SpatialTrialSetup's
        mujoco.mj_resetData(scene.model, data)  # then as ``SpatialScene.new_data``
        data.qpos[:], data.qvel[:], data.ctrl[:] = scene.qpos, scene.qvel, scene.ctrl
        data.mocap_pos[:], data.mocap_quat[:] = scene.mocap_pos, scene.mocap_quat
        mujoco.mj_forward(scene.model, data)
        self._assistants: dict[bool, SpatialAssistant] = {
            True: setup.plan.assistant(assist_mode),  # type: ignore[dict-item]  # a spatial plan's
            False: setup.plan.assistant(Mode.MANUAL),  # type: ignore[dict-item]
        }
        self.assisted = self.ever_assisted = assisted
        super().__init__(setup, data, self._assistants[assisted])
        self.steps = 0  # physics steps
        self.timeout_s, self.timed_out = check_timeout(timeout_s), False
        self.assistant.reset(self.grip.tcp_pose(data), self.grip.aperture(data))

    @property
    def time_s(self) -> float:
        return self.steps * self.model.opt.timestep

    @property
    def over(self) -> bool:
        """Whether the trial has ended: judged and observed, or out of time."""
        return self.finished or self.timed_out

    def set_assisted(self, on: bool) -> None:
        """As ``TeleopTrial.set_assisted``."""
        if on != self.assisted:
            self.assisted = on
            self.ever_assisted |= on
            self.assistant = self._assistants[on]
            self.assistant.reset(self.grip.tcp_pose(self.data), self.grip.aperture(self.data))
            record_toggle(self, on)

    def abandon(self, reason: str) -> None:
        """As ``TeleopTrial.abandon``."""
        record_abandon(self, reason)

    def advance(
        self, until_s: float, keys: Callable[[], SpatialKeyInput], on_tick: Callable[[dict], None]
    ) -> None:
        """Step the physics to ``until_s`` (trial time), a control step every ``n_sub`` steps
        with the ``keys`` then held; ``on_tick`` gets each control step's record."""
        ts = self.model.opt.timestep
        while (self.steps + 1) * ts <= until_s + 1e-9:
            if self.steps % self.n_sub == 0:
                record = self._tick(keys())
                if record is not None:
                    on_tick(record)
                # The targets for the whole control step, as ``step_physics(n_sub)`` sets them.
                self.apply_targets(self.n_sub * ts)
            mujoco.mj_step(self.model, self.data)
            self.steps += 1
        check_health(self.model, self.data)

    def _tick(self, keys: SpatialKeyInput) -> dict | None:
        """One control step and its state-log record; None once the verdict is in."""
        if self.over or check_time(self, self.ticks * self.dt):
            return None
        t = self.ticks * self.dt
        tcp, aperture = self.grip.tcp_pose(self.data), self.grip.aperture(self.data)
        n_events = len(self.rec.events)
        reaching = self.phase is Phase.REACH
        recorded = self.tick(keys)
        held = keys if reaching and recorded else SpatialKeyInput()
        return self._record(t, tcp, aperture, held, self.user, self.rec.events[n_events:])

    def _record(
        self,
        t: float,
        tcp: FloatArray,
        aperture: float,
        keys: SpatialKeyInput,
        user: FloatArray,
        events: list[Event],
    ) -> dict[str, object]:
        return {
            "t": round(float(t), 6),
            "phase": self.phase,
            "tcp": [float(v) for v in tcp],  # (x, y, z, qw, qx, qy, qz)
            "aperture": float(aperture),
            "key": int(keys.key),  # the direction digit (5 = none)
            "vertical": int(keys.vertical),
            "code": int(keys.code),  # as the trial log holds it (``SpatialKeyInput.code``)
            "turn": [int(v) for v in keys.turn],  # (roll, pitch, yaw)
            "velocity": [float(v) for v in user],
            "mode": self.assistant.mode.value,
            "selected": int(self.selected),
            "weight": float(self.weight),
            "events": [e.kind for e in events],
        }

    def snapshot(self) -> dict:
        """The current state as a record (no step taken)."""
        tcp, aperture = self.grip.tcp_pose(self.data), self.grip.aperture(self.data)
        return self._record(self.time_s, tcp, aperture, SpatialKeyInput(), self.user, [])

    def log(self) -> TrialLog | None:
        """The trial's log (None if no control step was taken)."""
        if not self.rec.time:
            return None
        mode = self._assistants[True].mode if self.ever_assisted else Mode.MANUAL
        return self.trial_log(mode, OPERATOR, math.nan if self.timeout_s is None else self.timeout_s)
