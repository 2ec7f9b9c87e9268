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

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import mujoco
import numpy as np

from mjassist.assist import Assistant, Mode, UserInput
from mjassist.gripper import FINGERTIP_GEOMS
from mjassist.operators import DIRECTIONS, KEYPAD_TURN_RAD_S, STOP, KeyInput
from mjassist.physics import check_health
from mjassist.trial import (
    HOLD_S,
    LIFT_M,
    LIFT_SPEED_M_S,
    MIN_RISE,
    SETTLE_GRIP_S,
    TrialSetup,
    _both_tips_on,
    _Recorder,
)
from mjassist.trial_log import TrialLog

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


def keymap_text() -> str:
    """The key map as a table, with the press semantics, for a terminal."""
    rows = [("keypad", "keyboard", "action"), *(row[:3] for row in KEY_TABLE)]
    lines = [f"{a:<9}{b:<20}{c}" for a, b, c in rows]
    lines.append("A direction press holds it until 5, another direction, or the same key again.")
    lines.append("The viewer's Backspace (reset) restarts the trial.")
    return "\n".join(lines)


def overlay_columns() -> tuple[str, str]:
    """The key map as the viewer's two overlay columns (keys, action)."""
    keys = [a if b in ("", a) else b if not a else f"{a}, {b}" for a, b, _, _ in KEY_TABLE]
    return "\n".join(keys), "\n".join(row[3] for row in KEY_TABLE)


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


class TeleopTrial:
    """One teleoperated trial on ``setup`` in ``data`` (reset in place to the settled scene: the
    viewer holds it), run_trial's phases stepped to a clock. ``assist_mode`` acts while
    ``assisted``, otherwise manual; ``set_assisted`` switches mid-reach."""

    def __init__(self, setup: TrialSetup, data: mujoco.MjData, assist_mode: Mode, *, assisted: bool) -> None:
        scene, self.setup, self.data = setup.scene, setup, data
        self.model, self.grip = scene.model, scene.gripper
        mujoco.mj_resetData(self.model, data)
        data.qpos[:], data.qvel[:], data.ctrl[:] = scene.qpos, scene.qvel, scene.ctrl
        mujoco.mj_forward(self.model, data)
        self.dt = setup.plan.bank.dt_s
        self.n_sub = max(1, round(self.dt / self.model.opt.timestep))
        self._assistants = {True: setup.plan.assistant(assist_mode), False: setup.plan.assistant(Mode.MANUAL)}
        self.assisted = self.ever_assisted = assisted
        self.assistant.reset(self.grip.tcp_pose(data), self.grip.aperture(data))
        self._tips = [self.model.geom(n).id for n in FINGERTIP_GEOMS]
        self._target_geoms = set(scene.objects[setup.target_object].geom_ids)
        self._body = scene.objects[setup.target_object].body_id
        self.rec = _Recorder()
        self.steps, self.phase, self.verdict = 0, "reach", ""
        self.selected, self.weight, self.user = -1, 0.0, np.zeros(2)
        self._ctrl = data.ctrl[self.grip.actuator_ids].copy()
        self._t_closed = self._z0 = self._z_closed = 0.0
        self._t_lifted: float | None = None

    @property
    def assistant(self) -> Assistant:
        return self._assistants[self.assisted]

    @property
    def time_s(self) -> float:
        return self.steps * self.model.opt.timestep

    def set_assisted(self, on: bool) -> None:
        if on != self.assisted:
            self.assisted = on
            self.ever_assisted |= on
            self.assistant.reset(self.grip.tcp_pose(self.data), self.grip.aperture(self.data))

    def was_reset(self) -> bool:
        """Whether someone else (the viewer's reset) set the clock of ``data`` back."""
        return self.data.time < self.time_s - 0.5 * self.model.opt.timestep

    def advance(self, until_s: float, keys: Callable[[], KeyInput], on_tick: Callable[[dict], None]) -> None:
        """Step the physics to ``until_s`` (trial time), a control step every ``n_sub`` steps
        with the ``keys`` then held; ``on_tick`` gets each control step's record."""
        ts = self.model.opt.timestep
        while (self.steps + 1) * ts <= until_s + 1e-9:
            if self.steps % self.n_sub == 0:
                record = self._tick(keys())
                if record is not None:
                    on_tick(record)
            self.data.ctrl[self.grip.actuator_ids] = self._ctrl
            mujoco.mj_step(self.model, self.data)
            self.steps += 1
        check_health(self.model, self.data)

    def _tick(self, keys: KeyInput) -> dict | None:
        """One control step (``run_trial``'s loop body); None once the verdict is in."""
        if self.phase == "done":
            return None
        t, rec, data = (self.steps // self.n_sub) * self.dt, self.rec, self.data
        tcp, aperture = self.grip.tcp_pose(data), self.grip.aperture(data)
        n_events, key, turn, user = len(rec.events), STOP, 0, np.zeros(2)
        if self.phase == "reach":
            key, turn, user = keys.key, keys.turn, keys.velocity
            rate = turn * KEYPAD_TURN_RAD_S
            command, info = self.assistant.step(tcp, UserInput(user, rate, keys.close, keys.open))
            for e in info.events:
                rec.event(t, e)
            ctrl = command.ctrl
            self.selected, self.weight = info.selected, info.weight
            rec.step_info(info.selected, info.weight, info.costs, info.belief)
            if command.closing:
                self.phase, self._t_closed, self._z_closed = "grip", t, float(tcp[1])
        else:
            ctrl = self._ctrl.copy()
            ctrl[:2] = 0.0
            if self.phase == "grip" and t - self._t_closed >= SETTLE_GRIP_S:
                self.phase, self._z0 = "lift", float(data.xpos[self._body, 2])
                if _both_tips_on(data, self._tips, self._target_geoms):
                    rec.event(t, "contact", "both fingertips on the target")
            if self.phase == "lift":
                ctrl[1] = LIFT_SPEED_M_S if tcp[1] < self._z_closed + LIFT_M else 0.0
                if ctrl[1] == 0.0 and self._t_lifted is None:
                    self._t_lifted = t
                if self._t_lifted is not None and t - self._t_lifted >= HOLD_S:
                    self._judge()
                    return self._record(t, tcp, aperture, STOP, 0, user, rec.events[n_events:])
            self.weight = 0.0
            rec.step_info(rec.selected[-1], 0.0, rec.costs[-1], rec.belief[-1])
        rec.step(t, data.qpos, tcp, aperture, key, user, ctrl)
        self._ctrl, self.user = ctrl, user
        return self._record(t, tcp, aperture, key, turn, user, rec.events[n_events:])

    def _judge(self) -> None:
        rise = float(self.data.xpos[self._body, 2]) - self._z0
        held = _both_tips_on(self.data, self._tips, self._target_geoms)
        t_end = self.rec.time[-1]
        if held and rise >= MIN_RISE * LIFT_M:
            self.rec.event(t_end, "grasp", f"target rose {rise * 1e3:.1f} mm")
            self.rec.event(t_end, "success")
            self.verdict = "success"
        else:
            self.rec.event(t_end, "grasp", f"failed: target rose {rise * 1e3:.1f} mm, held {held}")
            self.verdict = "failed"
        self.phase, self.user = "done", np.zeros(2)
        self._ctrl[:2] = 0.0

    def _record(self, t, tcp, aperture, key, turn, user, events) -> dict:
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
        return self.rec.log(self.setup, mode, OPERATOR, self.dt, len(self.setup.plan.bank))
