"""Teleoperation: the key map and press semantics, the trial stepped like run_trial, and the
viewer itself under a real X server (Xvfb) driven by xdotool key presses."""

from __future__ import annotations

import functools
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import mjassist as mja
from mjassist.assistance.assist import Mode
from mjassist.experiment.operators import Observation
from mjassist.teleop.session import NoDisplayError, _next_target, run_teleop
from mjassist.teleop.trial import BINDINGS, KEY_TABLE, KEYMAP, Action, HeldKeys, TeleopTrial, keymap_text


@functools.cache
def setup2() -> mja.TrialSetup:
    return mja.TrialSetup.prepare(2, 6)


def press(held: HeldKeys, name: str) -> None:
    held.press(next(b for b in BINDINGS if b.name == name))


# --- keys -------------------------------------------------------------------------------------


def test_bindings_are_unique_and_leave_the_viewers_own_keys_alone() -> None:
    assert len(KEYMAP) == len(BINDINGS)
    letters = set(range(ord("A"), ord("Z") + 1))  # every letter toggles a viewer flag
    # Esc, Tab, Backspace (reset), F1-F7, [ ], the geom-group digits 0-5 and flag punctuation.
    viewer = {256, 258, 259, *range(290, 297), ord("["), ord("]"), *range(ord("0"), ord("6"))}
    viewer |= {ord(c) for c in ",';`\\/"}
    assert not (set(KEYMAP) & (letters | viewer))
    for digit in range(1, 10):  # the paper's keypad, and a fallback key for every digit
        keys = [b for b in BINDINGS if b.action is Action.MOVE and b.digit == digit]
        assert {b.name for b in keys} >= {f"KP_{digit}"} and len(keys) == 2
    assert {b.action for b in BINDINGS} == set(Action)
    text = keymap_text()
    assert all(row[2] in text for row in KEY_TABLE)


def test_a_direction_press_holds_until_five_another_direction_or_the_same_key() -> None:
    held = HeldKeys()
    assert held.take().key == 5
    press(held, "KP_6")
    assert [held.take().key for _ in range(3)] == [6, 6, 6]  # held without repeats
    press(held, "Up")  # another direction replaces it (the arrow stands for 8)
    assert held.take().key == 8
    press(held, "KP_8")  # the same key again stops
    assert held.take().key == 5
    press(held, "Home")
    press(held, "KP_Add")
    keys = held.take()
    assert (keys.key, keys.turn) == (7, 1)
    assert np.allclose(keys.velocity, 0.1 * np.sqrt(0.5) * np.array([-1.0, 1.0]))
    press(held, "minus")  # the other turn key reverses, the same one stops
    assert held.take().turn == -1
    press(held, "KP_Subtract")
    assert held.take().turn == 0
    press(held, "equal")
    press(held, "space")  # 5 stops everything
    keys = held.take()
    assert (keys.key, keys.turn) == (5, 0)


def test_close_and_open_act_once() -> None:
    held = HeldKeys()
    press(held, "KP_0")
    assert held.take().close and not held.take().close
    press(held, "Insert")
    press(held, "Delete")  # the later press wins
    keys = held.take()
    assert keys.open and not keys.close
    assert not held.take().open


# --- the trial, without a viewer --------------------------------------------------------------


def drive(trial: TeleopTrial, operator: mja.Operator, until_s: float = 20.0) -> list[dict]:
    """Step ``trial`` with ``operator`` at the keys until the verdict; the state-log records."""
    operator.reset(trial.setup.intended_pose)

    def keys() -> mja.KeyInput:
        t = (trial.steps // trial.n_sub) * trial.dt
        return operator.act(Observation(t, trial.grip.tcp_pose(trial.data), trial.grip.aperture(trial.data)))

    records: list[dict] = []
    while not trial.finished and trial.time_s < until_s:
        trial.advance(trial.time_s + 0.25, keys, records.append)
    return records


@pytest.mark.parametrize("mode", ["greedy", "manual"])
def test_teleop_trial_steps_exactly_like_run_trial(mode: str) -> None:
    setup = setup2()
    params = mja.ParticipantParams.draw(np.random.default_rng(0))
    manual = mode == "manual"
    ref = mja.run_trial(setup, mode, mja.SimulatedParticipant(params, 1, manual=manual))
    assist = Mode.BAYES if manual else Mode(mode)
    trial = TeleopTrial(setup, setup.scene.new_data(), assist, assisted=not manual)
    records = drive(trial, mja.SimulatedParticipant(params, 1, manual=manual))
    log = trial.log()
    assert log is not None and log.mode == mode and log.operator == "keyboard"
    np.testing.assert_array_equal(log.qpos, ref.qpos)
    np.testing.assert_array_equal(log.selected, ref.selected)
    assert log.events == ref.events and trial.verdict == "success"
    # Every step the log holds has its record, and so has the verdict (which holds no step); the
    # steps after it observe the hold.
    verdict = next(i for i, r in enumerate(records) if r["events"] == ["grasp", "success"])
    assert len(records) == len(log) + 1 and records[verdict]["phase"] == records[-1]["phase"] == "done"
    steps = records[:verdict] + records[verdict + 1 :]
    assert [r["t"] for r in steps] == pytest.approx(list(log.time_s))


def test_assistance_switches_mid_reach() -> None:
    setup = setup2()
    trial = TeleopTrial(setup, setup.scene.new_data(), Mode.GREEDY, assisted=False)
    held = HeldKeys()
    press(held, "KP_2")
    records: list[dict] = []
    trial.advance(0.4, held.take, records.append)
    assert {r["mode"] for r in records} == {"manual"} and all(r["weight"] == 0.0 for r in records)
    trial.set_assisted(True)
    trial.advance(0.8, held.take, records.append)
    assisted = [r for r in records if r["mode"] == "greedy"]
    assert assisted and any(r["weight"] > 0 and r["selected"] >= 0 for r in assisted)
    assert records[-1]["tcp"][1] < records[0]["tcp"][1] - 0.05  # 2 moved it down all along
    log = trial.log()
    assert log is not None and log.mode == "greedy"  # assisted at some point: labelled by the mode


def test_next_target_cycles_through_the_objects_with_a_planned_grasp() -> None:
    setup = setup2()
    objects = sorted({g.object_id for g in setup.plan.bank.grasps} - {-1})
    seen, s = [], setup
    for _ in objects:
        s = _next_target(s)
        seen.append(s.target_object)
        assert s.plan is setup.plan and s.plan.bank.grasps[s.intended].object_id == s.target_object
    assert sorted(seen) == objects and seen[-1] == setup.target_object


def test_without_a_display_teleop_says_so(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(NoDisplayError, match="display"):
        run_teleop(seed=0, n_objects=3)
    with pytest.raises(mja.InvalidArgumentError, match=r"\.mp4"):
        run_teleop(video="session.avi")


# --- the viewer, under Xvfb -------------------------------------------------------------------


@pytest.fixture
def x_display():
    """A private X server (Xvfb on a display number it picks itself); skips without Xvfb/xdotool."""
    missing = [tool for tool in ("Xvfb", "xdotool") if shutil.which(tool) is None]
    if missing:
        need = " and ".join(missing)
        pytest.skip(f"no X server can be started: {need} not installed (apt-get install xvfb xdotool)")
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    try:
        with os.fdopen(read) as f:  # Xvfb writes the display number once it accepts clients
            ready, _, _ = select.select([f], [], [], 20.0)
            number = f.readline().strip() if ready else ""
        assert number, "Xvfb is installed but did not start"
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


class StateLog:
    """The session's --state-log, read as it grows."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def rows(self) -> list[dict]:
        if not self.path.exists():
            return []
        lines = self.path.read_text().splitlines()
        return [json.loads(line) for line in lines if line.endswith("}")]

    def wait(self, predicate, timeout_s: float = 15.0) -> list[dict]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            rows = self.rows()
            if predicate(rows):
                return rows
            time.sleep(0.05)
        raise AssertionError(f"state log never satisfied the wait; last rows: {self.rows()[-3:]}")


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Session:
    """``python -m mjassist teleop`` on ``display``: its window, its state log, keys to press."""

    def __init__(self, display: str, args: list[str], state: Path) -> None:
        self.env = {**os.environ, "DISPLAY": display}
        cmd = [sys.executable, "-m", "mjassist", "teleop", "--state-log", str(state), *args]
        cmd += ["--max-seconds", "50"]  # a safety net, not the way out
        pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
        # A shell's background job ignores SIGINT, and its children inherit that: the session
        # gets the default disposition, so that Ctrl-C reaches it as it would from a terminal.
        self.proc = subprocess.Popen(cmd, env=self.env, cwd=state.parent, preexec_fn=_default_sigint, **pipes)
        self.log = StateLog(state)
        try:
            self.find_window()
            self.log.wait(lambda rows: len(rows) > 0, timeout_s=30)
        except AssertionError as err:
            if self.proc.poll() is None:
                self.proc.kill()
            raise AssertionError(f"{err}; teleop's stderr:\n{self.proc.communicate()[1]}") from err

    def xdotool(self, *args: str) -> str:
        done = subprocess.run(["xdotool", *args], env=self.env, capture_output=True, text=True, timeout=30)
        assert done.returncode == 0, done.stderr
        return done.stdout

    def find_window(self, timeout_s: float = 30.0) -> None:
        # No window manager: wait for the window to be mapped, give it the focus ourselves, and
        # send each key to it by id (GLFW takes sent events too, should the focus not hold).
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.proc.poll() is None:
            found = subprocess.run(
                ["xdotool", "search", "--onlyvisible", "--name", "MuJoCo"], env=self.env, capture_output=True
            )
            if found.returncode == 0:
                self.window = found.stdout.split()[0].decode()
                self.xdotool("windowfocus", "--sync", self.window)
                return
            time.sleep(0.2)
        raise AssertionError("the viewer window did not appear")

    def key(self, name: str, ticks: int = 1, **where) -> None:
        """Press ``name``; wait until it shows in the log and ``ticks`` later control steps match
        ``where`` (field values)."""
        n = len(self.log.rows())
        self.xdotool("key", "--window", self.window, name)

        def seen(rows: list[dict]) -> bool:
            new = rows[n:]
            hits = [i for i, r in enumerate(new) if name in r["pressed"]]
            return (
                bool(hits) and sum(all(r[k] == v for k, v in where.items()) for r in new[hits[0] :]) >= ticks
            )

        self.log.wait(seen)

    def finish(self, timeout_s: float = 45.0) -> tuple[str, str]:
        try:
            return self.proc.communicate(timeout=timeout_s)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.communicate()


@pytest.fixture
def session_factory():
    sessions: list[Session] = []

    def start(*args, **kwargs) -> Session:
        sessions.append(Session(*args, **kwargs))
        return sessions[-1]

    yield start
    for s in sessions:  # a failed test must not leave a viewer running
        if s.proc.poll() is None:
            s.proc.kill()
            s.proc.communicate()


def test_keypad_session_in_the_viewer(x_display, tmp_path, session_factory) -> None:
    files = {"rrd": tmp_path / "s.rrd", "mp4": tmp_path / "s.mp4"}
    args = ["--mode", "bayes", "--seed", "2", "--objects", "6", "--rerun", str(files["rrd"])]
    args += ["--video", str(files["mp4"]), "--width", "160", "--height", "120"]
    session = session_factory(x_display, args, tmp_path / "state.jsonl")
    session.key("KP_6", 25, key=6)  # 1 s right
    session.key("KP_2", 25, key=2)  # 1 s down
    session.key("KP_5", 1, key=5)
    session.key("KP_Enter", 1, assist=False)  # assistance off: manual
    session.key("Up", 20, key=8, mode="manual")  # the fallback arrow: up
    session.key("F10", 0)
    out, err = session.finish()
    assert session.proc.returncode == 0, err
    assert "Traceback" not in err
    rows = session.log.rows()

    def run(digit: int, mode: str) -> list[dict]:
        return [r for r in rows if r["key"] == digit and r["mode"] == mode]

    right, down, up = run(6, "bayes"), run(2, "bayes"), run(8, "manual")
    assert right[-1]["tcp"][0] - right[0]["tcp"][0] > 0.04  # 6: x increases (0.1 m/s, assisted)
    assert down[-1]["tcp"][1] - down[0]["tcp"][1] < -0.04  # 2: z decreases
    assert up[-1]["tcp"][1] - up[0]["tcp"][1] > 0.03  # Up: z increases, unassisted
    assisted = [r for r in rows if r["assist"]]
    assert all(r["mode"] == "bayes" for r in assisted)
    assert any(r["weight"] > 0 and r["selected"] >= 0 for r in assisted)  # the assistance engaged
    assert all(r["weight"] == 0 and r["selected"] == -1 for r in rows if not r["assist"])
    assert any("assist_off" in r["events"] for r in rows)
    assert rows[-1]["events"] == ["quit"] and rows[-1]["pressed"] == ["F10"]
    assert {r["trial"] for r in rows} == {1}
    steps = [r["t"] for r in rows[:-1]]
    assert np.allclose(np.diff(steps), 0.04)  # one line per control step, none lost
    for path in files.values():
        assert path.stat().st_size > 0, path
    import imageio_ffmpeg

    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(files["mp4"]))
    assert frames == len(steps)  # one frame per logged control step
    assert "1 trials; wrote" in out


def test_targets_scenes_and_closing_the_viewer(x_display, tmp_path, session_factory) -> None:
    rrd = tmp_path / "s.rrd"
    args = ["--mode", "manual", "--seed", "2", "--objects", "6", "--rerun", str(rrd)]
    session = session_factory(x_display, args, tmp_path / "state.jsonl")
    first = session.log.rows()[0]
    session.key("KP_Divide", 2, trial=2)  # next target: same scene, the trial restarts
    session.key("KP_Multiply", 0)  # new scene: the next seed, in a new viewer window
    session.log.wait(lambda rows: rows[-1]["trial"] == 3)
    session.find_window()
    session.key("KP_0", 1, phase="done")  # manual close: the fingers close, the lift, the verdict
    session.xdotool("key", "--window", session.window, "ctrl+q")  # the viewer's own quit
    out, err = session.finish()
    assert session.proc.returncode == 0, err
    rows = session.log.rows()
    by_trial = {t: [r for r in rows if r["trial"] == t] for t in (1, 2, 3)}
    assert by_trial[2][0]["events"][0] == "next_target" and by_trial[2][0]["t"] == 0.0
    assert by_trial[2][0]["seed"] == first["seed"] and by_trial[2][0]["target"] != first["target"]
    assert by_trial[3][0]["events"][0] == "new_scene" and by_trial[3][0]["seed"] != first["seed"]
    phases = [r["phase"] for r in by_trial[3]]
    assert "grip" in phases and "lift" in phases and phases[-1] == "done"
    verdict = [e for r in by_trial[3] for e in r["events"] if e in ("grasp", "success")]
    assert verdict[:1] == ["grasp"]
    assert rows[-1]["events"] == ["quit"]  # closing the viewer quits cleanly
    assert all(path.stat().st_size > 0 for path in (rrd, tmp_path / "s-2.rrd", tmp_path / "s-3.rrd"))
    assert "3 trials; wrote" in out


def test_control_keeps_real_time_while_the_display_is_slow(x_display, tmp_path) -> None:
    """Each drawn frame made 0.3 s slower (``display_delay_s``): the display manages about 3 frames
    a second, the control loop still takes its step every 40 ms of wall clock."""
    state = tmp_path / "state.jsonl"
    options = {"seed": 2, "n_objects": 6, "mode": "manual", "state_log": str(state)}
    options |= {"max_seconds": 12.0, "display_delay_s": 0.3}
    code = f"from mjassist.teleop.session import run_teleop; run_teleop(**{options!r})"
    env = {**os.environ, "DISPLAY": x_display}
    proc = subprocess.Popen(
        [sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    log = StateLog(state)
    log.wait(lambda rows: len(rows) > 0, timeout_s=60)
    window = subprocess.run(
        ["xdotool", "search", "--sync", "--onlyvisible", "--name", "MuJoCo"],
        env=env,
        capture_output=True,
        timeout=30,
    ).stdout.split()[0]
    subprocess.run(["xdotool", "key", "--window", window, "KP_6"], env=env, check=True, timeout=30)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()
    rows = log.rows()
    timing = rows[-1]["timing"]
    assert timing["display_fps"] < 1 / 0.3 and timing["display_frames"] >= 5  # the display was slow
    assert timing["real_time_factor"] >= 0.95, timing
    reach = [r for r in rows if r.get("period_ms") is not None]
    wall = [r["wall_s"] for r in reach]
    assert (reach[-1]["t"] - reach[0]["t"]) / (wall[-1] - wall[0]) >= 0.95  # the log says the same
    moved = [r for r in rows if r["key"] == 6][:50]  # 2 s held (then the slide's range ends it)
    assert moved[-1]["tcp"][0] - moved[0]["tcp"][0] > 0.9 * 0.1 * (moved[-1]["t"] - moved[0]["t"])


def test_an_interrupt_while_the_videos_render_leaves_every_written_file_whole(x_display, tmp_path) -> None:
    """Quit, then Ctrl-C (SIGINT) while the video renders: the state log and the recording were
    written first and are whole; the video is not there at all (no truncated MP4); exit 130."""
    files = {"rrd": tmp_path / "s.rrd", "mp4": tmp_path / "s.mp4"}
    args = ["--mode", "bayes", "--seed", "2", "--objects", "6", "--rerun", str(files["rrd"])]
    args += ["--video", str(files["mp4"]), "--width", "640", "--height", "480"]
    session = Session(x_display, args, tmp_path / "state.jsonl")
    try:
        session.key("KP_6", 50, key=6)
        session.key("KP_5", 150, key=5)  # 8 s in all: 200 frames to render
        session.key("F10", 0)
        # The recording appearing does not say the render has begun: interrupt once the video's
        # partial file shows that it has.
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob("s.*.partial.mp4")) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert files["rrd"].exists(), "the recording was not written before the video"
        assert not files["mp4"].exists()  # still rendering
        assert session.proc.poll() is None, "the session ended before the interrupt"
        session.proc.send_signal(signal.SIGINT)
        _, err = session.finish()
    finally:
        if session.proc.poll() is None:
            session.proc.kill()
    assert session.proc.returncode == 130, err
    assert "interrupted" in err and str(files["rrd"]) in err and "Traceback" not in err
    assert not files["mp4"].exists() and not list(tmp_path.glob("*.partial.mp4"))
    rows = StateLog(tmp_path / "state.jsonl").rows()
    assert rows[-1]["events"] == ["quit"]  # the state log is whole, to its last line
    cli = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if cli is not None:
        verify = subprocess.run(
            [cli, "rrd", "verify", str(files["rrd"])], capture_output=True, text=True, timeout=60
        )
        assert verify.returncode == 0, verify.stderr
