"""Offscreen videos of spatial trials, replayed from their ``TrialLog``: ``video``'s sibling in SE(3).

Step i's ``log.qpos[i]`` is copied into a private ``MjData``, forward-computed and rendered by a
``SceneRenderer``; the overlays are geoms added to MuJoCo's own scene (``SceneDrawer``'s spatial
primitives), so they are depth-tested against the props and the hand:

- every candidate grasp as a marker sphere ``MARKER_BACK_M`` back along its approach from its
  TCP (which lies inside the object), in its ``grasp_rgba`` colour, and its reach trajectory as
  a thin half-transparent polyline ending at the grasp;
- the intended candidate (``log.intended``; at ``log.intended_pose`` if it is not in the bank) as
  a magenta wireframe of the open hand;
- the selected candidate as a translucent cyan open hand and its trajectory as a thick cyan line;
- the hand's path so far (dark grey) and the user's velocity as a red arrow at the TCP
  (``ARROW_S`` s of motion long);
- a text panel (top left): mode, time, the held keys (``spatial_keys``' codes, with their
  directions in words), the selected candidate, its belief, the assistance weight, and the
  events of the last ``EVENT_SHOW_S`` s (an outcome, success or timeout, stays to the end).

The camera: by default a free camera (``trial_camera``) at the model's default elevation and
field of view (``visual/global``: -30 and 45 degrees in the shipped scene), looking from the front
(the user's side, facing +y, so that key 6 moves the hand right on screen), the front right or
the front left, whichever first hides the fewest of the target's box corners behind the hand or
other props at the close, and placed (``framing_camera``) so that the clutter (every object's
bounding box at the first and last step), every pose of the hand (its boxes at the logged
aperture) and the selected and intended candidates' trajectories fill the frame below the text
panel with ``FRAME_MARGIN`` to spare. The scene's ``overview`` camera frames the table but crops
the hand's start 0.3 m above it; any camera of the model can be named instead.

>>> path = render_spatial_trial(log, "out/trial.mp4")   # H.264, one frame per control step
"""

from __future__ import annotations

import logging
import math
import numbers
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
from mjassist.viz.render import TEXT_BOX_ALPHA, SceneRenderer, grasp_rgba, spatial_hand_boxes
from mjassist.viz.video import (
    ARROW_S,
    EVENT_SHOW_S,
    SELECTED_RGBA,
    TARGET_RGBA,
    USER_RGBA,
    _check_even,
    _check_int,
    _check_path,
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
FRAME_MARGIN = 0.08  # the framed content keeps this fraction of the half-frame clear of each edge
PANEL_LINES = 3  # the text panel's lines (reserved above the framed content)
LINE_PITCH_EM = 1.78  # the panel's line spacing: each line's box abuts the next
OUTCOMES = ("success", "timeout")  # events that stay in the panel once they happened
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


class TextPanel:
    """Up to ``PANEL_LINES`` lines of text at a frame's top left, in ``SceneRenderer.draw_text``'s
    style (white DejaVu Sans Mono, ``height / 28`` px, on ``TEXT_BOX_ALPHA`` black boxes padded
    to one width), rasterised by matplotlib's Agg canvas in one draw a frame and composited."""

    def __init__(self, width: int, height: int) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        size_px = max(10.0, height / 28.0)
        self.pitch = round(LINE_PITCH_EM * size_px)
        self.rows = min(height, PANEL_LINES * self.pitch + 8)
        fig = Figure(figsize=(width / 100.0, self.rows / 100.0), dpi=100)
        fig.patch.set_alpha(0.0)
        self._canvas = FigureCanvasAgg(fig)
        box = {
            "facecolor": "black",
            "alpha": TEXT_BOX_ALPHA,
            "edgecolor": "none",
            "boxstyle": "square,pad=0.3",
        }
        self._labels = [
            fig.text(
                (4.0 + 0.3 * size_px) / width,
                1.0 - (4.0 + 0.95 * size_px + k * self.pitch) / self.rows,  # as render._TextRaster's line
                "",
                color="white",
                fontsize=size_px * 72.0 / 100.0,  # points at 100 dpi
                family="DejaVu Sans Mono",
                va="center",
                bbox=box,
            )
            for k in range(PANEL_LINES)
        ]

    def composite(self, rgb: NDArray[np.uint8], lines: list[str]) -> None:
        """Draw ``lines`` (at most ``PANEL_LINES``) onto ``rgb`` (height, width, 3) uint8, in place."""
        wide = max((len(line) for line in lines), default=0)
        for k, label in enumerate(self._labels):
            label.set_text(lines[k].ljust(wide) if k < len(lines) else "")
            label.set_visible(k < len(lines))
        self._canvas.draw()
        over = np.asarray(self._canvas.buffer_rgba())  # (rows, width, 4), straight alpha
        alpha = over[..., 3:].astype(np.float32) / 255.0
        top = rgb[: self.rows].astype(np.float32)
        rgb[: self.rows] = np.rint(top + alpha * (over[..., :3] - top)).astype(np.uint8)

    @staticmethod
    def reserved(height: int) -> float:
        """The fraction of the frame height the panel's ``PANEL_LINES`` lines cover."""
        return min(0.5, (PANEL_LINES * round(LINE_PITCH_EM * max(10.0, height / 28.0)) + 4.0) / height)


class SpatialTrialRenderer:
    """Context-managed renderer of a spatial trial's steps: ``frame(i)`` is step i,
    (height, width, 3) uint8 (see the module's docstring for what is drawn, and from where).

    ``camera``: None for ``framing_camera`` on this trial, a camera of the model by name, or a
    ``mujoco.MjvCamera``. ``overlays=False`` renders the bare replayed scene; ``shadows=False``
    skips the shadow pass (faster on CPU Mesa, see ``SceneRenderer``)."""

    def __init__(
        self,
        log: TrialLog,
        *,
        width: int = 640,
        height: int = 480,
        camera: str | mujoco.MjvCamera | None = None,
        overlays: bool = True,
        shadows: bool = True,
    ) -> None:
        self.log = check_spatial_log(log)
        if camera is not None and not isinstance(camera, str | mujoco.MjvCamera):
            raise InvalidTypeError(
                f"camera must be None (framed on the trial), a camera name (str) or a mujoco.MjvCamera; "
                f"got {type(camera).__name__}"
            )
        width, height = _check_int("width", width), _check_int("height", height)
        self.overlays = bool(overlays)
        if camera is None:
            camera = trial_camera(log, width=width, height=height)
        self.scene, self.bank = scene, bank = spatial_parts(log)
        self._renderer = SceneRenderer(scene, width=width, height=height, camera=camera, shadows=shadows)
        self._panel = TextPanel(width, height)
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
        self._event_times = np.array([e.time_s for e in log.events], float)

    def __enter__(self) -> SpatialTrialRenderer:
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
        model, data = self.scene.model, self._data
        data.qpos[:] = self.log.qpos[i]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        self._renderer.update(data)
        if self.overlays:
            self._draw(i)
        rgb = self._renderer.pixels()
        if self.overlays:
            self._panel.composite(rgb, self.text(i))
        return rgb

    def _draw(self, i: int) -> None:
        r, log, px = self._renderer, self.log, self._px
        bank, hand = self.bank, self.scene.hand
        selected = int(log.selected[i])
        for k, (path, rgba) in enumerate(zip(self._paths, self._rgba, strict=True)):
            r.draw_sphere(self._markers[k], MARKER_RADIUS_M, rgba)
            if k != selected:
                r.draw_polyline3d(_corners(path), (*rgba[:3], 0.5), TRAJECTORY_PX * px)
        r.draw_spatial_hand(*self._intended, hand, INTENDED_RGBA, wireframe=True, width=INTENDED_PX * px)
        if 0 <= selected < len(bank):
            r.draw_polyline3d(_corners(self._paths[selected]), SELECTED_RGBA, SELECTED_TRAJECTORY_PX * px)
            grasp = bank.grasps[selected]
            r.draw_spatial_hand(grasp.pose, grasp.open_aperture_m, hand, SELECTED_HAND_RGBA)
        if i > 0:
            r.draw_polyline3d(_corners(log.tcp_pose[: i + 1, :3]), TRAIL_RGBA, TRAIL_PX * px)
        u = log.user_velocity[i]
        if np.linalg.norm(u) > 1e-9:
            tcp = log.tcp_pose[i, :3]
            r.draw_arrow3d(tcp, tcp + ARROW_S * u, USER_RGBA, ARROW_RADIUS_M)

    def text(self, i: int) -> list[str]:
        """The panel's lines at step ``i``: mode, time, keys; selected, belief, weight; events."""
        log, m = self.log, len(self.bank)
        k, t = int(log.selected[i]), float(log.time_s[i])
        lines = [f"{log.mode}  t {t:5.2f} s  keys {key_label(log.key[i])}"]
        intended = log.intended if log.intended >= 0 else "-"
        if 0 <= k < m:
            lines.append(
                f"selected {k}/{m}  belief {log.belief[i, k]:.2f}  w {log.weight[i]:.2f}  intended {intended}"
            )
        else:
            lines.append(f"selected -/{m}  w {log.weight[i]:.2f}  intended {intended}")
        recent = (self._event_times <= t) & (self._event_times > t - EVENT_SHOW_S)
        kinds = [
            e.kind
            for e, new in zip(log.events, recent, strict=True)
            if new or (e.kind in OUTCOMES and e.time_s <= t)
        ]
        if kinds:
            lines.append("events: " + " ".join(dict.fromkeys(kinds)))
        return lines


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
    shadows: bool = True,
) -> Path:
    """Write an H.264 MP4 of the spatial trial ``log`` (every ``every``-th step, with overlays)
    to ``path`` (.mp4, folders created) through ``video.Mp4Writer``; ``fps`` defaults to real
    time, 1 / (every * dt_s): one frame per control step at ``every=1``. Width and height must be
    even (yuv420p). ``camera``: see ``SpatialTrialRenderer``. Returns the path."""
    log = check_spatial_log(log)
    path, every = _check_path(path), _check_int("every", every, lo=1)
    width, height = _check_even(width, height)
    check_output_folder(path)
    return write_frames(
        log,
        path,
        lambda: SpatialTrialRenderer(log, width=width, height=height, camera=camera, shadows=shadows),
        width=width,
        height=height,
        fps=fps,
        every=every,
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
