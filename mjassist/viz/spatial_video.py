"""Offscreen videos of spatial trials, replayed from their ``TrialLog``: ``video``'s sibling in SE(3).

Step i's ``log.qpos[i]`` is copied into a private ``MjData``, forward-computed and rendered by a
``SceneRenderer``; the overlays are geoms added to MuJoCo's own scene (``SceneDrawer``'s spatial
primitives), so they are depth-tested against the props and the hand:

- every candidate grasp as a marker sphere ``MARKER_BACK_M`` back along its approach from its
  TCP (which lies inside the object), in its ``grasp_rgba`` colour, with its number (its index
  in the bank, as ``selected`` and ``intended`` count) on a label beside it (as the planar video
  labels them: cyan when selected, magenta when intended), and its reach trajectory as a thin
  half-transparent polyline ending at the grasp;
- the intended candidate (``log.intended``; at ``log.intended_pose`` if it is not in the bank) as
  a magenta wireframe of the open hand;
- the selected candidate as a translucent cyan open hand and its trajectory as a thick cyan line;
- the hand's path so far (dark grey) and the user's velocity as a red arrow at the TCP
  (``ARROW_S`` s of motion long);
- without shadows (the default), the hand's shadow straight down: a translucent dark ellipse
  of its footprint on the first object or table surface under the TCP (``drop_shadow``);
- once the hand closed (the first ``close`` event), the other candidates' markers faint and
  their trajectories and labels gone, so that the grasp shows;
- a text panel (top left): the mode that acted at the step (``log.modes``), time, the held keys
  (``spatial_keys``' codes, with their directions in words), the selected candidate, its
  belief, the assistance weight, and the events of the last ``EVENT_SHOW_S`` s with their details
  (``video.event_label``; an outcome, success, timeout or abandoned, stays to the end).

The camera: by default a free camera (``trial_camera``) at the model's default elevation and
field of view (``visual/global``: -30 and 45 degrees in the shipped scene), looking from the front
(the user's side, facing +y, so that key 6 moves the hand right on screen), the front right or
the front left, whichever first hides the fewest of the target's box corners behind the hand or
other props at the close, and placed (``framing_camera``) so that the clutter (every object's
bounding box at the first and last step), every pose of the hand (its boxes at the logged
aperture) and the selected and intended candidates' trajectories fill the frame below the text
panel with ``video.FRAME_MARGIN`` to spare. The scene's ``overview`` camera frames the table but crops
the hand's start 0.3 m above it; any camera of the model can be named instead.

Shadows are off by default: the shadow pass costs as much as the rest of the frame on CPU Mesa,
and the hand's drop shadow shows its height over what is under it as clearly (``shadows=True``
renders the light's real shadows instead, at about 20 instead of 35 frames/s on 2 cores).
Frames render here or in worker processes as the planar ones do (``video.write_frames``).

>>> path = render_spatial_trial(log, "out/trial.mp4")   # H.264, one frame per control step
"""

from __future__ import annotations

import functools
import logging
import math
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.arrays import FloatArray
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.spatial_keys import DOWN_CODE, HORIZONTAL, UP_CODE
from mjassist.experiment.trial_log import TrialLog
from mjassist.geometry import se3
from mjassist.scene.spatial_scene import SpatialScene
from mjassist.viz.render import (
    SceneRenderer,
    TextPanel,
    grasp_rgba,
    spatial_hand_boxes,
)
from mjassist.viz.video import (
    ARROW_S,
    EVENT_SHOW_S,
    FADED_ALPHA,
    SELECTED_RGBA,
    TARGET_RGBA,
    USER_RGBA,
    Progress,
    _check_even,
    _check_int,
    _check_path,
    _check_step,
    check_trial_camera,
    draw_number,
    event_label,
    first_close_s,
    framing_camera,
    line_px,
    write_frames,
)

log_ = logging.getLogger(__name__)

INTENDED_RGBA = TARGET_RGBA  # magenta, as the planar video's target outline
SELECTED_HAND_RGBA = (*SELECTED_RGBA[:3], 0.45)
TRAIL_RGBA = (0.15, 0.15, 0.15, 0.9)
MARKER_RADIUS_M = 0.006
MARKER_BACK_M = 0.03  # candidates' markers sit this far back along the approach (the TCP is in the object)
ARROW_RADIUS_M = 0.003
# Line widths in px at 480 px frame height (scaled up with taller frames, never below these).
TRAJECTORY_PX, SELECTED_TRAJECTORY_PX, INTENDED_PX, TRAIL_PX = 1.0, 3.0, 1.5, 1.5
# The free camera's azimuths to choose from, preferred first: from the front (the user's side,
# facing +y, so that key 6 moves the hand right on screen), the front right, the front left.
AZIMUTHS_DEG = (90.0, 120.0, 60.0)
PANEL_LINES = 3  # the text panel's lines (reserved above the framed content)
OUTCOMES = ("success", "timeout", "abandoned")  # events that stay in the panel once they happened
DROP_SHADOW_RGBA = (0.0, 0.0, 0.0, 0.35)
# Pick-and-place: the table's marked regions, flat boxes 1 mm over the top (the intended one green).
REGION_RGBA = (0.25, 0.55, 0.95, 0.35)
INTENDED_REGION_RGBA = (0.2, 0.8, 0.35, 0.55)
REGION_THICK_M = 0.001
# What the drop shadow falls on: the objects (geom group 0) and the table (1), not the hand (2, 3).
SHADOW_GROUPS = np.array([1, 1, 0, 0, 0, 0], np.uint8)
LABEL_BESIDE_PX = 6.0  # a candidate's label starts this far right of its marker's centre (at 480 px)
DIRECTION_WORDS = {
    8: "away",
    2: "toward",
    4: "left",
    6: "right",
    7: "away-left",
    9: "away-right",
    1: "toward-left",
    3: "toward-right",
}


def check_spatial_log(log: object) -> TrialLog:
    """``log`` if it is a non-empty spatial ``TrialLog`` whose ``qpos`` fits its scene."""
    if not isinstance(log, TrialLog):
        raise InvalidTypeError(f"log must be a TrialLog; got {type(log).__name__}")
    if not isinstance(log.scene, SpatialScene) or log.tcp_pose.ndim != 2 or log.tcp_pose.shape[1] != 7:
        raise InvalidArgumentError(
            f"log must be a spatial trial (tcp_pose (n, 7)); got tcp_pose {log.tcp_pose.shape} on a "
            f"{type(log.scene).__name__}: render planar trials with mjassist.viz.video.render_trial"
        )
    if not isinstance(log.plan.bank, SpatialTrajectoryBank):
        raise InvalidArgumentError(
            f"log.plan.bank must be a SpatialTrajectoryBank; got {type(log.plan.bank).__name__}"
        )
    if len(log) == 0:
        raise InvalidArgumentError("log has no steps: there is nothing to render (need len(log) >= 1)")
    nq = log.scene.model.nq
    if log.qpos.shape != (len(log), nq):
        raise InvalidArgumentError(f"log.qpos must be ({len(log)}, {nq}) for its scene; got {log.qpos.shape}")
    return log


def spatial_parts(log: TrialLog) -> tuple[SpatialScene, SpatialTrajectoryBank]:
    """A checked spatial log's scene and bank, typed (``TrialLog`` declares the planar ones)."""
    scene, bank = check_spatial_log(log).scene, log.plan.bank
    assert isinstance(scene, SpatialScene) and isinstance(bank, SpatialTrajectoryBank)  # checked above
    return scene, bank


def key_label(code: int) -> str:
    """A logged key code (``SpatialKeyInput.code``) as text: ``"3- toward-right down"``, ``"none"``."""
    code = int(code)
    digit, vertical = code % 10, code // 10
    if (digit not in HORIZONTAL and digit != 5) or vertical * 10 not in (0, UP_CODE, DOWN_CODE):
        return f"?{code}"
    if digit == 5 and vertical == 0:
        return "none"
    sign = {UP_CODE: "+", DOWN_CODE: "-"}.get(vertical * 10, "")
    words = [DIRECTION_WORDS[digit]] if digit in DIRECTION_WORDS else []
    words += ["up"] if sign == "+" else ["down"] if sign == "-" else []
    return f"{'' if digit == 5 else digit}{sign} {' '.join(words)}"


def trial_extent_points(log: TrialLog) -> FloatArray:
    """(k, 3) world points the camera must see: each object's bounding-box corners at the first and
    last step, the hand's boxes at every step, the selected and intended candidates' trajectories."""
    scene, bank = spatial_parts(log)
    corners = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T  # (8, 3) 0/1
    points = []
    poses = log.object_pose if log.object_pose.shape[1:] == (len(scene.objects), 7) else None
    for j, obj in enumerate(scene.objects):
        lo, hi = obj.mesh_vertices.min(0), obj.mesh_vertices.max(0)
        box = lo + corners * (hi - lo)
        for pose in (obj.pose,) if poses is None else (poses[0, j], poses[-1, j]):
            points.append(pose[:3] + box @ se3.matrix_from_quat(pose[3:]).T)
    hand = scene.hand
    for pose, aperture in zip(log.tcp_pose, log.aperture_m, strict=True):
        R = se3.matrix_from_quat(pose[3:])
        for centre, half in spatial_hand_boxes(hand, float(aperture)):
            points.append(pose[:3] + (centre + (2 * corners - 1) * np.asarray(half)) @ R.T)
    shown = {int(k) for k in np.unique(log.selected) if 0 <= k < len(bank)}
    shown |= {log.intended} if 0 <= log.intended < len(bank) else set()
    for k in sorted(shown):
        points.append(bank.poses[k, : bank.lengths[k], :3])
    points.append(log.intended_pose[None, :3])
    return np.concatenate(points)


class SpatialTrialRenderer:
    """Context-managed renderer of a spatial trial's steps: ``frame(i)`` is step i,
    (height, width, 3) uint8 (see the module's docstring for what is drawn, and from where).

    ``camera``: None for ``framing_camera`` on this trial, a camera of the model by name, or a
    ``mujoco.MjvCamera``. ``overlays=False`` renders the bare replayed scene; ``shadows=True``
    renders the lights' shadows in place of the drop shadow and ``antialias=True`` the model's 4x
    multisampling (each about 2x slower on CPU Mesa; see ``video``)."""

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
        self.log = check_spatial_log(log)
        camera = check_spatial_camera(log, camera, width, height)
        self.overlays, self.shadows = bool(overlays), bool(shadows)
        self.scene, self.bank = scene, bank = spatial_parts(log)
        self._renderer = SceneRenderer(
            scene, width=width, height=height, camera=camera, shadows=shadows, multisample=antialias
        )
        self._data = mujoco.MjData(scene.model)  # private: replayed, never the trial's own
        self._paths = [bank.poses[k, : bank.lengths[k], :3] for k in range(len(bank))]
        self._markers = [g.pregrasp_pose(MARKER_BACK_M)[:3] for g in bank.grasps]
        self._rgba = [grasp_rgba(g, k, len(bank)) for k, g in enumerate(bank.grasps)]  # type: ignore[arg-type]
        if 0 <= log.intended < len(bank):
            grasp = bank.grasps[log.intended]
            self._intended: tuple[FloatArray, float] = (grasp.pose, grasp.open_aperture_m)
        else:  # not in the bank: the operator's pose, the hand at its widest
            self._intended = (np.asarray(log.intended_pose, float), scene.hand.max_aperture_m)
        self._px = max(1.0, height / 480.0)
        self._w = functools.partial(line_px, scale=self._px, antialias=antialias)
        self._event_times = np.array([e.time_s for e in log.events], float)
        self._close_s = first_close_s(log)

    def __enter__(self) -> SpatialTrialRenderer:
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
        model, data = self.scene.model, self._data
        data.qpos[:] = self.log.qpos[i]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        self._renderer.update(data)
        if self.overlays:
            self._draw(i)
        return self._renderer.pixels()

    def _draw(self, i: int) -> None:
        r, log, px, w = self._renderer, self.log, self._px, self._w
        bank, hand = self.bank, self.scene.hand
        for k, (x, y, half) in enumerate(log.place_regions):  # pick-and-place: the marked regions
            shade = INTENDED_REGION_RGBA if k == log.intended_region else REGION_RGBA
            z = self.scene.table_top_z_m + REGION_THICK_M
            r.draw_flat_box((x, y, z), (half, half, REGION_THICK_M), shade)
        selected = int(log.selected[i])
        closed = log.time_s[i] >= self._close_s
        for k, (path, rgba) in enumerate(zip(self._paths, self._rgba, strict=True)):
            if k == selected or not closed:
                r.draw_sphere(self._markers[k], MARKER_RADIUS_M, rgba)
            else:
                r.draw_sphere(self._markers[k], MARKER_RADIUS_M, (*rgba[:3], FADED_ALPHA))
            if k != selected and not closed:
                r.draw_polyline3d(_corners(path), (*rgba[:3], 0.5), w(TRAJECTORY_PX))
        r.draw_spatial_hand(*self._intended, hand, INTENDED_RGBA, wireframe=True, width=w(INTENDED_PX))
        if 0 <= selected < len(bank):
            r.draw_polyline3d(_corners(self._paths[selected]), SELECTED_RGBA, w(SELECTED_TRAJECTORY_PX))
            grasp = bank.grasps[selected]
            r.draw_spatial_hand(grasp.pose, grasp.open_aperture_m, hand, SELECTED_HAND_RGBA)
        if i > 0:
            r.draw_polyline3d(_corners(log.tcp_pose[: i + 1, :3]), TRAIL_RGBA, w(TRAIL_PX))
        shadow = (
            None if self.shadows else drop_shadow(self.scene, self._data, log.tcp_pose[i], log.aperture_m[i])
        )
        if shadow is not None:
            r.draw_ellipsoid(*shadow, DROP_SHADOW_RGBA)
        u = log.user_velocity[i]
        if np.linalg.norm(u) > 1e-9:
            tcp = log.tcp_pose[i, :3]
            r.draw_arrow3d(tcp, tcp + ARROW_S * u, USER_RGBA, ARROW_RADIUS_M)
        r.draw_text(self.text(i))
        for k, marker in enumerate(self._markers):
            if not closed or k in (selected, log.intended):
                mine = {"selected": k == selected, "intended": k == log.intended}
                draw_number(r, k, marker, self._rgba[k], beside_px=LABEL_BESIDE_PX * px, **mine)

    def text(self, i: int) -> list[str]:
        """The panel's lines at step ``i``: mode, time, keys; selected, belief, weight; events."""
        log, m = self.log, len(self.bank)
        k, t = int(log.selected[i]), float(log.time_s[i])
        lines = [f"{log.modes[i]}  t {t:5.2f} s  keys {key_label(log.key[i])}"]
        intended = log.intended if log.intended >= 0 else "-"
        if 0 <= k < m:
            lines.append(
                f"selected {k}/{m}  belief {log.belief[i, k]:.2f}  w {log.weight[i]:.2f}  intended {intended}"
            )
        else:
            lines.append(f"selected -/{m}  w {log.weight[i]:.2f}  intended {intended}")
        recent = (self._event_times <= t) & (self._event_times > t - EVENT_SHOW_S)
        labels = [
            event_label(e)
            for e, new in zip(log.events, recent, strict=True)
            if new or (e.kind in OUTCOMES and e.time_s <= t)
        ]
        if labels:
            lines.append("events: " + "  ".join(dict.fromkeys(labels)))
        return lines


def drop_shadow(
    scene: SpatialScene, data: mujoco.MjData, pose: FloatArray, aperture_m: float
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The hand's shadow straight down from TCP ``pose`` (7,) at ``aperture_m``, on the first
    object or table surface below it (``mj_ray`` on ``data``): (centre (3,) m, half axes (3,) m,
    rotation (3, 3)) of a flat ellipse spanning the palm and the open pads, turned with the
    hand's closing axis; None if nothing is below."""
    geom = np.zeros(1, np.int32)
    down = np.array([0.0, 0.0, -1.0])
    dist = mujoco.mj_ray(scene.model, data, pose[:3], down, SHADOW_GROUPS, 1, -1, geom)
    if dist < 0.0:
        return None
    R = se3.matrix_from_quat(pose[3:])
    yaw = math.atan2(R[1, 0], R[0, 0])
    hand = scene.hand
    half_x = max(hand.palm_half_extents_m[0], 0.5 * aperture_m + 2.0 * hand.pad_half_size_m[0])
    half_y = max(hand.palm_half_extents_m[1], hand.pad_half_size_m[1])
    c, s = math.cos(yaw), math.sin(yaw)
    mat = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    centre = pose[:3] + (dist - 0.001) * down  # 1 mm above the surface it falls on
    return centre, np.array([half_x, half_y, 0.0005]), mat


def check_spatial_camera(
    log: TrialLog, camera: object, width: object, height: object
) -> str | mujoco.MjvCamera:
    """The spatial trial's camera: ``trial_camera`` for None, else ``camera`` checked."""
    return check_trial_camera(log, camera, width, height, default="overview", frame=trial_camera)


def trial_camera(log: TrialLog, *, width: int, height: int, panel: bool = True) -> mujoco.MjvCamera:
    """``framing_camera`` on ``trial_extent_points(log)`` at the scene's free-camera elevation and
    field of view (``visual/global``), below the text panel (unless ``panel`` is False), from the
    first of ``AZIMUTHS_DEG`` that hides the fewest of the target's bounding-box corners and centre
    behind the hand or other props at the close (rays cast with ``mj_ray`` on ``qpos`` of the first
    ``close`` event's step, or the last step)."""
    scene, _ = spatial_parts(log)
    vis = scene.model.vis.global_
    points = trial_extent_points(log)
    closes = [e.time_s for e in log.events if e.kind == "close"]
    step = int(np.searchsorted(log.time_s, closes[0])) if closes else len(log) - 1
    data = mujoco.MjData(scene.model)
    data.qpos[:] = log.qpos[min(step, len(log) - 1)]
    mujoco.mj_kinematics(scene.model, data)
    looks = []
    if 0 <= log.target_object < len(scene.objects):
        obj = scene.objects[log.target_object]
        lo, hi = obj.mesh_vertices.min(0), obj.mesh_vertices.max(0)
        box = np.vstack([lo + np.array(c) * (hi - lo) for c in np.ndindex(2, 2, 2)] + [0.5 * (lo + hi)])
        looks = list(data.xpos[obj.body_id] + box @ data.xmat[obj.body_id].reshape(3, 3).T)
    target_geoms = np.flatnonzero(scene.geom_object == log.target_object) if looks else np.zeros(0, int)
    cameras = [
        framing_camera(
            points,
            azimuth_deg=azimuth,
            elevation_deg=float(vis.elevation),
            fovy_deg=float(vis.fovy),
            aspect=width / height,
            top_reserved=TextPanel.reserved(height) if panel else 0.0,
        )
        for azimuth in AZIMUTHS_DEG
    ]
    return min(cameras, key=lambda cam: _hidden(scene.model, data, cam, looks, target_geoms))


def camera_eye(cam: mujoco.MjvCamera) -> FloatArray:
    """(3,) world position of the free camera ``cam`` (MuJoCo's azimuth and elevation, degrees)."""
    az, el = math.radians(cam.azimuth), math.radians(cam.elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return np.asarray(cam.lookat, dtype=np.float64) - cam.distance * forward


def _hidden(
    model: mujoco.MjModel, data: mujoco.MjData, cam: mujoco.MjvCamera, points: list[FloatArray], mine: NDArray
) -> int:
    """How many of ``points`` the camera ``cam`` sees something else than the geoms ``mine`` in front of."""
    eye = camera_eye(cam)
    geom = np.zeros(1, np.int32)
    hidden = 0
    for p in points:
        ray = p - eye
        dist = float(np.linalg.norm(ray))
        hit = mujoco.mj_ray(model, data, eye, ray / dist, None, 1, -1, geom)
        hidden += int(0.0 <= hit < dist - 0.005 and int(geom[0]) not in mine)
    return hidden


def render_spatial_trial(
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
    """Write an H.264 MP4 of the spatial trial ``log`` (every ``every``-th step, with overlays)
    to ``path`` (.mp4, folders created) through ``video.write_frames``; ``fps`` defaults to real
    time, 1 / (every * dt_s): one frame per control step at ``every=1``. Width and height must be
    even (yuv420p). ``camera``, ``shadows``, ``antialias``: see ``SpatialTrialRenderer``.
    ``workers``: processes rendering frames (1: here; None: ``frame_workers.auto_workers``).
    ``progress(done, total)`` is called with 0 frames done, then after each frame written.
    Returns the path."""
    log = check_spatial_log(log)
    path, every = _check_path(path), _check_int("every", every, lo=1)
    width, height = _check_even(width, height)
    check_output_folder(path)
    camera = check_spatial_camera(log, camera, width, height)
    factory = functools.partial(
        SpatialTrialRenderer,
        log,
        width=width,
        height=height,
        camera=camera,
        shadows=shadows,
        antialias=antialias,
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


def check_output_folder(path: Path) -> None:
    """The folder ``path`` goes in exists or can be made: its nearest existing ancestor is a folder."""
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InvalidArgumentError(
            f"cannot make the folder of {str(path)!r}: {str(ancestor)!r} is not a folder"
        )


def _corners(points: FloatArray, tol_m: float = 1e-5) -> FloatArray:
    """The polyline ``points`` (k, 3) without the interior points on a straight run (within
    ``tol_m`` of the line through their neighbours): ``video.path_corners`` in 3D."""
    if len(points) <= 2:
        return points
    a, b = np.diff(points[:-1], axis=0), np.diff(points[1:], axis=0)
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    turns = cross > tol_m * np.maximum(np.linalg.norm(a, axis=1) + np.linalg.norm(b, axis=1), 1e-12)
    keep = np.concatenate([[True], turns | (np.einsum("ij,ij->i", a, b) <= 0.0), [True]])
    return points[keep]
