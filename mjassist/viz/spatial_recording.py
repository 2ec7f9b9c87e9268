"""Rerun recordings of spatial trials: ``record_spatial_trial(log, "trial.rrd", video="trial.mp4")``,
``recording``'s sibling in 3D (one ``.rrd`` file, its own ``rerun.RecordingStream``, no viewer,
written atomically: ``recording.AtomicRecording``).

The scene is logged as ``scene_recording`` logs a spatial scene (and by its code): world frame,
z up, m; each object's mesh static under a ``Transform3D`` that carries its pose. Everything on a
timeline is on ``sim_time`` (s from the trial's start, ``log.time_s``). Candidate index k is the
column of ``log.costs``, i.e. the index into ``log.plan.bank``. Quaternions are logged in rerun's
(x, y, z, w) order.

Entity paths (static: logged once, timeless; step: one row per control step): ``/trial``,
``/step``, ``/events``, ``/events/phase``, ``/video``, ``/intent/...`` and ``/assist/weight`` as in
``recording`` (the held key's text from ``spatial_video.key_label``), and

- ``/world``: ViewCoordinates (static), right-handed, z up.
- ``/world/table``: Boxes3D (static); ``/world/objects/<name>/mesh``: Mesh3D (static) under
  ``/world/objects/<name>``: Transform3D (step, from ``log.object_pose``).
- ``/world/features/points``: Points3D, ``/world/features/normals``: Arrows3D (static), the
  sensed surface coloured by curvature.
- ``/world/candidates/<k>``: Transform3D (static) at candidate k's grasp pose, with
  ``/world/candidates/<k>/hand``: Boxes3D (static, wireframe) of the open hand in that frame,
  labelled with k (shown); the intended one thicker, labelled ``"k intended"``.
- ``/world/trajectories/<k>``: LineStrips3D (static), trajectory k's valid waypoints.
- ``/world/gripper``: Transform3D (step), the TCP pose, with TransformAxes3D (static);
  ``/world/gripper/hand``: Boxes3D (step) of the hand at the logged aperture, in the TCP frame.
- ``/world/tcp_path``: LineStrips3D (static), the TCP's whole path.
- ``/world/input/user``, ``/world/input/command``: Arrows3D (step) at the TCP, the user's and
  the commanded linear velocity, ``ARROW_S`` seconds of motion long.
- ``/input/keys/direction``: Scalars (step), the held keypad digit (5 none); ``/input/keys/vertical``:
  Scalars (step), +1 for ``+`` (up), -1 for ``-`` (down), 0 for neither (``spatial_keys``' codes).

The default blueprint (``recording.trial_blueprint``): the 3D world view on the left, its eye where
the video's camera is (``spatial_video.trial_camera``), the video beside it (if given); cost,
belief, selected + weight and keys time series and tabs of events, steps and the trial's document.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjassist.errors import InvalidTypeError
from mjassist.experiment.trial_log import TrialLog
from mjassist.scene.spatial_scene import SpatialScene
from mjassist.viz.recording import (
    PALETTE,
    THICK,
    THIN,
    TIMELINE,
    AtomicRecording,
    TrialVideo,
    _check_application_id,
    _check_path,
    log_trial_annotations,
    trial_blueprint,
)
from mjassist.viz.render import spatial_hand_boxes
from mjassist.viz.scene_recording import SceneRecording, _xyzw
from mjassist.viz.spatial_video import (
    ARROW_S,
    camera_eye,
    check_spatial_log,
    key_label,
    spatial_parts,
    trial_camera,
)

logger = logging.getLogger(__name__)

AXIS_LENGTH_M = 0.03  # the TCP frame's axes in the 3D view
TCP_PATH_RGB = [40, 40, 40]
HAND_RGB = [60, 60, 70]


def spatial_trial_blueprint(
    eye: tuple[np.ndarray, np.ndarray] | None = None, *, video: bool = False
) -> rrb.Blueprint:
    """3D world view (its eye at ``eye`` = (position, look target) (3,), (3,) m, if given) left,
    the video beside it (if ``video``); time series, events, steps and the document right."""
    controls = None
    if eye is not None:
        controls = rrb.EyeControls3D(position=eye[0], look_target=eye[1], eye_up=[0.0, 0.0, 1.0])
    world = rrb.Spatial3DView(origin="/world", name="World (z up, m)", eye_controls=controls)
    keys = rrb.TimeSeriesView(origin="/input/keys", name="Keys (digit; +1 up, -1 down)")
    return trial_blueprint(world, video=video, series=(keys,))


class SpatialTrialRecording(SceneRecording):
    """A ``.rrd`` file of one spatial trial being written (see ``recording.AtomicRecording``).
    The scene goes through ``SceneRecording``'s spatial logging, on this recording's stream.
    ``video``: the trial's MP4 (``render_spatial_trial`` of this log, real time), or None.
    Bad input raises here, before anything is written.

    >>> with SpatialTrialRecording("out/trial.rrd", log, video="out/trial.mp4") as rec:
    ...     rec.log_trial()
    """

    def __init__(
        self,
        path: str | Path,
        log: TrialLog,
        *,
        application_id: str = "mjassist",
        video: str | Path | TrialVideo | None = None,
    ) -> None:
        # Not ``SceneRecording.__init__``: the same attributes, with the trial's blueprint.
        _check_path(path)
        _check_application_id(application_id)
        self.log = check_spatial_log(log)
        scene, self.bank = spatial_parts(log)
        self.scene: SpatialScene = scene
        self.video = video if video is None or isinstance(video, TrialVideo) else TrialVideo.read(video)
        if self.video is not None:
            self.video.frame_steps(log)
        cam = trial_camera(log, width=640, height=480, panel=False)
        eye = (camera_eye(cam), np.asarray(cam.lookat, dtype=np.float64))
        blueprint = spatial_trial_blueprint(eye, video=self.video is not None)
        AtomicRecording.__init__(self, path, application_id, blueprint)

    def __enter__(self) -> SpatialTrialRecording:
        return self

    def log_trial(self) -> None:
        """Log the whole trial: summary, scene and features, candidates, then the steps."""
        log, s = self.log, self.stream
        target = self.scene.objects[log.target_object].name if log.target_object >= 0 else "none"
        summary = (
            f"mode `{log.mode}`, operator `{log.operator}`, target `{target}`, intended candidate "
            f"{log.intended}; {len(log)} steps of {log.dt_s} s, {len(self.bank)} candidates, "
            f"{len(log.features)} features (spatial)"
        )
        keys = [key_label(k) for k in log.key]
        outcome = log_trial_annotations(s, log, summary, keys, self.video)
        s.send_recording_name(f"{log.mode} / {log.operator} / target {target} (spatial): {outcome}")
        s.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.log_scene(log.features)  # type: ignore[arg-type]  # SpatialFeatures on a spatial log
        n_objects = len(self.scene.objects)
        if log.object_pose.shape == (len(log), n_objects, 7):
            self.log_object_poses(log.time_s, log.object_pose)
        self._log_candidates()
        self._log_steps()

    def _log_candidates(self) -> None:
        s, log, bank, hand = self.stream, self.log, self.bank, self.scene.hand
        for k, grasp in enumerate(bank.grasps):
            mine = k == log.intended
            rgb, radius = PALETTE[k % len(PALETTE)], THICK if mine else THIN
            label = f"{k} intended" if mine else str(k)
            frame = rr.Transform3D(
                translation=grasp.pose[:3], quaternion=rr.Quaternion(xyzw=_xyzw(grasp.pose[3:]))
            )
            s.log(f"/world/candidates/{k}", frame, static=True)
            centres, halves = zip(*spatial_hand_boxes(hand, grasp.open_aperture_m), strict=True)
            boxes = rr.Boxes3D(
                centers=np.array(centres),
                half_sizes=np.array(halves),
                colors=rgb,
                radii=radius,
                fill_mode=rr.components.FillMode.MajorWireframe,
                labels=label,  # one label: rerun puts it at the centre of the hand's boxes
                show_labels=True,
            )
            s.log(f"/world/candidates/{k}/hand", boxes, static=True)
            path = bank.poses[k, : bank.lengths[k], :3]
            s.log(f"/world/trajectories/{k}", rr.LineStrips3D([path], colors=rgb, radii=radius), static=True)
            for series in ("cost", "belief"):
                style = rr.SeriesLines(colors=rgb, names=label, widths=2.5 if mine else 1.5)
                s.log(f"/intent/{series}/{k}", style, static=True)

    def _log_steps(self) -> None:
        s, log, hand = self.stream, self.log, self.scene.hand
        times = [rr.TimeColumn(TIMELINE, duration=log.time_s)]
        tcp = log.tcp_pose[:, :3]
        s.log("/world/gripper", rr.TransformAxes3D(AXIS_LENGTH_M), static=True)
        columns = rr.Transform3D.columns(translation=tcp, quaternion=_xyzw(log.tcp_pose[:, 3:]))
        s.send_columns("/world/gripper", times, columns)
        boxes = [spatial_hand_boxes(hand, float(a)) for a in log.aperture_m]
        s.log("/world/gripper/hand", rr.Boxes3D.from_fields(colors=HAND_RGB, radii=THIN), static=True)
        hand_columns = rr.Boxes3D.columns(
            centers=np.array([c for step in boxes for c, _ in step]),
            half_sizes=np.array([h for step in boxes for _, h in step]),
        )
        s.send_columns("/world/gripper/hand", times, hand_columns.partition([len(step) for step in boxes]))
        s.log("/world/tcp_path", rr.LineStrips3D([tcp], colors=TCP_PATH_RGB, radii=THIN), static=True)
        inputs = (("user", log.user_velocity, [0, 200, 255]), ("command", log.command[:, :3], [255, 60, 200]))
        for name, velocity, rgb in inputs:
            s.log(f"/world/input/{name}", rr.Arrows3D.from_fields(colors=rgb, radii=THIN), static=True)
            arrows = rr.Arrows3D.columns(
                origins=tcp, vectors=ARROW_S * np.asarray(velocity, dtype=np.float64)
            )
            s.send_columns(f"/world/input/{name}", times, arrows)
        for k in range(log.costs.shape[1]):
            s.send_columns(f"/intent/cost/{k}", times, rr.Scalars.columns(scalars=log.costs[:, k]))
            s.send_columns(f"/intent/belief/{k}", times, rr.Scalars.columns(scalars=log.belief[:, k]))
        step = rr.components.InterpolationMode.StepAfter
        key = np.asarray(log.key, dtype=np.int64)
        series = {
            "/intent/selected": ("selected", log.selected.astype(np.float64)),
            "/input/keys/direction": ("direction digit", (key % 10).astype(np.float64)),
            "/input/keys/vertical": (
                "vertical",
                np.select([key // 10 == 1, key // 10 == 2], [1.0, -1.0], 0.0),
            ),
        }
        for path, (name, values) in series.items():
            s.log(path, rr.SeriesLines(names=name, interpolation_mode=step), static=True)
            s.send_columns(path, times, rr.Scalars.columns(scalars=values))
        s.log("/assist/weight", rr.SeriesLines(names="weight"), static=True)
        s.send_columns("/assist/weight", times, rr.Scalars.columns(scalars=log.weight))


def record_spatial_trial(
    log: TrialLog, path: str | Path, *, video: str | Path | None = None, application_id: str = "mjassist"
) -> Path:
    """Record the spatial trial ``log`` to the ``.rrd`` file ``path`` (folders created, written
    atomically) and return the path. ``video``: the trial's MP4 (``render_spatial_trial`` of this
    log, real time), embedded with a frame reference per frame, or None. Bad input raises before
    anything is written; an interrupted write leaves what ``path`` held before."""
    path = _check_path(path)
    if not isinstance(log, TrialLog):
        raise InvalidTypeError(f"log must be a TrialLog; got {type(log).__name__}")
    start = time.perf_counter()
    with SpatialTrialRecording(path, log, application_id=application_id, video=video) as rec:
        rec.log_trial()
    logger.info("recorded %d spatial steps to %s in %.2f s", len(log), path, time.perf_counter() - start)
    return path
