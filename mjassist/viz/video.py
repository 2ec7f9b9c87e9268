"""Offscreen videos of trials, replayed from their ``TrialLog``.

Step i's ``log.qpos[i]`` is copied into a private ``MjData`` and forward-computed (never the trial's
own data) and rendered by a ``SceneRenderer`` with overlays drawn into MuJoCo's scene as geoms:
every candidate grasp (open-gripper outline) and its reach trajectory, the selected one
highlighted, the target object's outline at its current pose and the user's velocity as an arrow
at the TCP. A text line (mode, time, selected candidate, weight, recent events) goes on top.

The text is rasterised by matplotlib's Agg canvas and alpha-composited onto the pixels
(``SceneRenderer.draw_text``): ``mujoco.Renderer.render`` renders and reads pixels in one call, so
``mjr_overlay`` would need its private ``_mjr_context``; a public ``mjGEOM_LABEL`` geom works, but
MuJoCo's outlined label font (its size fixed with the renderer) drops digit strokes below 150 %,
illegible at 320x240. Agg is public, sized to the frame, antialiased, GL-independent, ~4 ms a frame.

The default camera is ``front`` (x in [-0.39, 0.39] m, z up to 0.46 m): ``workspace`` (x in
[-0.29, 0.29] m, z up to 0.32 m) crops the gripper's start at z = 0.3 m and edge objects.

>>> path = render_trial(log, "out/trial.mp4")            # H.264, one frame per control step
>>> for rgb in trial_frames(log, width=320, height=240):   # (240, 320, 3) uint8
...     ...
"""

from __future__ import annotations

import logging
import math
import numbers
from collections.abc import Callable, Iterator
from pathlib import Path
from time import perf_counter
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.trial_log import TrialLog
from mjassist.scene.outline import body_pose
from mjassist.viz.render import OVERLAY_Y_M, SceneRenderer, grasp_rgba, gripper_outline

log_ = logging.getLogger(__name__)

SELECTED_RGBA = (0.0, 1.0, 1.0, 1.0)  # the selected candidate's outline and trajectory: cyan
TARGET_RGBA = (1.0, 0.0, 1.0, 1.0)  # the target object's outline: magenta
USER_RGBA = (1.0, 0.0, 0.0, 1.0)  # the user's velocity arrow: red (the fingertips are orange)
ARROW_S = 0.5  # the arrow shows this many seconds of motion: 0.1 m/s is 5 cm long
ARROW_RADIUS_M = 0.003
# Line widths in px at 480 px frame height (scaled up with taller frames, never below these).
CANDIDATE_PX, TRAJECTORY_PX = 1.5, 1.0
SELECTED_PX, SELECTED_TRAJECTORY_PX = 3.5, 2.5
TARGET_PX = 3.0
FRONT_M = 0.002  # the highlighted overlays sit this much nearer the camera than the others
EVENT_SHOW_S = 0.5  # an event stays in the text line this long


class TrialRenderer:
    """Context-managed renderer of a trial's steps: ``frame(i)`` is step i, (height, width, 3) uint8.

    ``overlays=False`` renders the bare scene (as replayed) without any overlay or text;
    ``shadows=False`` skips the shadow pass (about 3x faster on CPU Mesa, see ``SceneRenderer``)."""

    def __init__(
        self,
        log: TrialLog,
        *,
        width: int = 640,
        height: int = 480,
        camera: str = "front",
        overlays: bool = True,
        shadows: bool = True,
    ) -> None:
        _check_log(log)
        if not isinstance(camera, str):
            raise InvalidTypeError(f"camera must be a camera name (str); got {type(camera).__name__}")
        width, height = _check_int("width", width), _check_int("height", height)
        self.log, self.overlays = log, bool(overlays)
        self._renderer = SceneRenderer(log.scene, width=width, height=height, camera=camera, shadows=shadows)
        self._data = mujoco.MjData(log.scene.model)  # private: replayed, never the trial's own
        bank = log.plan.bank
        hand = log.scene.hand
        self._outlines = [gripper_outline(g.pose, g.open_aperture_m, hand=hand) for g in bank.grasps]
        self._paths = [path_corners(bank.states[k, : bank.lengths[k], :2]) for k in range(len(bank))]
        self._rgba = [grasp_rgba(g, k, len(bank)) for k, g in enumerate(bank.grasps)]
        self._px = max(1.0, height / 480.0)
        self._event_times = np.array([e.time_s for e in log.events], float)

    def __enter__(self) -> TrialRenderer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        self._renderer.close()

    def frame(self, i: int) -> NDArray[np.uint8]:
        """(height, width, 3) RGB frame of step ``i`` (0 <= i < len(log))."""
        if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= int(i) < len(self.log):
            raise InvalidArgumentError(f"step must be an integer in [0, {len(self.log)}); got {i!r}")
        i = int(i)
        model, data = self.log.scene.model, self._data
        data.qpos[:] = self.log.qpos[i]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        self._renderer.update(data)
        if self.overlays:
            self._draw(i)
        return self._renderer.pixels()

    def _draw(self, i: int) -> None:
        r, log, px = self._renderer, self.log, self._px
        selected = int(log.selected[i])
        for k, (outline, path, rgba) in enumerate(zip(self._outlines, self._paths, self._rgba, strict=True)):
            if k != selected:
                r.draw_polyline(path, (*rgba[:3], 0.5), TRAJECTORY_PX * px)
                for line in outline:
                    r.draw_polyline(line, rgba, CANDIDATE_PX * px)
        if 0 <= log.target_object < len(log.scene.objects):
            obj = log.scene.objects[log.target_object]
            pose = body_pose(self._data, obj.body_id)
            r.draw_polyline(obj.outline_world(pose), TARGET_RGBA, TARGET_PX * px, closed=True)
        front = OVERLAY_Y_M - FRONT_M
        if 0 <= selected < len(self._paths):
            r.draw_polyline(self._paths[selected], SELECTED_RGBA, SELECTED_TRAJECTORY_PX * px, y_m=front)
            for line in self._outlines[selected]:
                r.draw_polyline(line, SELECTED_RGBA, SELECTED_PX * px, y_m=front)
        u = log.user_velocity[i]
        if np.hypot(*u) > 1e-9:
            tcp = log.tcp_pose[i, :2]
            r.draw_arrow(tcp, tcp + ARROW_S * u, USER_RGBA, ARROW_RADIUS_M, y_m=front - FRONT_M)
        r.draw_text(self.text(i))

    def text(self, i: int) -> str:
        """The text line of step ``i``: mode, time, selected candidate, weight, recent events."""
        log, m = self.log, len(self.log.plan.bank)
        k = int(log.selected[i])
        t = float(log.time_s[i])
        recent = np.flatnonzero((self._event_times <= t) & (self._event_times > t - EVENT_SHOW_S))
        events = " ".join(dict.fromkeys(log.events[j].kind for j in recent))
        text = f"{log.mode}  t {t:5.2f} s  selected {k if k >= 0 else '-'} of {m}  w {log.weight[i]:.2f}"
        return f"{text}  {events}".rstrip()


def trial_frames(
    log: TrialLog,
    *,
    width: int = 640,
    height: int = 480,
    camera: str = "front",
    every: int = 1,
    overlays: bool = True,
    shadows: bool = True,
) -> Iterator[NDArray[np.uint8]]:
    """(height, width, 3) uint8 frames of steps 0, every, 2 every, ... of ``log`` (see
    ``TrialRenderer``). Arguments are checked now; the renderer is freed when the generator is
    exhausted or closed (``contextlib.closing`` it if you may stop early)."""
    every = _check_int("every", every, lo=1)
    renderer = TrialRenderer(
        log, width=width, height=height, camera=camera, overlays=overlays, shadows=shadows
    )
    return _frames(renderer, every)


def _frames(renderer: TrialRenderer, every: int) -> Iterator[NDArray[np.uint8]]:
    with renderer:
        for i in range(0, len(renderer.log), every):
            yield renderer.frame(i)


class Mp4Writer:
    """Context-managed H.264 (yuv420p) MP4 writer of (height, width, 3) uint8 RGB frames through
    ``imageio_ffmpeg``. Frames go to ``<stem>.partial.mp4``, renamed to ``path`` on a clean exit
    and deleted on an error, so ``path`` never holds a truncated video. Sizes must be even."""

    def __init__(self, path: str | Path, *, width: int, height: int, fps: float) -> None:
        import imageio_ffmpeg

        self.path, self.size, self.count = _check_path(path), _check_even(width, height), 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(self.path.stem + ".partial.mp4")
        # macro_block_size=1: ffmpeg never rescales (yuv420p itself needs even sizes).
        self._writer: Any = imageio_ffmpeg.write_frames(
            str(self._tmp), self.size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=1
        )
        self._writer.send(None)

    def write(self, rgb: NDArray[np.uint8]) -> None:
        w, h = self.size
        if rgb.shape != (h, w, 3) or rgb.dtype != np.uint8:
            raise InvalidArgumentError(f"frame must be ({h}, {w}, 3) uint8; got {rgb.shape} {rgb.dtype}")
        self._writer.send(np.ascontiguousarray(rgb))
        self.count += 1

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc_info: object) -> None:
        ok = exc_type is None
        try:
            self._writer.close()  # ffmpeg finishes the file (and reports its own failure here)
        except BaseException:
            ok = False
            raise
        finally:
            if ok:
                self._tmp.replace(self.path)
            else:
                self._tmp.unlink(missing_ok=True)


def render_trial(
    log: TrialLog,
    path: str | Path,
    *,
    width: int = 640,
    height: int = 480,
    fps: float | None = None,
    camera: str = "front",
    every: int = 1,
    shadows: bool = True,
) -> Path:
    """Write an H.264 MP4 of ``log`` (every ``every``-th step, with overlays) to ``path`` (.mp4,
    folders created); ``fps`` defaults to real time, 1 / (every * dt_s): one frame per control
    step at ``every=1``. Width and height must be even (yuv420p). ``shadows=False`` renders about 3x
    faster on CPU Mesa. Returns the path."""
    _check_log(log)
    path, every = _check_path(path), _check_int("every", every, lo=1)
    width, height = _check_even(width, height)
    return write_frames(
        log,
        path,
        lambda: TrialRenderer(log, width=width, height=height, camera=camera, shadows=shadows),
        width=width,
        height=height,
        fps=fps,
        every=every,
    )


def write_frames(
    log: TrialLog,
    path: Path,
    make_renderer: Callable[[], Any],
    *,
    width: int,
    height: int,
    fps: float | None,
    every: int,
) -> Path:
    """Encode every ``every``-th step of ``log`` as rendered by ``make_renderer()`` (a context
    manager with ``frame(i)``, (height, width, 3) uint8) to the checked ``path``; ``fps`` checked
    here, real time if None. Either world's trial video."""
    if fps is None:
        fps = 1.0 / (every * log.dt_s)
    elif isinstance(fps, bool) or not isinstance(fps, numbers.Real):
        raise InvalidTypeError(f"fps must be a number (frames per second) or None; got {fps!r}")
    elif not 0.0 < float(fps) <= 1000.0:
        raise InvalidArgumentError(f"fps must be in (0, 1000] frames per second; got {fps!r}")
    n = math.ceil(len(log) / every)
    log_.info("rendering %d frames (%dx%d, %.4g fps) to %s", n, width, height, fps, path)
    start = perf_counter()
    # The renderer first: it checks the size and camera before ffmpeg is started.
    with make_renderer() as renderer, Mp4Writer(path, width=width, height=height, fps=float(fps)) as writer:
        for i in range(0, len(log), every):
            writer.write(renderer.frame(i))
    elapsed = perf_counter() - start
    log_.info("wrote %s: %d frames in %.1f s (%.1f frames/s)", path, n, elapsed, n / elapsed)
    return path


def path_corners(points: NDArray[np.float64], tol_m: float = 1e-5) -> NDArray[np.float64]:
    """The polyline ``points`` (k, 2) without its interior points that lie on a straight run (within
    ``tol_m`` of the line through their neighbours): the same drawing with far fewer segments."""
    if len(points) <= 2:
        return points
    a, b = np.diff(points[:-1], axis=0), np.diff(points[1:], axis=0)
    cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    turns = cross > tol_m * np.maximum(np.hypot(*a.T) + np.hypot(*b.T), 1e-12)
    keep = np.concatenate([[True], turns | (np.einsum("ij,ij->i", a, b) <= 0.0), [True]])
    return points[keep]


def _check_log(log: object) -> None:
    if not isinstance(log, TrialLog):
        raise InvalidTypeError(f"log must be a TrialLog; got {type(log).__name__}")
    if len(log) == 0:
        raise InvalidArgumentError("log has no steps: there is nothing to render (need len(log) >= 1)")
    nq = log.scene.model.nq
    if log.qpos.shape != (len(log), nq):
        raise InvalidArgumentError(f"log.qpos must be ({len(log)}, {nq}) for its scene; got {log.qpos.shape}")


def _check_int(name: str, value: object, lo: int = 16) -> int:
    """An integer >= ``lo`` (frame sizes: their upper bound is the model's offscreen buffer)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidTypeError(f"{name} must be an integer; got {value!r} of type {type(value).__name__}")
    if int(value) < lo:
        raise InvalidArgumentError(f"{name} must be >= {lo}; got {value}")
    return int(value)


def _check_even(width: object, height: object) -> tuple[int, int]:
    size = _check_int("width", width), _check_int("height", height)
    for name, v in zip(("width", "height"), size, strict=True):
        if v % 2:
            raise InvalidArgumentError(f"{name} must be even for H.264 yuv420p video; got {v}")
    return size


def _check_path(path: object) -> Path:
    if not isinstance(path, str | Path):
        raise InvalidTypeError(f"path must be a str or Path ending in .mp4; got {type(path).__name__}")
    if Path(path).suffix.lower() != ".mp4":
        raise InvalidArgumentError(f"path must end in .mp4 (H.264 MP4 video); got {str(path)!r}")
    return Path(path)
