"""Teleoperation in the MuJoCo viewer: a person at the keypad, assisted or not (``mjassist teleop``).

A generated scene (``TrialSetup.prepare``) opens in ``mujoco.viewer.launch_passive``, its free
camera framed on the workspace, with the candidates (numbered), their trajectories, the selected
one (cyan) and the target (magenta) drawn into the viewer's user scene (``overlay``), and a text
overlay (mode, trial, time, selected candidate, weight, target, state; the key map of
``teleop.trial``, top right). A trial follows ``run_trial``'s phases: the reach, then once the
fingers closed (the assistant closes them; in manual mode the ``0`` key) the automatic lift and
the verdict; then the hand holds until the next target, a new scene, a restart or quit (a trial
given up before its verdict is ``abandoned``; ``timeout_s`` ends a long reach).

Threads. Control never waits on rendering: the control thread (``_Session._control``) takes one
control step (the keys, the assistant, ``n_sub`` physics steps, a state-log line) every control
period of wall clock; the caller's thread (``_display``) copies the state into the viewer's own
``MjData`` under the session's lock, updates the overlays and syncs the viewer at most ``SYNC_HZ``
(``set_texts`` waits for the render thread to take the text, a whole software-GL frame, with the
lock released). The viewer's ``key_callback`` runs on its render thread and only queues the
keycode; the control thread drains the queue. A stall longer than ``MAX_LAG_S`` (a suspended
process) drops that time rather than racing to catch up. After the viewer closes its threads are
joined before anything else touches GL (``glfw.terminate`` at exit racing the viewer's own
teardown crashes the process). ``timing.ControlTiming`` measures the control period and the
real-time factor; every state-log line has its ``period_ms``, the last the session's ``timing``.

GL: the viewer has its own GLFW window and context; recordings are rendered offscreen after it
has closed, from the logged states, with whatever ``MUJOCO_GL`` names (the command line sets egl
unless told otherwise; glfw and glx work too).

Recordings (``media.write_media``): the state log as the session runs, then every trial's rerun
recording, then the videos with a progress line, each recording rewritten with its video; trial
1 goes to the ``rerun`` / ``video`` path given, trial k >= 2 to ``<stem>-<k><suffix>``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import queue
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import mujoco
import numpy as np

from mjassist.assistance.assist import Mode
from mjassist.errors import InvalidArgumentError, InvalidTypeError, MjassistError
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial_log import TrialLog
from mjassist.teleop.media import Written, write_media
from mjassist.teleop.overlay import PlanarOverlay, place_framed, workspace_points
from mjassist.teleop.timing import ControlTiming
from mjassist.teleop.trial import (
    KEYMAP,
    Action,
    Binding,
    HeldKeys,
    TeleopTrial,
    check_timeout,
    keymap_text,
    overlay_columns,
)

log = logging.getLogger(__name__)

SYNC_HZ = 60.0  # viewer syncs per second (the physics catches up with the wall clock between)
TEXT_HZ = 5.0  # overlay text updates per second (each waits for the render thread to take the last)
MAX_LAG_S = 0.25  # further behind the wall clock than this, the session drops time instead
DEFAULT_ASSIST = Mode.BAYES  # what the assistance key turns on in a session started in manual mode
HELP_GRID = mujoco.mjtGridPos.mjGRID_TOPRIGHT  # the key map, above the workspace (``overlay.HELP_TOP``)


class NoDisplayError(MjassistError):
    """The viewer needs a display (X11 or Wayland); none is set."""


@dataclasses.dataclass(frozen=True)
class TeleopSummary:
    """What a session left: the ``logs`` of its trials (in order), the ``files`` written and the
    control loop's ``timing`` (``ControlTiming.summary``)."""

    logs: tuple[TrialLog, ...]
    files: tuple[Path, ...]
    timing: Mapping[str, float] = dataclasses.field(default_factory=dict)


class _Session:
    """The session: trials one after another in one viewer per scene, driven by queued keys.

    Two threads share the trial under ``self.lock``: the control thread (``_control``) steps
    the physics and the assistant at the plan's control rate on the wall clock and writes the
    state log; the caller's thread (``_display``) copies the state into the viewer's own
    ``MjData`` and draws it at whatever rate the machine manages. What differs between the
    worlds is the key map and the hooks at the end (the planar ones here; ``spatial_session``
    overrides them)."""

    keymap: Mapping[int, Binding] = KEYMAP

    def __init__(
        self,
        setup: TrialSetup,
        mode: Mode,
        seed: int,
        n_objects: int,
        scene: Path | None = None,
        *,
        timeout_s: float | None = None,
    ) -> None:
        self.setup, self.seed, self.n_objects, self.scene_file = setup, seed, n_objects, scene
        self.assist_mode = mode if mode is not Mode.MANUAL else DEFAULT_ASSIST
        self.assisted = mode is not Mode.MANUAL
        self.timeout_s = timeout_s
        self.state_log: IO[str] | None = None  # --state-log, flushed line by line
        self.max_seconds: float | None = None
        self.display_delay_s = 0.0  # a slow display, for tests: each frame waits this much longer
        self.single_trial = False  # a study's trial: the session ends with the trial
        self.block_label: str | None = None  # a study's block: shown instead of the mode's name
        self.echo: Callable[[str], None] = log.info
        self.keys: queue.SimpleQueue[int] = queue.SimpleQueue()  # filled by the viewer's thread
        self.lock = threading.Lock()  # the trial, the data, the events: control vs display
        self.held, self.logs, self.show_help = self._new_held(), list[TrialLog](), True
        self.events: list[str] = ["start"]  # session events and keys for the next state-log line
        self.pressed: list[str] = []
        self.n_trials, self.t_start = 0, time.perf_counter()
        self.timing = ControlTiming(setup.plan.bank.dt_s)
        self.data = setup.scene.new_data()  # one per scene: the control thread's
        self._request: str | None = None  # what the control thread asks of the display: scene, quit
        self._reset = threading.Event()  # the viewer's Backspace, seen by the display thread
        self._failure: BaseException | None = None  # what stopped the control thread
        self._start_trial()

    def _start_trial(self) -> None:
        self.held.clear()
        self.trial = self._new_trial()
        self.n_trials += 1

    def _end_trial(self, reason: str) -> None:
        """The trial ends; given up before its verdict for ``reason`` (``ABANDON_REASONS``)."""
        self.trial.abandon(reason)
        trial_log = self.trial.log()
        if trial_log is not None:
            self.logs.append(trial_log)

    def write(self, record: dict) -> None:
        s = self.setup
        wall = time.perf_counter()
        period = self.timing.tick(wall) if record.pop("tick", True) else math.nan
        head = {"wall_s": round(wall - self.t_start, 4), "trial": self.n_trials}
        head |= {"seed": s.seed, "target": s.target_object, "intended": s.intended, "assist": self.assisted}
        record["events"] = self.events + record["events"]
        record["pressed"], self.events, self.pressed = self.pressed, [], []
        record["period_ms"] = None if math.isnan(period) else round(1e3 * period, 3)
        if self.state_log is not None:
            self.state_log.write(json.dumps(head | record) + "\n")
            self.state_log.flush()

    def run(self) -> None:
        """Viewers until quit (a new scene reopens the viewer on its model)."""
        while self._run_viewer() == "scene":
            self.seed += 1
            self.setup = self._prepare_scene(self.seed)
            with self.lock:
                self.data = self.setup.scene.new_data()
                self._start_trial()
        with self.lock:
            self._end_trial("quit")
            self.events.append("quit")
            record = self.trial.snapshot()
            record["tick"] = False
            record["timing"] = self.timing.summary()
            self.write(record)

    def _run_viewer(self) -> str:
        import mujoco.viewer

        model = self.setup.scene.model
        shown = mujoco.MjData(model)  # the viewer's: the control thread's data is never drawn directly
        mujoco.mj_copyData(shown, model, self.data)
        before = set(threading.enumerate())
        viewer = mujoco.viewer.launch_passive(
            model, shown, key_callback=self.keys.put, show_left_ui=False, show_right_ui=False
        )
        threads = set(threading.enumerate()) - before
        self._request, stop = None, threading.Event()
        control = threading.Thread(target=self._control, args=(stop,), name="mjassist-control", daemon=True)
        try:
            with viewer.lock():
                self._place_camera(viewer.cam)
                self.overlay = self._new_overlay(viewer.user_scn)
            control.start()
            return self._display(viewer, shown, control)
        except KeyboardInterrupt:
            return "quit"
        finally:
            stop.set()
            if control.is_alive():
                control.join()
            self.timing.pause()
            viewer.close()
            for t in threads:  # the viewer tears down its GL context after close() returns
                t.join(timeout=10.0)

    def _control(self, stop: threading.Event) -> None:
        """The control thread: one control step (``n_sub`` physics steps) every ``dt`` of wall
        clock until ``stop`` or a key that needs the display (a new scene, quit)."""
        dt = self.setup.plan.bank.dt_s
        deadline = time.perf_counter()
        try:
            while not stop.is_set():
                now = time.perf_counter()
                if now - deadline > MAX_LAG_S:  # a stall (a suspended process): drop the time, do not race
                    self.timing.dropped_s += now - deadline
                    deadline = now
                with self.lock:
                    self._request = self._control_step(now)
                if self._request is not None:
                    return
                deadline += dt
                time.sleep(max(0.0, deadline - time.perf_counter()))
        except BaseException as err:  # the display thread raises it
            self._failure = err

    def _control_step(self, now: float) -> str | None:
        """Keys, then one control step of the trial; a request for the display, or None."""
        outcome = self._handle_keys()
        if outcome is not None:
            return outcome
        if self.max_seconds is not None and now - self.t_start >= self.max_seconds:
            return "quit"
        if self._reset.is_set():  # the viewer's Backspace / reset
            self._reset.clear()
            self.events.append("restart")
            if self.single_trial:  # a study's trial given up: the study goes on to the next
                self.trial.abandon("restart")
                return "quit"
            self._restart(self.setup, "restart")
        trial = self.trial
        trial.advance(trial.time_s + trial.dt, self.held.take, self.write)
        if self.single_trial and trial.over:
            return "quit"
        return None

    def _display(self, viewer: Any, shown: mujoco.MjData, control: threading.Thread) -> str:
        """Draw the latest state until the control thread asks for something or the window closed."""
        began = time.perf_counter()
        try:
            return self._draw_until_done(viewer, shown, control)
        finally:
            self.timing.display_s += time.perf_counter() - began

    def _draw_until_done(self, viewer: Any, shown: mujoco.MjData, control: threading.Thread) -> str:
        model, next_text, shown_time = self.setup.scene.model, 0.0, shown.time
        while True:
            if not viewer.is_running():
                return "quit"  # the window was closed (or the viewer's Ctrl+Q)
            if not control.is_alive():
                if self._failure is not None:
                    raise self._failure
                return self._request or "quit"
            wall = time.perf_counter()
            texts = None
            with viewer.lock():
                if shown.time < shown_time - 0.5 * model.opt.timestep:
                    self._reset.set()  # the viewer reset its data: the control thread restarts
                with self.lock:
                    mujoco.mj_copyData(shown, model, self.data)
                    self.overlay.update(self.trial, shown)
                    if wall >= next_text:
                        texts, next_text = self._texts(), wall + 1.0 / TEXT_HZ
                shown_time = shown.time
            if texts is not None and viewer.is_running():
                viewer.set_texts(texts)  # waits for the render thread to take them (a frame)
            viewer.sync()
            self.timing.frames += 1
            if self.display_delay_s:
                time.sleep(self.display_delay_s)
            time.sleep(max(0.0, wall + 1.0 / SYNC_HZ - time.perf_counter()))

    def _handle_keys(self) -> str | None:
        while True:
            try:
                binding = self.keymap.get(self.keys.get_nowait())
            except queue.Empty:
                return None
            if binding is None:
                continue
            self.pressed.append(binding.name)
            a = binding.action
            if a is Action.ASSIST:
                if self.single_trial:
                    continue  # a study's mode is the schedule's
                self.assisted = not self.assisted
                self.trial.set_assisted(self.assisted)
                self.events.append("assist_on" if self.assisted else "assist_off")
            elif a is Action.TARGET:
                if self.single_trial:
                    continue
                self.events.append("next_target")
                self._restart(_next_target(self.setup), "next_target")
            elif a is Action.HELP:
                self.show_help = not self.show_help
                self.echo(self.keymap_help())
            elif a is Action.SCENE:
                if self.single_trial:
                    continue
                self.events.append("new_scene")
                self._end_trial("new_scene")
                return "scene"
            elif a is Action.QUIT:
                return "quit"
            else:
                self.held.press(binding)

    def _restart(self, setup: TrialSetup, reason: str) -> None:
        self._end_trial(reason)
        self.setup = setup
        self._start_trial()

    def _texts(self) -> list[tuple[int, int, str, str]]:
        t, s = self.trial, self.setup
        m = len(s.plan.bank)
        if t.timed_out:
            state = "out of time: / next target, * new scene, Backspace again"
        elif t.verdict:
            state = f"{t.verdict}: / next target, * new scene, Backspace again"
        else:
            state = t.phase
        if self.block_label is not None:  # a study's participant is not told the mode
            mode = f"block {self.block_label}"
        else:
            mode = t.assistant.mode.value + ("" if self.assisted else f" (Enter: {self.assist_mode.value})")
        values = [
            mode,
            f"{self.n_trials} (scene seed {s.seed})",
            f"{t.time_s:.1f} s",
            f"{t.selected if t.selected >= 0 else '-'} of {m} (intended {s.intended})",
            f"{t.weight:.2f}",
            f"object {s.target_object} (magenta)",
            state,
        ]
        texts = [_text("Mode\nTrial\nTime\nSelected\nWeight\nTarget\nState", "\n".join(values))]
        if self.show_help:
            texts.append(_text(*self.help_columns(), grid=HELP_GRID))
        return texts

    # -- The world's parts (the planar world's; ``spatial_session._SpatialSession`` overrides them) --

    def keymap_help(self) -> str:
        """The key map for a terminal (the help key)."""
        return keymap_text()

    def help_columns(self) -> tuple[str, str]:
        """The key map in the viewer's overlay."""
        return overlay_columns()

    def _new_held(self) -> HeldKeys:
        return HeldKeys()

    def _new_trial(self) -> TeleopTrial:
        return TeleopTrial(
            self.setup, self.data, self.assist_mode, assisted=self.assisted, timeout_s=self.timeout_s
        )

    def _new_overlay(self, scn: mujoco.MjvScene) -> PlanarOverlay:
        return PlanarOverlay(scn, self.setup)

    def _place_camera(self, cam: mujoco.MjvCamera) -> None:
        """A level free camera looking along +y at the plane, framed on the workspace (every
        object, candidate and the hand at its start) below the top ``HELP_TOP`` of the window,
        where the status and the key map sit."""
        fovy = float(self.setup.scene.model.vis.global_.fovy)
        place_framed(cam, workspace_points(self.setup), azimuth_deg=90.0, elevation_deg=0.0, fovy_deg=fovy)

    def _prepare_scene(self, seed: int) -> TrialSetup:
        """The setup the new-scene key opens (on the next seed)."""
        return _prepare(seed, self.n_objects, self.scene_file)

    def record(self, trial_log: TrialLog, path: Path, *, video: Path | None = None) -> Path:
        """Write ``trial_log``'s rerun recording (with its ``video`` on the timeline, if given),
        in the log's world."""
        from mjassist.viz.trial_media import write_trial_recording

        return write_trial_recording(trial_log, path, video=video)

    def render(
        self,
        trial_log: TrialLog,
        path: Path,
        *,
        width: int,
        height: int,
        progress: Callable[[int, int], None],
    ) -> Path:
        """Write ``trial_log``'s video in the log's world, calling ``progress(done, total)`` as
        frames are done."""
        from mjassist.viz.trial_media import write_trial_video

        return write_trial_video(trial_log, path, width=width, height=height, progress=progress)


def _text(left: str, right: str, grid: int = mujoco.mjtGridPos.mjGRID_TOPLEFT) -> tuple[int, int, str, str]:
    return (int(mujoco.mjtFont.mjFONT_NORMAL), int(grid), left, right)


def _next_target(setup: TrialSetup) -> TrialSetup:
    """The same scene with the next object (by id, cycling) that has a planned grasp."""
    objects = sorted({g.object_id for g in setup.plan.bank.grasps} - {-1})
    later = [o for o in objects if o > setup.target_object]
    target = (later or objects)[0]
    return dataclasses.replace(setup, target_object=target, intended=setup.plan.best_candidate_of(target))


def _prepare(seed: int, n_objects: int, scene: Path | None, target: int | None = None) -> TrialSetup:
    """A setup on generated clutter from ``seed``, or on the user's ``scene`` file (its grasps
    sampled with ``seed``, so the new-scene key gives new candidates on the same objects)."""
    if scene is None:
        return TrialSetup.prepare(seed, n_objects, target=target)
    from mjassist.scene.scene import Scene

    return TrialSetup.prepare(seed, target=target, scene=Scene.from_mjcf(scene))


def _check_options(
    *,
    rerun: str | Path | None,
    video: str | Path | None,
    width: int,
    height: int,
    max_seconds: float | None,
) -> None:
    """The checks of a session's options (either world), the display's last."""
    for name, p, suffix in (("rerun", rerun, ".rrd"), ("video", video, ".mp4")):
        if p is not None and Path(p).suffix.lower() != suffix:
            raise InvalidArgumentError(f"{name} must be a {suffix} file; got {str(p)!r}")
    if video is not None and not all(isinstance(v, int) and v >= 16 and v % 2 == 0 for v in (width, height)):
        raise InvalidArgumentError(
            f"video width and height must be even integers >= 16; got {width}x{height}"
        )
    if max_seconds is not None and not (np.isfinite(max_seconds) and max_seconds > 0):
        raise InvalidArgumentError(f"max_seconds must be a positive number of seconds; got {max_seconds}")
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise NoDisplayError(
            "the viewer needs a display and none is set (DISPLAY); run under X, or xvfb-run -a"
        )


def _run_session(
    session: _Session,
    *,
    rerun: str | Path | None,
    video: str | Path | None,
    state_log: str | Path | None,
    max_seconds: float | None,
    width: int,
    height: int,
    echo: Callable[[str], None] | None,
    display_delay_s: float = 0.0,
    on_written: Callable[[Path], object] | None = None,
) -> TeleopSummary:
    """Run ``session`` until quit, then write each trial's recordings (``run_teleop``'s options):
    the state log is written as the session runs and the rerun recordings right after it (fast),
    the videos last with a progress line, each recording rewritten with its trial's video once
    that is whole. Every file is written beside its target and renamed when complete, so an
    interrupt (Ctrl-C, a kill) while writing leaves the files already written whole."""
    offscreen = session.setup.scene.model.vis.global_
    if video is not None and (width > offscreen.offwidth or height > offscreen.offheight):
        limit = f"{offscreen.offwidth}x{offscreen.offheight}"
        raise InvalidArgumentError(f"video {width}x{height} exceeds the model's offscreen buffer {limit}")
    session.max_seconds, session.echo = max_seconds, echo if echo is not None else log.info
    session.display_delay_s = _check_delay(display_delay_s)
    session.echo(session.keymap_help())
    with contextlib.ExitStack() as stack:
        if state_log is not None:
            Path(state_log).parent.mkdir(parents=True, exist_ok=True)
            session.state_log = stack.enter_context(Path(state_log).open("w"))
        session.run()
    files = Written(on_written)
    if state_log is not None:
        files.append(Path(state_log))
    write_media(session, session.logs, files, rerun=rerun, video=video, width=width, height=height)
    return TeleopSummary(tuple(session.logs), tuple(files), session.timing.summary())


def _check_delay(display_delay_s: object) -> float:
    if isinstance(display_delay_s, bool) or not isinstance(display_delay_s, int | float):
        raise InvalidTypeError(f"display_delay_s must be a number of seconds; got {display_delay_s!r}")
    if not (math.isfinite(display_delay_s) and 0.0 <= display_delay_s <= 5.0):
        raise InvalidArgumentError(f"display_delay_s must be in [0, 5] s; got {display_delay_s}")
    return float(display_delay_s)


def run_teleop(
    *,
    seed: int = 0,
    n_objects: int = 8,
    mode: Mode | str = Mode.BAYES,
    target: int | None = None,
    rerun: str | Path | None = None,
    video: str | Path | None = None,
    state_log: str | Path | None = None,
    max_seconds: float | None = None,
    scene: str | Path | None = None,
    width: int = 640,
    height: int = 480,
    timeout_s: float | None = None,
    echo: Callable[[str], None] | None = None,
    display_delay_s: float = 0.0,
    on_written: Callable[[Path], object] | None = None,
) -> TeleopSummary:
    """Teleoperate in the viewer until quit (or ``max_seconds`` of wall clock); then write each
    trial's ``rerun`` recording and ``video`` (``width`` x ``height``) from its log. ``scene``
    is a user's MJCF file to use instead of clutter from ``seed``; ``timeout_s`` ends a reach
    that takes longer (none by default). ``echo`` shows the key map on the help key (default:
    the log, at INFO). ``display_delay_s`` makes every drawn frame that much slower (a slow
    display, for testing that the control loop keeps real time without it). ``on_written(path)``
    is told of each file once it is whole."""
    mode = Mode.parse(mode)
    _check_options(rerun=rerun, video=video, width=width, height=height, max_seconds=max_seconds)
    check_timeout(timeout_s)
    scene_path = Path(scene) if scene is not None else None
    setup = _prepare(seed, n_objects, scene_path, target)
    session = _Session(setup, mode, seed, n_objects, scene_path, timeout_s=timeout_s)
    return _run_session(
        session,
        rerun=rerun,
        video=video,
        state_log=state_log,
        max_seconds=max_seconds,
        width=width,
        height=height,
        echo=echo,
        display_delay_s=display_delay_s,
        on_written=on_written,
    )
