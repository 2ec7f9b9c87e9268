"""Offscreen videos of trials, replayed from their ``TrialLog``.

Step i's ``log.qpos[i]`` is copied into a private ``MjData`` and forward-computed (never the trial's
own data) and rendered by a ``SceneRenderer`` with overlays drawn into MuJoCo's scene as geoms:
every candidate grasp (open-gripper outline) and its reach trajectory, the selected one
highlighted, the target object's outline at its current pose and the user's velocity as an arrow
at the TCP. Each candidate carries its number (its index in ``log.plan.bank``, as ``selected``
and ``intended`` count) on a label of its colour: cyan when selected, magenta when it is the
intended one (``log.intended``), cyan framed in magenta when both. Once the hand closed (the
first ``close`` event) the other candidates' outlines fade and their trajectories and labels go,
so that the grasp shows. The text panel (``render.TextPanel``): the mode that acted at the step
(``log.modes``), the time, the selected candidate and the assistance weight; below it the events
of the last ``EVENT_SHOW_S`` s with their details (``switch 0 -> 2``, ``abandoned (restart)``).

The default camera (``planar_trial_camera``) looks at the plane face-on (along +y) from where the
clutter at the first and last step, every pose of the gripper and every candidate's outline and
trajectory fill the frame below the text panel: the model's ``front`` camera (x in [-0.39, 0.39]
m) cuts off edge clutter of generated scenes (development seeds 2 and 6 of 8 objects) and leaves
half the frame empty on others. Shadows are off by default: the face-on view shows none worth
the second pass. Nor is it antialiased by default (``antialias=False``): 4x multisampling
doubles the frame time on CPU Mesa, and with lines at least ``ALIASED_MIN_PX`` wide the frames
read the same (stair-stepped edges, no broken lines).

Videos are encoded by ``Mp4Writer`` from frames rendered here or in worker processes
(``frame_workers.FrameStream``); by default one per core for long enough videos.

>>> path = render_trial(log, "out/trial.mp4", progress=lambda done, total: ...)  # H.264
>>> for rgb in trial_frames(log, width=320, height=240):   # (240, 320, 3) uint8
...     ...
"""

from __future__ import annotations

import functools
import logging
import math
import numbers
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from time import perf_counter
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.geometry import se2
from mjassist.scene.outline import body_pose
from mjassist.viz.frame_workers import FrameStream, auto_workers
from mjassist.viz.render import (
    OVERLAY_Y_M,
    SceneRenderer,
    TextPanel,
    check_view,
    grasp_rgba,
    gripper_outline,
    text_rgb,
)

log_ = logging.getLogger(__name__)

SELECTED_RGBA = (0.0, 1.0, 1.0, 1.0)  # the selected candidate's outline and trajectory: cyan
TARGET_RGBA = (1.0, 0.0, 1.0, 1.0)  # the target object's outline: magenta (the intended label too)
USER_RGBA = (1.0, 0.0, 0.0, 1.0)  # the user's velocity arrow: red (the fingertips are orange)
ARROW_S = 0.5  # the arrow shows this many seconds of motion: 0.1 m/s is 5 cm long
ARROW_RADIUS_M = 0.003
# Line widths in px at 480 px frame height (scaled up with taller frames, never below these).
CANDIDATE_PX, TRAJECTORY_PX = 1.5, 1.0
SELECTED_PX, SELECTED_TRAJECTORY_PX = 3.5, 2.5
TARGET_PX = 3.0
FRONT_M = 0.002  # the highlighted overlays sit this much nearer the camera than the others
EVENT_SHOW_S = 0.5  # an event stays in the text panel this long
FADED_ALPHA = 0.2  # the other candidates' outlines once the hand closed
LABEL_OUT_M = 0.025  # a label's centre sits this far beyond its candidate's palm, along its axis
PANEL_LINES = 2  # status, events
PROP_BACK_Y_M = 0.02  # the props are 4 cm deep, centred on the plane
DETAILED_EVENTS = ("switch", "abandoned", "assist_on")  # their details show in the text
ALIASED_MIN_PX = 2.0  # lines are at least this wide (at 480 px) without antialiasing: thinner break up


class TrialRenderer:
    """Context-managed renderer of a trial's steps: ``frame(i)`` is step i, (height, width, 3) uint8.

    ``camera``: None for ``planar_trial_camera``, a camera of the model by name, or a
    ``mujoco.MjvCamera``. ``overlays=False`` renders the bare scene (as replayed) without any
    overlay or text; ``shadows=True`` adds the shadow pass and ``antialias=True`` the model's 4x
    multisampling (each about 2x slower on CPU Mesa)."""

    def __init__(
        self,
        log: TrialLog,
        *,
        width: int = 640,
        height: int = 480,
        camera: str | mujoco.MjvCamera | None = None,
        overlays: bool = True,
        shadows: bool = False,
        antialias: bool = False,
    ) -> None:
        _check_log(log)
        camera = _check_camera(log, camera, width, height)
        self.log, self.overlays = log, bool(overlays)
        self._renderer = SceneRenderer(
            log.scene, width=width, height=height, camera=camera, shadows=shadows, multisample=antialias
        )
        self._data = mujoco.MjData(log.scene.model)  # private: replayed, never the trial's own
        bank = log.plan.bank
        hand = log.scene.hand
        self._outlines = [gripper_outline(g.pose, g.open_aperture_m, hand=hand) for g in bank.grasps]
        self._paths = [path_corners(bank.states[k, : bank.lengths[k], :2]) for k in range(len(bank))]
        self._rgba = [grasp_rgba(g, k, len(bank)) for k, g in enumerate(bank.grasps)]
        above = [[0.0, hand.palm_top_m + LABEL_OUT_M]]
        self._anchors = [se2.transform_points(g.pose, above)[0] for g in bank.grasps]
        self._px = max(1.0, height / 480.0)
        self._w = functools.partial(line_px, scale=self._px, antialias=antialias)
        self._event_times = np.array([e.time_s for e in log.events], float)
        self._close_s = first_close_s(log)

    def __enter__(self) -> TrialRenderer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        self._renderer.close()

    @property
    def renderer(self) -> SceneRenderer:
        """The ``SceneRenderer`` (its ``labels`` and ``project`` describe the last frame)."""
        return self._renderer

    def frame(self, i: int) -> NDArray[np.uint8]:
        """(height, width, 3) RGB frame of step ``i`` (0 <= i < len(log))."""
        i = _check_step(self.log, i)
        model, data = self.log.scene.model, self._data
        data.qpos[:] = self.log.qpos[i]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        self._renderer.update(data)
        if self.overlays:
            self._draw(i)
        return self._renderer.pixels()

    def _draw(self, i: int) -> None:
        r, log, w = self._renderer, self.log, self._w
        selected = int(log.selected[i])
        closed = log.time_s[i] >= self._close_s
        for k, (outline, path, rgba) in enumerate(zip(self._outlines, self._paths, self._rgba, strict=True)):
            if k == selected:
                continue
            if not closed:
                r.draw_polyline(path, (*rgba[:3], 0.5), w(TRAJECTORY_PX))
            shade = rgba if not closed else (*rgba[:3], FADED_ALPHA)
            for line in outline:
                r.draw_polyline(line, shade, w(CANDIDATE_PX))
        if 0 <= log.target_object < len(log.scene.objects):
            obj = log.scene.objects[log.target_object]
            pose = body_pose(self._data, obj.body_id)
            r.draw_polyline(obj.outline_world(pose), TARGET_RGBA, w(TARGET_PX), closed=True)
        front = OVERLAY_Y_M - FRONT_M
        if 0 <= selected < len(self._paths):
            r.draw_polyline(self._paths[selected], SELECTED_RGBA, w(SELECTED_TRAJECTORY_PX), y_m=front)
            for line in self._outlines[selected]:
                r.draw_polyline(line, SELECTED_RGBA, w(SELECTED_PX), y_m=front)
        u = log.user_velocity[i]
        if np.hypot(*u) > 1e-9:
            tcp = log.tcp_pose[i, :2]
            r.draw_arrow(tcp, tcp + ARROW_S * u, USER_RGBA, ARROW_RADIUS_M, y_m=front - FRONT_M)
        r.draw_text(self.text(i))
        for k, (x, z) in enumerate(self._anchors):
            if not closed or k in (selected, log.intended):
                draw_number(
                    r, k, (x, front, z), self._rgba[k], selected=k == selected, intended=k == log.intended
                )

    def text(self, i: int) -> list[str]:
        """The text panel's lines at step ``i``: mode, time, selected candidate, weight; events."""
        log, m = self.log, len(self.log.plan.bank)
        k = int(log.selected[i])
        t = float(log.time_s[i])
        lines = [
            f"{log.modes[i]}  t {t:5.2f} s  selected {k if k >= 0 else '-'} of {m}  w {log.weight[i]:.2f}"
        ]
        recent = np.flatnonzero((self._event_times <= t) & (self._event_times > t - EVENT_SHOW_S))
        events = "  ".join(dict.fromkeys(event_label(log.events[j]) for j in recent))
        return [*lines, events] if events else lines


def line_px(width_px: float, *, scale: float, antialias: bool) -> float:
    """A line ``width_px`` wide at 480 px frame height, in px of a frame ``scale`` times as tall
    (at least ``ALIASED_MIN_PX`` without antialiasing)."""
    return (width_px if antialias else max(ALIASED_MIN_PX, width_px)) * scale


def draw_number(
    r: SceneRenderer,
    k: int,
    point: Any,
    rgba: Any,
    *,
    selected: bool,
    intended: bool,
    beside_px: float | None = None,
) -> None:
    """Candidate ``k``'s number at ``point`` (3,) world m (see ``SceneRenderer.draw_label``): on
    its colour ``rgba``, cyan if ``selected``, magenta if ``intended`` (cyan framed in magenta if
    both)."""
    bg = SELECTED_RGBA[:3] if selected else TARGET_RGBA[:3] if intended else tuple(rgba[:3])
    ring = TARGET_RGBA[:3] if selected and intended else None
    r.draw_label(str(k), point, fg=text_rgb(bg), bg=bg, ring=ring, beside_px=beside_px)


def event_label(event: Event) -> str:
    """An event as the text panel shows it: its kind, and for ``DETAILED_EVENTS`` its detail
    (``switch 0 -> 2``, ``switch none -> 1``, ``abandoned (restart)``, ``assist_on (bayes)``)."""
    if event.kind not in DETAILED_EVENTS or not event.detail:
        return event.kind
    if event.kind == "switch":
        parts = [p.strip() for p in event.detail.split("->")]
        return "switch " + " -> ".join("none" if p == "-1" else p for p in parts)
    return f"{event.kind} ({event.detail})"


def first_close_s(log: TrialLog) -> float:
    """The time s of the log's first ``close`` event (inf if the hand never closed)."""
    closes = [e.time_s for e in log.events if e.kind == "close"]
    return min(closes) if closes else math.inf


def trial_extent(log: TrialLog) -> FloatArray:
    """(k, 2) world (x, z) points the planar camera must see: the objects' outlines at the first
    and last step, the gripper's geoms (their bounding circles, wrist included) at every step,
    every candidate's outline and trajectory."""
    scene, bank = log.scene, log.plan.bank
    points = []
    poses = log.object_pose if log.object_pose.shape[1:] == (len(scene.objects), 3) else None
    for j, obj in enumerate(scene.objects):
        for pose in (obj.pose,) if poses is None else (poses[0, j], poses[-1, j]):
            points.append(obj.outline_world(pose))
    model, data = scene.model, mujoco.MjData(scene.model)
    geoms = scene.gripper.geom_ids
    around = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])  # (4, 2) x, z
    for qpos in log.qpos:
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        centres, radii = data.geom_xpos[geoms][:, [0, 2]], model.geom_rbound[geoms]
        points.append((centres[:, None, :] + radii[:, None, None] * around).reshape(-1, 2))
    for k, grasp in enumerate(bank.grasps):
        points += gripper_outline(grasp.pose, grasp.open_aperture_m, hand=scene.hand)
        points.append(bank.states[k, : bank.lengths[k], :2])
    return np.concatenate(points)


def planar_trial_camera(log: TrialLog, *, width: int, height: int) -> mujoco.MjvCamera:
    """A free camera looking along +y (the plane face-on, x right, z up) at the model's field of
    view, placed by ``framing_camera`` so that ``trial_extent(log)`` (between the overlays' and
    the props' back faces' depths) fills the frame below the text panel."""
    xz = trial_extent(log)
    points = np.concatenate(
        [
            np.column_stack([xz[:, 0], np.full(len(xz), y), xz[:, 1]])
            for y in (OVERLAY_Y_M - 2 * FRONT_M, PROP_BACK_Y_M)
        ]
    )
    return framing_camera(
        points,
        azimuth_deg=90.0,
        elevation_deg=0.0,
        fovy_deg=float(log.scene.model.vis.global_.fovy),
        aspect=width / height,
        top_reserved=TextPanel.reserved(height, PANEL_LINES),
    )


FRAME_MARGIN = 0.08  # the framed content keeps this fraction of the half-frame clear of each edge


def framing_camera(
    points: FloatArray,
    *,
    azimuth_deg: float,
    elevation_deg: float,
    fovy_deg: float,
    aspect: float,
    top_reserved: float = 0.0,
    margin: float = FRAME_MARGIN,
) -> mujoco.MjvCamera:
    """A free camera looking along (``azimuth_deg``, ``elevation_deg``) (MuJoCo's free-camera
    angles) placed as close as it can be with every point of ``points`` (k, 3) in its frustum:
    ``margin`` of each half-frame kept clear, and the top ``top_reserved`` fraction of the frame
    height too (for the text panel). Exact: each frustum plane's constraint is linear in the
    camera's position."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    f = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    right = np.cross(f, up)
    ty = math.tan(math.radians(fovy_deg) / 2.0) * (1.0 - margin)
    tx = math.tan(math.radians(fovy_deg) / 2.0) * aspect * (1.0 - margin)
    t_top = ty - 2.0 * top_reserved * math.tan(math.radians(fovy_deg) / 2.0)

    def span(e: FloatArray, t_pos: float, t_neg: float) -> tuple[float, float, float]:
        # Each point needs -t_neg depth <= e.v <= t_pos depth (v = p - c, depth = f.v). With
        # g = f.c and a = e.c: t_pos g - a <= m_pos and t_neg g + a <= m_neg (minima over the
        # points), so g <= (m_pos + m_neg) / (t_pos + t_neg): the furthest forward that fits.
        m_pos = float(np.min(t_pos * (pts @ f) - pts @ e))
        m_neg = float(np.min(t_neg * (pts @ f) + pts @ e))
        return (m_pos + m_neg) / (t_pos + t_neg), m_pos, m_neg

    gx, mx_pos, mx_neg = span(right, tx, tx)
    gy, my_pos, my_neg = span(up, t_top, ty)
    g = min(gx, gy)  # the tighter axis decides; on the other, centre the camera in its slack
    a = 0.5 * ((tx * g - mx_pos) + (mx_neg - tx * g))
    b = 0.5 * ((t_top * g - my_pos) + (my_neg - ty * g))
    position = a * right + b * up + g * f
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation = float(azimuth_deg), float(elevation_deg)
    cam.distance = max(float(np.mean((pts - position) @ f)), 1e-3)
    cam.lookat[:] = position + cam.distance * f
    return cam


def trial_frames(
    log: TrialLog,
    *,
    width: int = 640,
    height: int = 480,
    camera: str | mujoco.MjvCamera | None = None,
    every: int = 1,
    overlays: bool = True,
    shadows: bool = False,
    antialias: bool = False,
) -> Iterator[NDArray[np.uint8]]:
    """(height, width, 3) uint8 frames of steps 0, every, 2 every, ... of ``log`` (see
    ``TrialRenderer``), rendered here. Arguments are checked now; the renderer is freed when the
    generator is exhausted or closed (``contextlib.closing`` it if you may stop early)."""
    every = _check_int("every", every, lo=1)
    renderer = TrialRenderer(
        log,
        width=width,
        height=height,
        camera=camera,
        overlays=overlays,
        shadows=shadows,
        antialias=antialias,
    )
    return _frames(renderer, every)


def _frames(renderer: TrialRenderer, every: int) -> Iterator[NDArray[np.uint8]]:
    with renderer:
        for i in range(0, len(renderer.log), every):
            yield renderer.frame(i)


class Mp4Writer:
    """Context-managed H.264 (yuv420p) MP4 writer of (height, width, 3) uint8 RGB frames through
    ``imageio_ffmpeg``. Frames go to ``<stem>.<pid>.partial.mp4`` (one per process: two writers of
    one path never share it), renamed to ``path`` on a clean exit and deleted on an error, so
    ``path`` never holds a truncated video. Sizes must be even."""

    def __init__(self, path: str | Path, *, width: int, height: int, fps: float) -> None:
        import imageio_ffmpeg

        self.path, self.size, self.count = _check_path(path), _check_even(width, height), 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f"{self.path.stem}.{os.getpid()}.partial.mp4")
        # macro_block_size=1: ffmpeg never rescales (yuv420p itself needs even sizes). x264's
        # veryfast preset: 6 instead of 11 ms of CPU a 640x480 frame (the default, medium), files
        # no larger at the same quality (crf 25) for these mostly still, flat-shaded frames.
        self._writer: Any = imageio_ffmpeg.write_frames(
            str(self._tmp),
            self.size,
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            macro_block_size=1,
            output_params=["-preset", "veryfast"],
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


Progress = Callable[[int, int], None]


def render_trial(
    log: TrialLog,
    path: str | Path,
    *,
    width: int = 640,
    height: int = 480,
    fps: float | None = None,
    camera: str | mujoco.MjvCamera | None = None,
    every: int = 1,
    shadows: bool = False,
    antialias: bool = False,
    workers: int | None = None,
    progress: Progress | None = None,
) -> Path:
    """Write an H.264 MP4 of ``log`` (every ``every``-th step, with overlays) to ``path`` (.mp4,
    folders created); ``fps`` defaults to real time, 1 / (every * dt_s): one frame per control
    step at ``every=1``. Width and height must be even (yuv420p). ``camera``, ``shadows``,
    ``antialias``: see ``TrialRenderer``. ``workers``: processes rendering frames (1: here;
    None: ``auto_workers``). ``progress(done, total)`` is called with 0 frames done, then after
    each frame written. Returns the path."""
    _check_log(log)
    path, every = _check_path(path), _check_int("every", every, lo=1)
    width, height = _check_even(width, height)
    camera = _check_camera(log, camera, width, height)
    factory = functools.partial(
        TrialRenderer, log, width=width, height=height, camera=camera, shadows=shadows, antialias=antialias
    )
    return write_frames(
        log,
        path,
        factory,
        width=width,
        height=height,
        fps=fps,
        every=every,
        workers=workers,
        progress=progress,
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
    workers: int | None = 1,
    progress: Progress | None = None,
) -> Path:
    """Encode every ``every``-th step of ``log`` as rendered by ``make_renderer()`` (a picklable
    factory of a context manager with ``frame(i)``, (height, width, 3) uint8, whose arguments
    were checked) to the checked ``path`` through ``frame_workers.FrameStream``; ``fps`` (real
    time if None), ``workers`` and ``progress`` checked here. Either world's trial video."""
    if fps is None:
        fps = 1.0 / (every * log.dt_s)
    elif isinstance(fps, bool) or not isinstance(fps, numbers.Real):
        raise InvalidTypeError(f"fps must be a number (frames per second) or None; got {fps!r}")
    elif not 0.0 < float(fps) <= 1000.0:
        raise InvalidArgumentError(f"fps must be in (0, 1000] frames per second; got {fps!r}")
    if progress is not None and not callable(progress):
        raise InvalidTypeError(
            f"progress must be None or a callable (done, total); got {type(progress).__name__}"
        )
    steps = range(0, len(log), every)
    n = len(steps)
    workers = auto_workers(n, width, height) if workers is None else _check_int("workers", workers, lo=1)
    log_.info("rendering %d frames (%dx%d, %.4g fps, %d workers) to %s", n, width, height, fps, workers, path)
    start = perf_counter()
    with (
        Mp4Writer(path, width=width, height=height, fps=float(fps)) as writer,
        FrameStream(make_renderer, steps, workers=workers, frame_bytes=width * height * 3) as frames,
    ):
        if progress is not None:
            progress(0, n)
        for rgb in frames:
            writer.write(rgb)
            if progress is not None:
                progress(writer.count, n)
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


def _check_camera(log: TrialLog, camera: object, width: object, height: object) -> str | mujoco.MjvCamera:
    """The planar trial's camera: ``planar_trial_camera`` for None, else ``camera`` checked."""
    return check_trial_camera(log, camera, width, height, default="front", frame=planar_trial_camera)


def check_trial_camera(
    log: TrialLog,
    camera: object,
    width: object,
    height: object,
    *,
    default: str,
    frame: Callable[..., mujoco.MjvCamera],
) -> str | mujoco.MjvCamera:
    """``camera`` checked for a ``width`` x ``height`` view of ``log``'s scene; for None the
    framing ``frame(log, width=, height=)`` (the size checked first on the model's ``default``
    camera, before the framing is worked out). Either world's."""
    if camera is not None and not isinstance(camera, str | mujoco.MjvCamera):
        raise InvalidTypeError(
            f"camera must be None (framed on the trial), a camera name (str) or a mujoco.MjvCamera; "
            f"got {type(camera).__name__}"
        )
    w, h = _check_int("width", width), _check_int("height", height)
    if camera is None:
        check_view(log.scene, w, h, default)
        camera = frame(log, width=w, height=h)
    return check_view(log.scene, w, h, camera)


def _check_step(log: TrialLog, i: object) -> int:
    if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= int(i) < len(log):
        raise InvalidArgumentError(f"step must be an integer in [0, {len(log)}); got {i!r}")
    return int(i)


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
