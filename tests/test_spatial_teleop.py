"""Spatial teleoperation: the 3D key map and press semantics, the teleop trial stepped exactly like
run_spatial_trial from the same keys, and the viewer under Xvfb driven by xdotool key presses
(``test_teleop``'s fixtures and helpers)."""

from __future__ import annotations

import functools

import imageio_ffmpeg
import numpy as np
import pytest
import test_teleop as planar

from mjassist.experiment.phases import Phase
from mjassist.experiment.spatial_keys import (
    SpatialKeyInput,
    SpatialObservation,
    SpatialOperator,
)
from mjassist.experiment.spatial_operators import SpatialScriptedOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.spatial_trial import run_spatial_trial
from mjassist.geometry import se3
from mjassist.names import Mode
from mjassist.teleop.session import NoDisplayError
from mjassist.teleop.spatial_session import run_spatial_teleop
from mjassist.teleop.spatial_trial import (
    SPATIAL_BINDINGS,
    SPATIAL_KEY_TABLE,
    SPATIAL_KEYMAP,
    Action,
    SpatialAction,
    SpatialHeldKeys,
    SpatialTeleopTrial,
    spatial_keymap_text,
)

SEED = 1  # a development seed (as test_spatial_trials')
BY_NAME = {b.name: b for b in SPATIAL_BINDINGS}
x_display, session_factory = planar.x_display, planar.session_factory  # the Xvfb fixtures


@functools.cache
def setup1() -> SpatialTrialSetup:
    return SpatialTrialSetup.prepare(SEED)


def press(held: SpatialHeldKeys, *names: str) -> None:
    for name in names:
        held.press(BY_NAME[name])


# --- keys -------------------------------------------------------------------------------------

# Every binding and what it does: a direction digit, a vertical sign, a turn (axis, sign), or an action.
DOCUMENTED = {
    **{f"KP_{d}": ("move", d) for d in range(1, 10)},
    **{"Up": ("move", 8), "Down": ("move", 2), "Left": ("move", 4), "Right": ("move", 6)},
    **{"Home": ("move", 7), "Prior": ("move", 9), "End": ("move", 1), "Next": ("move", 3)},
    "space": ("move", 5),
    **{"KP_Add": ("vertical", 1), "equal": ("vertical", 1)},
    **{"KP_Subtract": ("vertical", -1), "minus": ("vertical", -1)},
    **{"7": ("turn", 0, 1), "6": ("turn", 0, -1), "9": ("turn", 1, 1), "8": ("turn", 1, -1)},
    **{"Pause": ("turn", 2, 1), "Scroll_Lock": ("turn", 2, -1)},
    **{"KP_0": ("close",), "Insert": ("close",), "KP_Decimal": ("open",), "Delete": ("open",)},
    **{"KP_Enter": ("assist",), "Return": ("assist",), "KP_Divide": ("target",), "F8": ("target",)},
    **{"KP_Multiply": ("scene",), "F9": ("scene",), "F11": ("help",), "F10": ("quit",)},
}


def test_every_binding_does_what_the_key_table_says_and_no_letter_is_bound() -> None:
    assert len(SPATIAL_KEYMAP) == len(SPATIAL_BINDINGS)
    assert set(BY_NAME) == set(DOCUMENTED)
    letters = set(range(ord("A"), ord("Z") + 1))  # every letter toggles a viewer flag
    # Esc, Tab, Backspace (reset), F1-F7, [ ], the geom-group digits 0-5 and flag punctuation.
    viewer = {256, 258, 259, *range(290, 297), ord("["), ord("]"), *range(ord("0"), ord("6"))}
    viewer |= {ord(c) for c in ",';`\\/"}
    assert not (set(SPATIAL_KEYMAP) & (letters | viewer))
    for name, doc in DOCUMENTED.items():
        b, held = BY_NAME[name], SpatialHeldKeys()
        press(held, "KP_4", "KP_Subtract", "6")  # something held: 5 must clear it all
        before = held.take()
        held.press(b)
        keys = held.take()
        if doc[0] == "move":
            assert b.action is Action.MOVE and b.digit == doc[1]
            if doc[1] == 5:
                assert keys == SpatialKeyInput()
            else:
                key = 5 if doc[1] == before.key else doc[1]  # the held direction again stops it
                assert (keys.key, keys.vertical, keys.turn) == (key, -1, (-1, 0, 0))
        elif doc[0] == "vertical":
            assert b.action is SpatialAction.VERTICAL and keys.vertical == (0 if doc[1] == -1 else 1)
            assert (keys.key, keys.turn) == (before.key, before.turn)
        elif doc[0] == "turn":
            assert b.action is SpatialAction.TURN and (b.axis, b.sign) == doc[1:]
            turn = [-1, 0, 0]
            turn[doc[1]] = 0 if turn[doc[1]] == doc[2] else doc[2]
            assert keys.turn == tuple(turn) and (keys.key, keys.vertical) == (4, -1)
        elif doc[0] in ("close", "open"):
            assert b.action is Action(doc[0]) and getattr(keys, doc[0])
        else:
            assert b.action is Action(doc[0]) and keys == before  # a session command: no keys
    assert {b.action for b in SPATIAL_BINDINGS} == (set(Action) - {Action.TURN_CCW, Action.TURN_CW}) | set(
        SpatialAction
    )
    text = spatial_keymap_text()
    assert all(row[2] in text for row in SPATIAL_KEY_TABLE)


def test_the_vertical_is_held_independently_of_the_direction() -> None:
    held = SpatialHeldKeys()
    assert held.take() == SpatialKeyInput()
    press(held, "KP_6")
    assert [held.take().key for _ in range(3)] == [6, 6, 6]  # held without repeats
    press(held, "KP_Add")
    keys = held.take()
    assert (keys.key, keys.vertical) == (6, 1)
    assert np.allclose(keys.velocity, 0.1 * np.sqrt(0.5) * np.array([1.0, 0.0, 1.0]))  # 45 degrees up
    press(held, "Up")  # another direction replaces the direction, the vertical stays
    assert (held.take().key, held.take().vertical) == (8, 1)
    press(held, "KP_8")  # the same direction again stops it, the vertical still stays
    keys = held.take()
    assert (keys.key, keys.vertical) == (5, 1) and np.allclose(keys.velocity, [0.0, 0.0, 0.1])
    press(held, "minus")  # the other vertical key reverses, the same one stops
    assert held.take().vertical == -1
    press(held, "KP_Subtract")
    assert held.take() == SpatialKeyInput()
    press(held, "KP_3", "equal", "space")  # 5 stops both
    assert held.take() == SpatialKeyInput()


def test_turns_hold_per_axis_and_close_and_open_act_once() -> None:
    held = SpatialHeldKeys()
    press(held, "7", "Pause")
    assert held.take().turn == (1, 0, 1)
    press(held, "6", "9")  # roll reverses, pitch starts, yaw stays
    assert held.take().turn == (-1, 1, 1)
    press(held, "Scroll_Lock", "9", "KP_1")  # yaw reverses, pitch stops; a direction leaves turns
    keys = held.take()
    assert (keys.key, keys.turn) == (1, (-1, 0, -1))
    assert np.allclose(keys.turn_rad_s, [-1.0, 0.0, -1.0])
    press(held, "KP_5")
    assert held.take().turn == (0, 0, 0)
    press(held, "KP_0")
    assert held.take().close and not held.take().close
    press(held, "Insert", "Delete")  # the later press wins
    keys = held.take()
    assert keys.open and not keys.close and not held.take().open


# --- the trial, without a viewer --------------------------------------------------------------


class Recorder(SpatialOperator):
    """Wraps an operator and records the keys it pressed, one per control step of the reach."""

    def __init__(self, base: SpatialOperator) -> None:
        self.base, self.name, self.keys = base, base.name, list[SpatialKeyInput]()

    def reset(self, target) -> None:
        self.base.reset(target)

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        keys = self.base.act(obs)
        self.keys.append(keys)
        return keys


def presses_for(held: SpatialHeldKeys, want: SpatialKeyInput) -> list[str]:
    """The key presses that turn what ``held`` holds into ``want`` (by the press semantics)."""
    names: list[str] = []
    key, vertical, turn = held.key, held.vertical, list(held.turn)
    if want.key != key:
        names.append(f"KP_{want.key}")
        if want.key == 5:  # 5 stops everything
            vertical, turn = 0, [0, 0, 0]
    if want.vertical != vertical:  # the key of the wanted sign, or the held one's again to stop
        names.append("KP_Add" if (want.vertical or vertical) > 0 else "KP_Subtract")
    for axis, (pos, neg) in enumerate((("7", "6"), ("9", "8"), ("Pause", "Scroll_Lock"))):
        if want.turn[axis] != turn[axis]:
            names.append(pos if (want.turn[axis] or turn[axis]) > 0 else neg)
    names += ["KP_0"] * want.close + ["KP_Decimal"] * want.open
    return names


def drive(trial: SpatialTeleopTrial, recorded: list[SpatialKeyInput], until_s: float = 20.0) -> list[dict]:
    """Step ``trial`` with the ``recorded`` keys pressed on a ``SpatialHeldKeys`` (one step's keys
    per control step of the reach) until the verdict; the state-log records."""
    held, queue = SpatialHeldKeys(), list(recorded)

    def keys() -> SpatialKeyInput:
        if trial.phase is not Phase.REACH or not queue:
            return SpatialKeyInput()
        want = queue.pop(0)
        press(held, *presses_for(held, want))
        got = held.take()
        assert got == want
        return got

    records: list[dict] = []
    while not trial.finished and trial.time_s < until_s:
        trial.advance(trial.time_s + 0.25, keys, records.append)
    assert not queue, f"{len(queue)} recorded steps left over"
    return records


@pytest.mark.parametrize(
    ("mode", "robot"), [("bayes", "floating"), ("manual", "floating"), ("bayes", "jaco")]
)
def test_teleop_trial_steps_exactly_like_run_spatial_trial(mode: str, robot: str) -> None:
    setup = setup1() if robot == "floating" else SpatialTrialSetup.prepare(SEED, robot=robot)
    manual = mode == "manual"
    operator = Recorder(SpatialScriptedOperator(manual=manual))
    ref = run_spatial_trial(setup, mode, operator)
    assert operator.keys and (any(any(k.turn) for k in operator.keys) or not manual)
    assist = Mode.GREEDY if manual else Mode(mode)
    trial = SpatialTeleopTrial(setup, setup.scene.new_data(), assist, assisted=not manual)
    records = drive(trial, operator.keys)
    log = trial.log()
    assert log is not None and log.mode == mode and log.operator == "keyboard"
    np.testing.assert_array_equal(log.qpos, ref.qpos)
    np.testing.assert_array_equal(log.key, ref.key)
    np.testing.assert_array_equal(log.selected, ref.selected)
    assert log.events == ref.events and trial.verdict == "success"
    # Every step the log holds has its record, and so has the verdict (which holds no step).
    verdict = next(i for i, r in enumerate(records) if r["events"] == ["grasp", "success"])
    assert len(records) == len(log) + 1 and records[verdict]["phase"] == records[-1]["phase"] == "done"
    steps = records[:verdict] + records[verdict + 1 :]
    assert [r["t"] for r in steps] == pytest.approx(list(log.time_s))
    assert [r["code"] for r in steps] == list(log.key)


def test_assistance_switches_mid_reach_and_the_hand_follows_the_keys() -> None:
    setup = setup1()
    trial = SpatialTeleopTrial(setup, setup.scene.new_data(), Mode.BAYES, assisted=False)
    held = SpatialHeldKeys()
    press(held, "KP_4", "KP_Subtract")  # left and down
    records: list[dict] = []
    trial.advance(0.4, held.take, records.append)
    assert {r["mode"] for r in records} == {"manual"} and all(r["weight"] == 0.0 for r in records)
    first, last = np.array(records[0]["tcp"][:3]), np.array(records[-1]["tcp"][:3])
    assert last[0] < first[0] - 0.015 and last[2] < first[2] - 0.015 and abs(last[1] - first[1]) < 0.005
    trial.set_assisted(True)
    trial.advance(0.8, held.take, records.append)
    assert {r["mode"] for r in records[-5:]} == {"bayes"}
    log = trial.log()
    assert log is not None and log.mode == "bayes"  # assisted at some point: labelled by the mode


def test_without_a_display_spatial_teleop_says_so(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(NoDisplayError, match="display"):
        run_spatial_teleop(seed=SEED, n_objects=3)


# --- the viewer, under Xvfb -------------------------------------------------------------------


def test_spatial_keypad_session_in_the_viewer(x_display, tmp_path, session_factory) -> None:
    video = tmp_path / "s.mp4"
    args = ["--world", "spatial", "--mode", "manual", "--seed", str(SEED), "--objects", "8"]
    args += ["--video", str(video), "--width", "160", "--height", "120"]
    session = session_factory(x_display, args, tmp_path / "state.jsonl")
    session.key("KP_6", 12, key=6, vertical=0)  # right
    session.key("KP_Add", 10, key=6, vertical=1)  # right and up
    session.key("KP_6", 10, key=5, vertical=1)  # the same direction stops it; up stays held
    session.key("minus", 10, key=5, vertical=-1)  # down (the main keyboard's -)
    session.key("7", 8, key=5, vertical=-1, turn=[1, 0, 0])  # and roll + (the digit row's 7)
    session.key("space", 1, key=5, vertical=0, turn=[0, 0, 0])
    session.key("F10", 0)
    out, err = session.finish()
    assert session.proc.returncode == 0, err
    assert "Traceback" not in err
    rows = session.log.rows()

    def run(**where) -> np.ndarray:
        tcp = [r["tcp"] for r in rows if all(r[k] == v for k, v in where.items())]
        return np.array(tcp)

    right, diagonal = run(key=6, vertical=0), run(key=6, vertical=1)
    up, down = run(key=5, vertical=1), run(key=5, vertical=-1, turn=[0, 0, 0])
    assert right[-1, 0] - right[0, 0] > 0.025 and abs(right[-1, 2] - right[0, 2]) < 0.006  # 6: +x
    dx = diagonal[-1, :3] - diagonal[0, :3]
    assert dx[0] > 0.012 and dx[2] > 0.012  # 6 with +: up at 45 degrees
    assert up[-1, 2] - up[0, 2] > 0.02 and abs(up[-1, 0] - up[0, 0]) < 0.006  # +: z only
    assert down[-1, 2] - down[0, 2] < -0.02  # -: down
    assert all(abs(r["tcp"][1] - rows[0]["tcp"][1]) < 0.01 for r in rows)  # nothing pressed y
    rolled = run(turn=[1, 0, 0])
    assert len(rolled) >= 8
    err_rot = se3.quat_log(se3.quat_multiply(rolled[-1, 3:], se3.quat_conjugate(rolled[0, 3:])))
    assert err_rot[0] > 0.1 and abs(err_rot[2]) < 0.5 * err_rot[0]  # about +x, in the world
    assert all(r["mode"] == "manual" and r["selected"] == -1 for r in rows)
    assert rows[-1]["events"] == ["quit"] and rows[-1]["pressed"] == ["F10"]
    steps = [r["t"] for r in rows[:-1]]
    assert np.allclose(np.diff(steps), 0.04)  # one line per control step, none lost
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == len(steps)  # one frame per logged control step
    assert "1 trials; wrote" in out and str(video) in out


def test_the_arm_in_the_viewer_follows_the_keypad(x_display, tmp_path, session_factory) -> None:
    args = ["--world", "spatial", "--robot", "jaco", "--mode", "manual", "--seed", str(SEED)]
    session = session_factory(x_display, args, tmp_path / "state.jsonl")
    session.key("KP_6", 12, key=6, vertical=0)  # right
    session.key("KP_Add", 10, key=6, vertical=1)  # right and up
    session.key("F10", 0)
    _, err = session.finish()
    assert session.proc.returncode == 0, err
    assert "Traceback" not in err
    rows = session.log.rows()
    right = np.array([r["tcp"] for r in rows if r["key"] == 6 and r["vertical"] == 0])
    diagonal = np.array([r["tcp"] for r in rows if r["key"] == 6 and r["vertical"] == 1])
    assert right[-1, 0] - right[0, 0] > 0.025 and abs(right[-1, 2] - right[0, 2]) < 0.006
    dx = diagonal[-1, :3] - diagonal[0, :3]
    assert dx[0] > 0.012 and dx[2] > 0.012
    assert "unreachable" not in {e for r in rows for e in r["events"]}
    steps = [r["t"] for r in rows[:-1]]
    assert np.allclose(np.diff(steps), 0.04)
