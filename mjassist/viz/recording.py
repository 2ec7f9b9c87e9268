"""Rerun recordings of trials: ``record_trial(log, "trial.rrd")`` writes one ``.rrd`` file, no viewer.

Each file is written by its own ``rerun.RecordingStream`` (never the global one). Everything on a
timeline is on ``sim_time``, a duration in s from the trial's start (``log.time_s``); the wall-clock
``log_time`` and ``log_tick`` timelines are off. The world plane is drawn in a 2D view: world (x, z)
m is logged as rerun 2D (x, -z) m, because 2D views point y down; so z is up on screen. Candidate
index k is the column of ``log.costs``, i.e. the index into ``log.plan.bank``.

Entity paths (static: logged once, timeless; step: one row per control step):

- ``/trial``: TextDocument (static), markdown summary (mode, operator, target, intended, sizes).
- ``/world/floor``: LineStrips2D (static), the floor line z = 0.
- ``/world/objects/<name>``: LineStrips2D, closed outline at step 0 and at every step the object
  moved (``qpos`` replayed with ``mj_kinematics``); the target is gold, thicker, labelled.
- ``/world/features/points``: Points2D (static), sensed surface points coloured by curvature.
- ``/world/features/normals``: Arrows2D (static), outward normals ``NORMAL_TICK_M`` long.
- ``/world/candidates/<k>``: LineStrips2D (static), the gripper at candidate k's grasp pose and
  contact aperture; the intended one thicker and labelled.
- ``/world/trajectories/<k>``: LineStrips2D (static), trajectory k's valid waypoints.
- ``/world/gripper/tcp``: Points2D (step), the TCP position. ``/world/gripper/outline``:
  LineStrips2D (step), the gripper at ``tcp_pose`` with ``aperture_m``.
- ``/world/input/user``, ``/world/input/command``: Arrows2D (step) at the TCP, the user's velocity
  and the commanded (vx, vz), drawn ``ARROW_S`` seconds of motion long.
- ``/intent/cost/<k>``, ``/intent/belief/<k>``: Scalars (step), candidate k's cost and belief.
- ``/intent/selected``: Scalars (step), the selected candidate, -1 for none.
- ``/assist/weight``: Scalars (step), the assistance weight in [0, 1].
- ``/events``: TextLog at each event's time, ``"<kind>: <detail>"``.
- ``/camera/frame``: Image (step, only with ``frames``), the rendered RGB frame.

The default blueprint: the world view (over the camera view, if frames were given) on the left;
cost, belief, and selected + weight time series and a tab of events / trial summary on the right.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Sized
from pathlib import Path
from types import TracebackType

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.trial_log import TrialLog
from mjassist.viz.render import NORMAL_TICK_M, curvature_rgba, gripper_outline
from mjassist.viz.video import ARROW_S

logger = logging.getLogger(__name__)

TIMELINE = "sim_time"
MOVE_TOLERANCE = 1e-6  # an object is re-logged once its pose changed by more (m or rad)
FLOOR_HALF_WIDTH_M = 0.4
VIEW_X_M, VIEW_Z_M = (-0.4, 0.4), (-0.05, 0.5)  # the world view's default bounds
TARGET_RGB = np.array([255, 190, 0], np.uint8)
TAB10 = "1f77b4 ff7f0e 2ca02c d62728 9467bd 8c564b e377c2 7f7f7f bcbd22 17becf"
PALETTE = np.array([bytes.fromhex(h) for h in TAB10.split()]).view(np.uint8).reshape(-1, 3)  # candidate k
THIN, THICK = rr.Radius.ui_points(1.0), rr.Radius.ui_points(2.5)


def _xy(points_xz: FloatArray) -> FloatArray:
    """World (..., 2) (x, z) to rerun 2D (x, -z)."""
    return np.asarray(points_xz, np.float64)[..., :2] * np.array([1.0, -1.0])


def _check_path(path: object) -> Path:
    if not isinstance(path, str | Path):
        raise InvalidTypeError(f"path must be a str or Path ending in .rrd; got {type(path).__name__}")
    if Path(path).suffix != ".rrd":
        raise InvalidArgumentError(f"path must end in .rrd; got {str(path)!r}")
    return Path(path)


def _check_frames(frames: object, n: int) -> None:
    """What can be checked before writing: an array's shape and dtype, a sized iterable's count."""
    if frames is None:
        return
    if isinstance(frames, str | bytes) or not isinstance(frames, Iterable):
        raise InvalidTypeError(f"frames must be an iterable of (H, W, 3) uint8 images; got {type(frames)}")
    if isinstance(frames, np.ndarray) and (
        frames.ndim != 4 or frames.shape[3] != 3 or frames.dtype != np.uint8
    ):
        raise InvalidArgumentError(f"frames must be ({n}, H, W, 3) uint8; got {frames.shape} {frames.dtype}")
    if isinstance(frames, Sized) and len(frames) != n:
        raise InvalidArgumentError(f"frames must hold one image per step ({n}); got {len(frames)}")


def replay_object_poses(log: TrialLog) -> FloatArray:
    """(n, n_objects, 3) object poses (x, z, theta) per step, from ``log.qpos`` on a private MjData."""
    scene = log.scene
    data = mujoco.MjData(scene.model)
    poses = np.empty((len(log), len(scene.objects), 3))
    for i, qpos in enumerate(log.qpos):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(scene.model, data)
        poses[i] = scene.object_poses(data)
    return poses


def trial_blueprint(*, camera: bool = False) -> rrb.Blueprint:
    """The default layout: world view (and camera) left; time series, events and summary right."""
    bounds = rrb.VisualBounds2D(x_range=VIEW_X_M, y_range=(-VIEW_Z_M[1], -VIEW_Z_M[0]))
    world: rrb.Container | rrb.View = rrb.Spatial2DView(
        origin="/world", name="World (x right, z up, m)", visual_bounds=bounds
    )
    if camera:
        world = rrb.Vertical(world, rrb.Spatial2DView(origin="/camera", name="Camera"), row_shares=[3, 2])
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin="/intent/cost", name="Cost per candidate"),
        rrb.TimeSeriesView(origin="/intent/belief", name="Belief per candidate"),
        rrb.TimeSeriesView(name="Selected, weight", contents=["/intent/selected", "/assist/weight"]),
        rrb.Tabs(rrb.TextLogView(origin="/events", name="Events"), rrb.TextDocumentView(origin="/trial")),
    )
    return rrb.Blueprint(
        rrb.Horizontal(world, plots, column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )


def open_stream(path: Path, application_id: str, blueprint: rrb.Blueprint) -> rr.RecordingStream:
    """A private recording stream saving to ``path`` (folders created) with ``blueprint``, on the
    ``sim_time`` timeline only (wall-clock ``log_time`` and ``log_tick`` off)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = rr.RecordingStream(application_id)
    stream.set_log_time_enabled(False)
    stream.set_log_tick_enabled(False)
    stream.save(path, default_blueprint=blueprint)
    return stream


class TrialRecording:
    """A ``.rrd`` file being written by a private ``rerun.RecordingStream``; closing it flushes
    and disconnects, after which the file is complete. Folders are created.

    >>> with TrialRecording("out/trial.rrd") as rec:
    ...     rec.log_trial(log)
    """

    def __init__(self, path: str | Path, *, application_id: str = "mjassist", camera: bool = False) -> None:
        if not isinstance(application_id, str) or not application_id:
            raise InvalidArgumentError(f"application_id must be a non-empty str; got {application_id!r}")
        self.path = _check_path(path)
        self.stream = open_stream(self.path, application_id, trial_blueprint(camera=camera))
        self._open = True

    def __enter__(self) -> TrialRecording:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        if self._open:
            self._open = False
            self.stream.flush()
            self.stream.disconnect()

    def log_trial(self, log: TrialLog, frames: Iterable[NDArray[np.uint8]] | None = None) -> None:
        """Log the whole trial; ``frames``: one (H, W, 3) uint8 image per step, or None."""
        if not isinstance(log, TrialLog):
            raise InvalidTypeError(f"log must be a TrialLog; got {type(log).__name__}")
        _check_frames(frames, len(log))
        target = log.scene.objects[log.target_object].name if log.target_object >= 0 else "none"
        self.stream.send_recording_name(f"{log.mode} / {log.operator} / target {target}")
        self._log_static(log, target)
        self._log_objects(log)
        self._log_steps(log)
        if frames is not None:
            self._log_frames(log.time_s, frames)

    def _log_static(self, log: TrialLog, target: str) -> None:
        s, f, bank = self.stream, log.features, log.plan.bank
        summary = (
            f"mode `{log.mode}`, operator `{log.operator}`, target `{target}`, intended candidate "
            f"{log.intended}; {len(log)} steps of {log.dt_s} s, {len(bank)} candidates, {len(f)} features"
        )
        s.log("/trial", rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN), static=True)
        floor = _xy(np.array([[-FLOOR_HALF_WIDTH_M, 0.0], [FLOOR_HALF_WIDTH_M, 0.0]]))
        s.log("/world/floor", rr.LineStrips2D([floor], colors=[120, 120, 120], radii=THIN), static=True)
        points = rr.Points2D(_xy(f.points), colors=curvature_rgba(f.curvature))
        s.log("/world/features/points", points, static=True)
        normals = rr.Arrows2D(origins=_xy(f.points), vectors=_xy(NORMAL_TICK_M * f.normals), radii=THIN)
        s.log("/world/features/normals", normals, static=True)
        for k, grasp in enumerate(bank.grasps):
            mine = k == log.intended
            rgb, radius = PALETTE[k % len(PALETTE)], THICK if mine else THIN
            label = f"{k} (intended)" if mine else str(k)
            strips = [_xy(p) for p in gripper_outline(grasp.pose, grasp.aperture_m)]
            candidate = rr.LineStrips2D(strips, colors=rgb, radii=radius, labels=label)
            s.log(f"/world/candidates/{k}", candidate, static=True)
            path = _xy(bank.states[k, : bank.lengths[k]])
            s.log(f"/world/trajectories/{k}", rr.LineStrips2D([path], colors=rgb, radii=radius), static=True)
            for series in ("cost", "belief"):
                style = rr.SeriesLines(colors=rgb, names=label, widths=2.5 if mine else 1.5)
                s.log(f"/intent/{series}/{k}", style, static=True)
        step = rr.components.InterpolationMode.StepAfter
        s.log("/intent/selected", rr.SeriesLines(names="selected", interpolation_mode=step), static=True)
        s.log("/assist/weight", rr.SeriesLines(names="weight"), static=True)

    def _log_objects(self, log: TrialLog) -> None:
        s, model, time_s = self.stream, log.scene.model, log.time_s
        poses = replay_object_poses(log)
        for j, obj in enumerate(log.scene.objects):
            keep, last = [0], poses[0, j]
            for i in range(1, len(log)):
                if np.abs(poses[i, j] - last).max() > MOVE_TOLERANCE:
                    keep.append(i)
                    last = poses[i, j]
            path = f"/world/objects/{obj.name}"
            style = rr.LineStrips2D.from_fields(
                colors=model.geom_rgba[obj.geom_ids[0]], radii=THIN
            )  # floats 0-1
            if j == log.target_object:
                style = rr.LineStrips2D.from_fields(colors=TARGET_RGB, radii=THICK, labels="target")
            s.log(path, style, static=True)
            strips = [_xy(np.vstack([o, o[:1]])) for o in (obj.outline_world(poses[i, j]) for i in keep)]
            times = [rr.TimeColumn(TIMELINE, duration=time_s[keep])]
            s.send_columns(path, times, rr.LineStrips2D.columns(strips=strips))

    def _log_steps(self, log: TrialLog) -> None:
        s = self.stream
        times = [rr.TimeColumn(TIMELINE, duration=log.time_s)]
        tcp = _xy(log.tcp_pose)
        s.log("/world/gripper/tcp", rr.Points2D.from_fields(colors=[0, 0, 0], radii=THICK), static=True)
        s.send_columns("/world/gripper/tcp", times, rr.Points2D.columns(positions=tcp))
        outlines = [gripper_outline(pose, a) for pose, a in zip(log.tcp_pose, log.aperture_m, strict=True)]
        strips = rr.LineStrips2D.columns(strips=[_xy(p) for step in outlines for p in step])
        style = rr.LineStrips2D.from_fields(colors=[40, 40, 40], radii=THICK)
        s.log("/world/gripper/outline", style, static=True)
        s.send_columns("/world/gripper/outline", times, strips.partition([len(step) for step in outlines]))
        inputs = (("user", log.user_velocity, [0, 200, 255]), ("command", log.command[:, :2], [255, 60, 200]))
        for name, velocity, rgb in inputs:
            s.log(f"/world/input/{name}", rr.Arrows2D.from_fields(colors=rgb, radii=THIN), static=True)
            arrows = rr.Arrows2D.columns(origins=tcp, vectors=_xy(ARROW_S * velocity))
            s.send_columns(f"/world/input/{name}", times, arrows)
        for k in range(log.costs.shape[1]):
            s.send_columns(f"/intent/cost/{k}", times, rr.Scalars.columns(scalars=log.costs[:, k]))
            s.send_columns(f"/intent/belief/{k}", times, rr.Scalars.columns(scalars=log.belief[:, k]))
        s.send_columns("/intent/selected", times, rr.Scalars.columns(scalars=log.selected.astype(np.float64)))
        s.send_columns("/assist/weight", times, rr.Scalars.columns(scalars=log.weight))
        if log.events:
            warn = {"timeout", "no_candidates"}
            text = [f"{e.kind}: {e.detail}" if e.detail else e.kind for e in log.events]
            level = [rr.TextLogLevel.WARN if e.kind in warn else rr.TextLogLevel.INFO for e in log.events]
            event_times = [rr.TimeColumn(TIMELINE, duration=[e.time_s for e in log.events])]
            s.send_columns("/events", event_times, rr.TextLog.columns(text=text, level=level))

    def _log_frames(self, time_s: FloatArray, frames: Iterable[NDArray[np.uint8]]) -> None:
        n, shape, count = len(time_s), None, 0
        for i, frame in enumerate(frames):
            image = np.asarray(frame)
            if i >= n:
                raise InvalidArgumentError(f"frames must hold one image per step ({n}); got more")
            if image.dtype != np.uint8 or image.shape[2:] != (3,) or shape not in (None, image.shape):
                want = "(H, W, 3) uint8" if shape is None else f"{shape} uint8 like frame 0"
                raise InvalidArgumentError(f"frames[{i}] must be {want}; got {image.shape} {image.dtype}")
            shape, count = image.shape, i + 1
            self.stream.set_time(TIMELINE, duration=float(time_s[i]))
            self.stream.log("/camera/frame", rr.Image(image))
        self.stream.reset_time()
        if count != n:
            raise InvalidArgumentError(f"frames must hold one image per step ({n}); got {count}")


def record_trial(
    log: TrialLog,
    path: str | Path,
    *,
    frames: Iterable[NDArray[np.uint8]] | None = None,
    application_id: str = "mjassist",
) -> Path:
    """Record ``log`` to the ``.rrd`` file ``path`` (folders created) and return the path.

    ``frames``: one (H, W, 3) uint8 image per step (an (n, H, W, 3) array or any iterable), or
    None. Bad input raises before anything is written; a frame found bad mid-way removes the file."""
    path = _check_path(path)
    if not isinstance(log, TrialLog):
        raise InvalidTypeError(f"log must be a TrialLog; got {type(log).__name__}")
    _check_frames(frames, len(log))
    start = time.perf_counter()
    try:
        with TrialRecording(path, application_id=application_id, camera=frames is not None) as rec:
            rec.log_trial(log, frames)
    except Exception:
        path.unlink(missing_ok=True)
        raise
    logger.info("recorded %d steps to %s in %.2f s", len(log), path, time.perf_counter() - start)
    return path
