"""Rerun recordings of trials: ``record_trial(log, "trial.rrd", video="trial.mp4")`` writes one
``.rrd`` file, no viewer.

Each file is written by its own ``rerun.RecordingStream`` (never the global one), to a temporary
file beside the target that is renamed onto it only once complete (``AtomicRecording``): an
interrupted write leaves an earlier file at that path whole, and writing again (say with the video,
once it is rendered) replaces the file whole. Everything on a timeline is on ``sim_time``, a
duration in s from the trial's start (``log.time_s``); the wall-clock ``log_time`` and ``log_tick``
timelines are off. The world plane is drawn in a 2D view: world (x, z) m is logged as rerun 2D
(x, -z) m, because 2D views point y down; so z is up on screen. Candidate index k is the column of
``log.costs``, i.e. the index into ``log.plan.bank``.

Entity paths (static: logged once, timeless; step: one row per control step), in both worlds:

- ``/trial``: TextDocument (static), markdown: the outcome, a summary and the tables of
  ``metrics`` and ``strict_metrics``; AnyValues (static): ``outcome`` and every metric by name
  (the strict ones prefixed ``strict_``).
- ``/step``: AnyValues (step): ``phase`` and ``mode`` (``log.phases``, ``log.modes``), ``key``
  (the held key as text, e.g. ``"6 right"``) and ``key_code`` (``log.key``).
- ``/events``: TextLog at each event's time, ``"<kind>: <detail>"`` (a switch's ``"from 3 to 5"``),
  levelled: WARN for timeout, no_candidates and abandoned, DEBUG for engage, release and contact,
  INFO otherwise. ``/events/phase``: TextLog (DEBUG) where the phase changes.
- ``/video``: AssetVideo (static) of the trial's MP4 and a VideoFrameReference per video frame at
  the ``sim_time`` of the step it shows (only with ``video``).
- ``/intent/cost/<k>``, ``/intent/belief/<k>``: Scalars (step), candidate k's cost and belief.
- ``/intent/selected``: Scalars (step), the selected candidate, -1 for none.
- ``/assist/weight``: Scalars (step), the assistance weight in [0, 1].

Planar only:

- ``/world/floor``: LineStrips2D (static), the floor line z = 0.
- ``/world/objects/<name>``: LineStrips2D, closed outline at step 0 and at every step the object
  moved (``qpos`` replayed with ``mj_kinematics``); the target is gold, thicker, labelled.
- ``/world/features/points``: Points2D (static), sensed surface points coloured by curvature.
- ``/world/features/normals``: Arrows2D (static), outward normals ``NORMAL_TICK_M`` long.
- ``/world/candidates/<k>``: LineStrips2D (static), the gripper at candidate k's grasp pose and
  contact aperture, labelled with k (shown); the intended one thicker, labelled ``"k intended"``.
- ``/world/trajectories/<k>``: LineStrips2D (static), trajectory k's valid waypoints.
- ``/world/gripper/tcp``: Points2D (step), the TCP position. ``/world/gripper/outline``:
  LineStrips2D (step), the gripper at ``tcp_pose`` with ``aperture_m``.
- ``/world/input/user``, ``/world/input/command``: Arrows2D (step) at the TCP, the user's velocity
  and the commanded (vx, vz), drawn ``ARROW_S`` seconds of motion long.

The default blueprint: the world view, the video beside it (if given), then the cost, belief and
selected + weight time series over tabs of events, per-step values and the trial's document.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
from pathlib import Path
from types import TracebackType

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjassist.arrays import FloatArray, IntArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.metrics import TrialMetrics, metrics
from mjassist.experiment.strict import StrictMetrics, strict_metrics
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.outputs import atomic_path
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
PLANAR_KEY_WORDS = {  # the keypad digit's direction in the plane (operators.DIRECTIONS)
    8: "up",
    2: "down",
    4: "left",
    6: "right",
    7: "up-left",
    9: "up-right",
    1: "down-left",
    3: "down-right",
}
WARN_EVENTS = frozenset({"timeout", "no_candidates", "abandoned"})
DEBUG_EVENTS = frozenset({"engage", "release", "contact"})  # the assistant's frequent chatter


def _xy(points_xz: FloatArray) -> FloatArray:
    """World (..., 2) (x, z) to rerun 2D (x, -z)."""
    return np.asarray(points_xz, np.float64)[..., :2] * np.array([1.0, -1.0])


def _check_path(path: object) -> Path:
    """``path`` as a Path if it is a str or Path ending in .rrd whose folder exists or can be made."""
    if not isinstance(path, str | Path):
        raise InvalidTypeError(f"path must be a str or Path ending in .rrd; got {type(path).__name__}")
    if Path(path).suffix != ".rrd":
        raise InvalidArgumentError(f"path must end in .rrd; got {str(path)!r}")
    ancestor = Path(path).parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InvalidArgumentError(
            f"cannot make the folder of {str(path)!r}: {str(ancestor)!r} is not a folder"
        )
    return Path(path)


def _check_application_id(application_id: object) -> str:
    if not isinstance(application_id, str) or not application_id:
        raise InvalidArgumentError(f"application_id must be a non-empty str; got {application_id!r}")
    return application_id


def planar_key_label(code: int) -> str:
    """A planar log's key (the keypad digit held, 5 = none) as text: ``"6 right"``, ``"none"``."""
    code = int(code)
    if code == 5:
        return "none"
    return f"{code} {PLANAR_KEY_WORDS[code]}" if code in PLANAR_KEY_WORDS else f"?{code}"


def event_text(event: Event) -> str:
    """``"<kind>: <detail>"`` (or the kind alone); a switch's ``"a -> b"`` reads ``"from a to b"``."""
    detail = event.detail
    parts = detail.split(" -> ")
    if event.kind == "switch" and len(parts) == 2:
        a, b = ("none" if p.strip() == "-1" else p.strip() for p in parts)
        detail = f"from {a} to {b}"
    return f"{event.kind}: {detail}" if detail else event.kind


def event_level(kind: str) -> rr.TextLogLevel:
    """The rerun ``TextLogLevel`` of an event kind (see the module docstring)."""
    if kind in WARN_EVENTS:
        return rr.TextLogLevel.WARN
    return rr.TextLogLevel.DEBUG if kind in DEBUG_EVENTS else rr.TextLogLevel.INFO


@dataclasses.dataclass(frozen=True)
class TrialVideo:
    """A trial's MP4 as a rerun ``AssetVideo`` and its frames' presentation timestamps (k,) ns."""

    path: Path
    asset: rr.AssetVideo
    timestamps_ns: IntArray

    @classmethod
    def read(cls, video: object) -> TrialVideo:
        """Load the MP4 at ``video`` (str or Path); InvalidArgumentError if it is not a readable MP4."""
        if not isinstance(video, str | Path):
            raise InvalidTypeError(
                f"video must be None or the path of the trial's .mp4; got {type(video).__name__}"
            )
        path = Path(video)
        if path.suffix.lower() != ".mp4":
            raise InvalidArgumentError(
                f"video must be an .mp4 file (render_trial's output); got {str(path)!r}"
            )
        if not path.is_file():
            raise InvalidArgumentError(f"video {str(path)!r} does not exist")
        asset = rr.AssetVideo(path=path)
        try:
            stamps = np.asarray(asset.read_frame_timestamps_nanos(), dtype=np.int64)
        except RuntimeError as e:  # rerun's MP4 parser: "MP4 error: ..."
            raise InvalidArgumentError(f"video {str(path)!r} is not a readable MP4: {e}") from e
        if len(stamps) == 0:
            raise InvalidArgumentError(f"video {str(path)!r} has no frames")
        return cls(path, asset, stamps)

    def frame_steps(self, log: TrialLog) -> IntArray:
        """(k,) the step each frame shows. The video must run in real time from step 0 to the end,
        every ``e``-th step (as ``render_trial`` writes it at its default fps), so frame j shows
        the step at its presentation time; InvalidArgumentError for any other video."""
        n, dt_s = len(log), log.dt_s
        t_s = (self.timestamps_ns - self.timestamps_ns[0]) * 1e-9
        steps = np.clip(np.searchsorted(log.time_s, t_s - 0.5 * dt_s), 0, max(n - 1, 0))
        every = np.diff(steps)
        on_steps = n > 0 and bool(np.all(np.abs(log.time_s[steps] - t_s) <= 0.25 * dt_s))
        # a uniform stride that reaches the last step: a video of this trial, not of a shorter one
        uniform = len(steps) == 1 or (every.min() > 0 and every.min() == every.max())
        covers = len(steps) == 1 or steps[-1] + every[0] >= n
        if not (on_steps and uniform and covers):
            raise InvalidArgumentError(
                f"video {str(self.path)!r} ({len(steps)} frames over {t_s[-1]:.3f} s) does not show "
                f"this trial's {n} steps of {dt_s} s in real time: give the video rendered from "
                "this log at the default fps (render_trial, render_spatial_trial)"
            )
        return steps


def trial_markdown(log: TrialLog, summary: str) -> tuple[str, TrialMetrics, StrictMetrics | None]:
    """The trial's document (the outcome, ``summary`` and both metrics' tables) and the metrics;
    strict metrics are None (and the document says why) for logs without object poses."""
    m = metrics(log)
    try:
        strict: StrictMetrics | None = strict_metrics(log)
        why = ""
    except InvalidArgumentError as e:  # a log made before object poses were recorded
        strict, why = None, str(e)
    abandoned = log.events_of("abandoned")
    reason = f" ({abandoned[0].detail})" if m.outcome == "abandoned" and abandoned[0].detail else ""
    lines = [f"# Outcome: {m.outcome}{reason}", "", summary, "", "## Trial metrics (`metrics`)", ""]
    lines += _table(m.as_dict())
    lines += ["", "## Strict metrics (`strict_metrics`, the evaluation protocol)", ""]
    lines += _table(strict.as_dict()) if strict is not None else [f"Not available: {why}."]
    return "\n".join(lines) + "\n", m, strict


def _table(values: dict[str, object]) -> list[str]:
    def text(v: object) -> str:
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return "n/a" if math.isnan(v) else f"{v:.4g}"
        return f"`{v}`" if isinstance(v, str) else str(v)

    return ["| metric | value |", "|---|---|", *(f"| `{k}` | {text(v)} |" for k, v in values.items())]


def trial_blueprint(world: rrb.View, *, video: bool, series: tuple[rrb.View, ...] = ()) -> rrb.Blueprint:
    """``world`` left, the video beside it (if any), then the time series (cost, belief,
    selected + weight, and ``series``) over tabs of events, steps and the trial's document."""
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin="/intent/cost", name="Cost per candidate"),
        rrb.TimeSeriesView(origin="/intent/belief", name="Belief per candidate"),
        rrb.TimeSeriesView(name="Selected, weight", contents=["/intent/selected", "/assist/weight"]),
        *series,
        rrb.Tabs(
            rrb.TextLogView(origin="/events", name="Events"),
            rrb.DataframeView(
                origin="/step",
                name="Steps (phase, mode, key)",
                query=rrb.archetypes.DataframeQuery(timeline=TIMELINE, auto_scroll=True),  # track the cursor
            ),
            rrb.TextDocumentView(origin="/trial", name="Outcome, metrics"),
        ),
    )
    columns: list[rrb.View | rrb.Container] = [world]
    if video:
        columns.append(rrb.Spatial2DView(origin="/video", name="Video"))
    columns.append(plots)
    return rrb.Blueprint(
        rrb.Horizontal(*columns, column_shares=[3, 3, 2] if video else [3, 2]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )


def planar_blueprint(*, video: bool = False) -> rrb.Blueprint:
    """The planar trial's layout (``trial_blueprint`` with the 2D world view)."""
    bounds = rrb.VisualBounds2D(x_range=VIEW_X_M, y_range=(-VIEW_Z_M[1], -VIEW_Z_M[0]))
    world = rrb.Spatial2DView(origin="/world", name="World (x right, z up, m)", visual_bounds=bounds)
    return trial_blueprint(world, video=video)


class _AbortedError(Exception):
    """What ``AtomicRecording.abort`` hands ``atomic_path`` so that it drops the file."""


class AtomicRecording:
    """A ``.rrd`` file being written by a private ``rerun.RecordingStream`` (``sim_time`` only)
    to a temporary file beside ``path``: a clean close flushes it and renames it onto ``path``;
    leaving the ``with`` block by an exception (Ctrl-C included) or ``abort()`` deletes it, so
    ``path`` only ever holds a complete file. Folders are created."""

    def __init__(self, path: str | Path, application_id: str, blueprint: rrb.Blueprint) -> None:
        self.path = _check_path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stack = contextlib.ExitStack()
        tmp = self._stack.enter_context(atomic_path(self.path))
        try:
            self.stream = rr.RecordingStream(_check_application_id(application_id))
            self.stream.set_log_time_enabled(False)
            self.stream.set_log_tick_enabled(False)
            self.stream.save(tmp, default_blueprint=blueprint)
        except BaseException as e:
            self._stack.__exit__(type(e), e, e.__traceback__)
            raise
        self._open = True

    def __enter__(self) -> AtomicRecording:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._finish(exc)

    def close(self) -> None:
        """Finish the file and move it to ``path`` (idempotent)."""
        self._finish(None)

    def abort(self) -> None:
        """Drop what was written; ``path`` keeps what it held before (idempotent)."""
        self._finish(_AbortedError())

    def _finish(self, exc: BaseException | None) -> None:
        if not self._open:
            return
        self._open = False
        try:
            self.stream.flush()
            self.stream.disconnect()
        except BaseException as e:
            exc = exc or e
            raise
        finally:
            if exc is None:
                self._stack.close()  # fsync and rename onto path
            else:  # atomic_path removes its temporary file and does not rename
                self._stack.__exit__(type(exc), exc, exc.__traceback__)


def log_trial_annotations(
    stream: rr.RecordingStream, log: TrialLog, summary: str, keys: list[str], video: TrialVideo | None
) -> str:
    """What both worlds log alike: the document and metrics at ``/trial``, the per-step values at
    ``/step`` (``keys``: (n,) the held keys as text), the events and the video; returns the outcome."""
    document, m, strict = trial_markdown(log, summary)
    stream.log("/trial", rr.TextDocument(document, media_type=rr.MediaType.MARKDOWN), static=True)
    values = m.as_dict() | {f"strict_{k}": v for k, v in (strict.as_dict() if strict else {}).items()}
    stream.log("/trial", rr.AnyValues(**values), static=True)  # type: ignore[arg-type]  # str, bool, numbers
    times = [rr.TimeColumn(TIMELINE, duration=log.time_s)]
    phases, modes = log.phases, log.modes
    step_values = rr.AnyValues.columns(phase=phases, mode=modes, key=keys, key_code=log.key)
    stream.send_columns("/step", times, step_values)
    changed = np.flatnonzero((phases != np.r_[[""], phases[:-1]]) & (phases != ""))
    if len(changed):
        text = [f"phase: {phases[i - 1]} -> {phases[i]}" if i else f"phase: {phases[i]}" for i in changed]
        rows = rr.TextLog.columns(text=text, level=[rr.TextLogLevel.DEBUG] * len(text))
        stream.send_columns("/events/phase", [rr.TimeColumn(TIMELINE, duration=log.time_s[changed])], rows)
    if log.events:
        rows = rr.TextLog.columns(
            text=[event_text(e) for e in log.events], level=[event_level(e.kind) for e in log.events]
        )
        event_times = [rr.TimeColumn(TIMELINE, duration=[e.time_s for e in log.events])]
        stream.send_columns("/events", event_times, rows)
    if video is not None:
        stream.log("/video", video.asset, static=True)
        frame_times = [rr.TimeColumn(TIMELINE, duration=log.time_s[video.frame_steps(log)])]
        stamps = video.timestamps_ns.astype("timedelta64[ns]")
        stream.send_columns("/video", frame_times, rr.VideoFrameReference.columns(timestamp=stamps))
    return m.outcome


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


class TrialRecording(AtomicRecording):
    """A planar trial's ``.rrd`` file being written (see ``AtomicRecording``); ``video``: the
    trial's MP4 (read now, matched to the log's steps by ``log_trial``), or None.

    >>> with TrialRecording("out/trial.rrd", video="out/trial.mp4") as rec:
    ...     rec.log_trial(log)
    """

    def __init__(
        self,
        path: str | Path,
        *,
        application_id: str = "mjassist",
        video: str | Path | TrialVideo | None = None,
    ) -> None:
        _check_path(path)
        _check_application_id(application_id)
        self.video = video if video is None or isinstance(video, TrialVideo) else TrialVideo.read(video)
        super().__init__(path, application_id, planar_blueprint(video=self.video is not None))

    def __enter__(self) -> TrialRecording:
        return self

    def log_trial(self, log: TrialLog) -> None:
        """Log the whole trial (and the video); bad input raises before anything is logged."""
        if not isinstance(log, TrialLog):
            raise InvalidTypeError(f"log must be a TrialLog; got {type(log).__name__}")
        if self.video is not None:
            self.video.frame_steps(log)
        bank = log.plan.bank
        target = log.scene.objects[log.target_object].name if log.target_object >= 0 else "none"
        summary = (
            f"mode `{log.mode}`, operator `{log.operator}`, target `{target}`, intended candidate "
            f"{log.intended}; {len(log)} steps of {log.dt_s} s, {len(bank)} candidates, "
            f"{len(log.features)} features"
        )
        keys = [planar_key_label(k) for k in log.key]
        outcome = log_trial_annotations(self.stream, log, summary, keys, self.video)
        self.stream.send_recording_name(f"{log.mode} / {log.operator} / target {target}: {outcome}")
        self._log_static(log)
        self._log_objects(log)
        self._log_steps(log)

    def _log_static(self, log: TrialLog) -> None:
        s, f, bank = self.stream, log.features, log.plan.bank
        floor = _xy(np.array([[-FLOOR_HALF_WIDTH_M, 0.0], [FLOOR_HALF_WIDTH_M, 0.0]]))
        s.log("/world/floor", rr.LineStrips2D([floor], colors=[120, 120, 120], radii=THIN), static=True)
        points = rr.Points2D(_xy(f.points), colors=curvature_rgba(f.curvature))
        s.log("/world/features/points", points, static=True)
        normals = rr.Arrows2D(origins=_xy(f.points), vectors=_xy(NORMAL_TICK_M * f.normals), radii=THIN)
        s.log("/world/features/normals", normals, static=True)
        for k, grasp in enumerate(bank.grasps):
            mine = k == log.intended
            rgb, radius = PALETTE[k % len(PALETTE)], THICK if mine else THIN
            label = f"{k} intended" if mine else str(k)
            strips = [_xy(p) for p in gripper_outline(grasp.pose, grasp.aperture_m)]
            candidate = rr.LineStrips2D(strips, colors=rgb, radii=radius, labels=label, show_labels=True)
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


def record_trial(
    log: TrialLog, path: str | Path, *, video: str | Path | None = None, application_id: str = "mjassist"
) -> Path:
    """Record ``log`` to the ``.rrd`` file ``path`` (folders created, written atomically: see
    ``AtomicRecording``) and return the path. ``video``: the trial's MP4 (``render_trial`` of this
    log, real time), embedded as an ``AssetVideo`` with a frame reference per frame, or None.
    Bad input raises before anything is written."""
    path = _check_path(path)
    if not isinstance(log, TrialLog):
        raise InvalidTypeError(f"log must be a TrialLog; got {type(log).__name__}")
    _check_application_id(application_id)
    checked = None if video is None else TrialVideo.read(video)
    if checked is not None:
        checked.frame_steps(log)
    start = time.perf_counter()
    with TrialRecording(path, application_id=application_id, video=checked) as rec:
        rec.log_trial(log)
    logger.info("recorded %d steps to %s in %.2f s", len(log), path, time.perf_counter() - start)
    return path
