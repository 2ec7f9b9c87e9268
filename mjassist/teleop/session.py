"""Teleoperation in the MuJoCo viewer: a person at the keypad, assisted or not (``mjassist teleop``).

A generated scene (``TrialSetup.prepare``) opens in ``mujoco.viewer.launch_passive`` from the
``front`` camera with the candidates, their trajectories, the selected one (cyan) and the target
(magenta) drawn into the viewer's user scene, and a text overlay (mode, trial, time, selected
candidate, weight, target, state; the key map of ``teleop_trial``). Physics steps to the wall clock
(the model's timestep), the assistant runs at the plan's control rate and the viewer is synced at
``SYNC_HZ``. A trial follows ``run_trial``'s phases: the reach, then once the fingers closed (the
assistant closes them; in manual mode the ``0`` key) the automatic lift and the verdict; then the
hand holds until the next target, a new scene, a restart or quit.

Threads: the viewer's ``key_callback`` runs on its render thread with the viewer's mutex held, so
it only queues the keycode; the session drains the queue on its own thread. After the viewer
closes its thread is joined before anything else touches GL (``glfw.terminate`` at exit racing
the viewer's own teardown crashes the process).

GL: the viewer has its own GLFW window and context; recordings are rendered offscreen after it
has closed, from the logged states (``render_trial``, ``record_trial``), with whatever
``MUJOCO_GL`` names (the command line sets egl unless told otherwise; glfw and glx work too).

Recordings: trial 1 goes to the ``rerun`` / ``video`` path given, trial k >= 2 to
``<stem>-<k><suffix>``. ``state_log``: one JSON line per control step, flushed as the session runs.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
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
from mjassist.errors import InvalidArgumentError, MjassistError
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial_log import TrialLog
from mjassist.geometry.space import SE2
from mjassist.scene.outline import body_pose
from mjassist.teleop.trial import (
    KEYMAP,
    Action,
    Binding,
    HeldKeys,
    TeleopTrial,
    keymap_text,
    overlay_columns,
)
from mjassist.viz.render import OVERLAY_Y_M, SceneDrawer, grasp_rgba, gripper_outline
from mjassist.viz.video import (
    ARROW_RADIUS_M,
    ARROW_S,
    CANDIDATE_PX,
    FRONT_M,
    SELECTED_PX,
    SELECTED_RGBA,
    SELECTED_TRAJECTORY_PX,
    TARGET_PX,
    TARGET_RGBA,
    TRAJECTORY_PX,
    USER_RGBA,
    path_corners,
)

log = logging.getLogger(__name__)

SYNC_HZ = 60.0  # viewer syncs per second (the physics catches up with the wall clock between)
TEXT_HZ = 5.0  # overlay text updates per second (each waits for the render thread to take the last)
MAX_LAG_S = 0.25  # further behind the wall clock than this, the session drops time instead
DEFAULT_ASSIST = Mode.BAYES  # what the assistance key turns on in a session started in manual mode


class NoDisplayError(MjassistError):
    """The viewer needs a display (X11 or Wayland); none is set."""


class _Overlay:
    """The trial's overlays in the viewer's user scene, as ``TrialRenderer`` draws them in videos:
    every candidate and trajectory once (static), then each frame the target's outline, the
    selected candidate highlighted and the user's input arrow."""

    def __init__(self, scn: mujoco.MjvScene, setup: TrialSetup) -> None:
        self.draw, bank = SceneDrawer(scn), setup.plan.bank
        self.outlines = [gripper_outline(g.pose, g.open_aperture_m) for g in bank.grasps]
        self.paths = [path_corners(bank.states[k, : bank.lengths[k], :2]) for k in range(len(bank))]
        scn.ngeom = 0
        for k, (outline, path) in enumerate(zip(self.outlines, self.paths, strict=True)):
            rgba = grasp_rgba(bank.grasps[k], k, len(bank))
            self.draw.draw_polyline(path, (*rgba[:3], 0.5), TRAJECTORY_PX)
            for line in outline:
                self.draw.draw_polyline(line, rgba, CANDIDATE_PX)
        self.n_static = scn.ngeom

    def update(self, trial: TeleopTrial) -> None:
        d, setup = self.draw, trial.setup
        d.scn.ngeom = self.n_static
        obj = setup.scene.objects[setup.target_object]
        d.draw_polyline(
            obj.outline_world(body_pose(trial.data, obj.body_id)), TARGET_RGBA, TARGET_PX, closed=True
        )
        front = OVERLAY_Y_M - FRONT_M
        if 0 <= trial.selected < len(self.paths):
            d.draw_polyline(self.paths[trial.selected], SELECTED_RGBA, SELECTED_TRAJECTORY_PX, y_m=front)
            for line in self.outlines[trial.selected]:
                d.draw_polyline(line, SELECTED_RGBA, SELECTED_PX, y_m=front)
        if np.hypot(*trial.user) > 1e-9:
            tcp = SE2.translation(trial.grip.tcp_pose(trial.data))
            d.draw_arrow(tcp, tcp + ARROW_S * trial.user, USER_RGBA, ARROW_RADIUS_M, y_m=front - FRONT_M)


@dataclasses.dataclass(frozen=True)
class TeleopSummary:
    """What a session left: the ``logs`` of its trials (in order) and the ``files`` written."""

    logs: tuple[TrialLog, ...]
    files: tuple[Path, ...]


class _Session:
    """The session: trials one after another in one viewer per scene, driven by queued keys.
    What differs between the worlds is the key map and the hooks at the end (the planar ones
    here; ``spatial_session`` overrides them)."""

    keymap: Mapping[int, Binding] = KEYMAP

    def __init__(
        self, setup: TrialSetup, mode: Mode, seed: int, n_objects: int, scene: Path | None = None
    ) -> None:
        self.setup, self.seed, self.n_objects, self.scene_file = setup, seed, n_objects, scene
        self.assist_mode = mode if mode is not Mode.MANUAL else DEFAULT_ASSIST
        self.assisted = mode is not Mode.MANUAL
        self.state_log: IO[str] | None = None  # --state-log, flushed line by line
        self.max_seconds: float | None = None
        self.echo: Callable[[str], None] = log.info
        self.keys: queue.SimpleQueue[int] = queue.SimpleQueue()  # filled by the viewer's thread
        self.held, self.logs, self.show_help = self._new_held(), list[TrialLog](), True
        self.events: list[str] = ["start"]  # session events and keys for the next state-log line
        self.pressed: list[str] = []
        self.n_trials, self.t_start = 0, time.perf_counter()
        self.data = setup.scene.new_data()  # one per scene: the viewer holds it
        self._start_trial()

    def _start_trial(self) -> None:
        self.held.clear()
        self.trial = self._new_trial()
        self.n_trials += 1
        self.origin = time.perf_counter()

    def _end_trial(self) -> None:
        trial_log = self.trial.log()
        if trial_log is not None:
            self.logs.append(trial_log)

    def write(self, record: dict) -> None:
        s = self.setup
        head = {"wall_s": round(time.perf_counter() - self.t_start, 4), "trial": self.n_trials}
        head |= {"seed": s.seed, "target": s.target_object, "intended": s.intended, "assist": self.assisted}
        record["events"] = self.events + record["events"]
        record["pressed"], self.events, self.pressed = self.pressed, [], []
        if self.state_log is not None:
            self.state_log.write(json.dumps(head | record) + "\n")
            self.state_log.flush()

    def run(self) -> None:
        """Viewers until quit (a new scene reopens the viewer on its model)."""
        while self._run_viewer() == "scene":
            pass
        self._end_trial()
        self.events.append("quit")
        self.write(self.trial.snapshot())

    def _run_viewer(self) -> str:
        import mujoco.viewer

        model = self.setup.scene.model
        before = set(threading.enumerate())
        viewer = mujoco.viewer.launch_passive(
            model, self.data, key_callback=self.keys.put, show_left_ui=False, show_right_ui=False
        )
        threads = set(threading.enumerate()) - before
        self.origin = time.perf_counter() - self.trial.time_s  # the trial clock's zero, wall clock
        try:
            with viewer.lock():
                self._place_camera(viewer.cam)
                self.overlay = self._new_overlay(viewer.user_scn)
            return self._drive(viewer)
        except KeyboardInterrupt:
            return "quit"
        finally:
            viewer.close()
            for t in threads:  # the viewer tears down its GL context after close() returns
                t.join(timeout=10.0)

    def _drive(self, viewer: Any) -> str:
        next_text = 0.0
        while True:
            if not viewer.is_running():
                return "quit"  # the window was closed (or the viewer's Ctrl+Q)
            outcome = self._handle_keys(viewer)
            if outcome is not None:
                return outcome
            wall = time.perf_counter()
            if self.max_seconds is not None and wall - self.t_start >= self.max_seconds:
                return "quit"
            lag = wall - self.origin - self.trial.time_s
            if lag > MAX_LAG_S:  # a stall (slow machine, dragged window): drop the time, do not race
                self.origin += lag
            self.trial.advance(wall - self.origin, self.held.take, self.write)
            with viewer.lock():
                self.overlay.update(self.trial)
            if wall >= next_text and viewer.is_running():
                viewer.set_texts(self._texts())
                next_text = wall + 1.0 / TEXT_HZ
            viewer.sync()
            if self.trial.was_reset():  # the viewer's Backspace / reset
                self.events.append("restart")
                self._restart(self.setup)
            time.sleep(max(0.0, wall + 1.0 / SYNC_HZ - time.perf_counter()))

    def _handle_keys(self, viewer: Any) -> str | None:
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
                self.assisted = not self.assisted
                self.trial.set_assisted(self.assisted)
                self.events.append("assist_on" if self.assisted else "assist_off")
            elif a is Action.TARGET:
                self.events.append("next_target")
                self._restart(_next_target(self.setup))
            elif a is Action.HELP:
                self.show_help = not self.show_help
                self.echo(self.keymap_help())
            elif a is Action.SCENE:
                self.events.append("new_scene")
                if viewer.is_running():
                    viewer.set_texts([_text("Preparing the next scene ...", "")])
                self._end_trial()
                self.seed += 1
                self.setup = self._prepare_scene(self.seed)
                self.data = self.setup.scene.new_data()
                self._start_trial()
                return "scene"
            elif a is Action.QUIT:
                return "quit"
            else:
                self.held.press(binding)

    def _restart(self, setup: TrialSetup) -> None:
        self._end_trial()
        self.setup = setup
        self._start_trial()

    def _texts(self) -> list[tuple[int, int, str, str]]:
        t, s = self.trial, self.setup
        m = len(s.plan.bank)
        state = t.phase if not t.verdict else f"{t.verdict}: / next target, * new scene, Backspace again"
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
            texts.append(_text(*self.help_columns(), grid=mujoco.mjtGridPos.mjGRID_TOPRIGHT))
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
        return TeleopTrial(self.setup, self.data, self.assist_mode, assisted=self.assisted)

    def _new_overlay(self, scn: mujoco.MjvScene) -> _Overlay:
        return _Overlay(scn, self.setup)

    def _place_camera(self, cam: mujoco.MjvCamera) -> None:
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = self.setup.scene.model.camera("front").id

    def _prepare_scene(self, seed: int) -> TrialSetup:
        """The setup the new-scene key opens (on the next seed)."""
        return _prepare(seed, self.n_objects, self.scene_file)

    def record(self, trial_log: TrialLog, path: Path) -> Path:
        from mjassist.viz.recording import record_trial

        return record_trial(trial_log, path)

    def render(self, trial_log: TrialLog, path: Path, *, width: int, height: int) -> Path:
        from mjassist.viz.video import render_trial

        return render_trial(trial_log, path, width=width, height=height)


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


def _numbered(path: Path, k: int) -> Path:
    return path if k == 1 else path.with_name(f"{path.stem}-{k}{path.suffix}")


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
) -> TeleopSummary:
    """Run ``session`` until quit, then write each trial's recordings (``run_teleop``'s options)."""
    offscreen = session.setup.scene.model.vis.global_
    if video is not None and (width > offscreen.offwidth or height > offscreen.offheight):
        limit = f"{offscreen.offwidth}x{offscreen.offheight}"
        raise InvalidArgumentError(f"video {width}x{height} exceeds the model's offscreen buffer {limit}")
    session.max_seconds, session.echo = max_seconds, echo if echo is not None else log.info
    session.echo(session.keymap_help())
    with contextlib.ExitStack() as stack:
        if state_log is not None:
            Path(state_log).parent.mkdir(parents=True, exist_ok=True)
            session.state_log = stack.enter_context(Path(state_log).open("w"))
        session.run()
    files = [Path(state_log)] if state_log is not None else []
    for k, trial_log in enumerate(session.logs, 1):
        if rerun is not None:
            files.append(session.record(trial_log, _numbered(Path(rerun), k)))
        if video is not None:
            files.append(session.render(trial_log, _numbered(Path(video), k), width=width, height=height))
    return TeleopSummary(tuple(session.logs), tuple(files))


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
    echo: Callable[[str], None] | None = None,
) -> TeleopSummary:
    """Teleoperate in the viewer until quit (or ``max_seconds`` of wall clock); then write each
    trial's ``rerun`` recording and ``video`` (``width`` x ``height``) from its log. ``scene``
    is a user's MJCF file to use instead of clutter from ``seed``. ``echo`` shows the key map on
    the help key (default: the log, at INFO)."""
    mode = Mode.parse(mode)
    _check_options(rerun=rerun, video=video, width=width, height=height, max_seconds=max_seconds)
    scene_path = Path(scene) if scene is not None else None
    setup = _prepare(seed, n_objects, scene_path, target)
    session = _Session(setup, mode, seed, n_objects, scene_path)
    return _run_session(
        session,
        rerun=rerun,
        video=video,
        state_log=state_log,
        max_seconds=max_seconds,
        width=width,
        height=height,
        echo=echo,
    )
