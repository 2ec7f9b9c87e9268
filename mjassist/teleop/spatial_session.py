"""Teleoperation in the MuJoCo viewer in the spatial world (``mjassist teleop --world spatial``).

The planar ``session`` in SE(3): its ``_Session`` (threads, key queue, wall clock, text overlay,
state log, the next-target / new-scene / restart / quit keys) runs unchanged; this module gives
it the spatial world's parts through its hooks:

- the trial (``SpatialTeleopTrial``) and the key map and press semantics of ``spatial_trial``;
- the setup (``SpatialTrialSetup.prepare``, about 4 s: depth sensing, SE(3) grasps, planning),
  on generated clutter from the seed or on a user's MJCF file of free-joint bodies;
- the camera: a free camera looking along +y from behind and above the user (azimuth 90,
  elevation ``CAMERA_ELEVATION_DEG``), so that the keypad's 8 (away, +y) points up the screen and
  6 (+x) to the right, placed by ``spatial_video.framing_camera`` so that the clutter, the hand
  and every candidate's trajectory are in view (the mouse moves it as usual; Esc keeps it);
- the drawing, into the viewer's user scene: each candidate as a marker sphere at its TCP in its
  ``grasp_rgba`` colour and its reach trajectory (``bank.poses``) as a thin half-transparent
  3D polyline (static); each frame the target object's bounding box (magenta wireframe, at its
  current pose), the selected candidate's trajectory (thick cyan) and open hand (translucent cyan),
  and the user's velocity as a red arrow at the TCP (``ARROW_S`` s of motion), as
  ``spatial_video`` draws them; the viewer's shadows off (``SHADOWS``; its S key toggles them);
- the recordings after the viewer closed: the planar session's writers, which dispatch on the
  log's world (``trial_media``: ``render_spatial_trial``, ``record_spatial_trial``).

State log: one JSON line per control step, as the planar session's, with the spatial record
(``SpatialTeleopTrial._record``: ``tcp`` (7,), ``key`` the direction digit, ``vertical``, ``code``,
``turn`` (roll, pitch, yaw), ``velocity`` (3,)).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.experiment.spatial_setup import DEFAULT_SPATIAL_OBJECTS, SpatialTrialSetup
from mjassist.geometry import se3
from mjassist.names import Mode, Robot
from mjassist.scene.spatial_scene import SpatialScene
from mjassist.teleop.overlay import FADED_ALPHA, LABEL_RGBA, candidate_labels, draw_label, place_framed
from mjassist.teleop.session import TeleopSummary, _check_options, _run_session, _Session
from mjassist.teleop.spatial_trial import (
    SPATIAL_KEYMAP,
    SpatialHeldKeys,
    SpatialTeleopTrial,
    spatial_keymap_text,
    spatial_overlay_columns,
)
from mjassist.teleop.trial import check_timeout
from mjassist.viz.render import SceneDrawer, grasp_rgba
from mjassist.viz.spatial_video import (
    ARROW_RADIUS_M,
    MARKER_RADIUS_M,
    SELECTED_HAND_RGBA,
    SELECTED_TRAJECTORY_PX,
    TRAJECTORY_PX,
    _corners,
)
from mjassist.viz.video import ARROW_S, SELECTED_RGBA, TARGET_PX, TARGET_RGBA, USER_RGBA

CAMERA_AZIMUTH_DEG = 90.0  # looking along +y: the user's view across the table
CAMERA_ELEVATION_DEG = -50.0
LABEL_RISE_M = 0.02  # a number sits this far above its candidate's TCP
CAMERA_MARGIN = 0.12  # of each half-frame kept clear around the framed content
# The viewer's shadows off: under software GL (Xvfb, llvmpipe) they double a frame's time (about
# 130 to 260 ms measured over the table), and the session's text updates wait for a frame (the
# viewer's S key turns them back on).
SHADOWS = False
_CUBE = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))  # (8, 3), index 4x + 2y + z
_EDGES = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]  # 12


class _SpatialOverlay:
    """The trial's overlays in the viewer's user scene (see the module's docstring): every
    candidate with its number and trajectory once (static; faint once the hand closed), then
    each frame the target's box, the selected candidate highlighted and the user's input arrow."""

    def __init__(self, scn: mujoco.MjvScene, setup: SpatialTrialSetup) -> None:
        self.draw, self.setup, bank = SceneDrawer(scn), setup, _bank(setup)
        self.hand = _spatial_scene(setup).hand
        self.paths = [_corners(bank.poses[k, : bank.lengths[k], :3]) for k in range(len(bank))]
        self._draw_static(faded=False)

    def _draw_static(self, *, faded: bool) -> None:
        scn, bank, intended = self.draw.scn, _bank(self.setup), self.setup.intended
        scn.ngeom = 0
        for k, (grasp, path) in enumerate(zip(bank.grasps, self.paths, strict=True)):
            rgba = np.array(grasp_rgba(grasp, k, len(bank)), float)  # type: ignore[arg-type,type-var]  # .verification only
            rgba[3] *= FADED_ALPHA if faded else 1.0
            self.draw.draw_polyline3d(path, (*rgba[:3], 0.5 * rgba[3]), TRAJECTORY_PX)
            self.draw.draw_sphere(grasp.pose[:3], MARKER_RADIUS_M, rgba)
        if not faded:
            at = np.array([g.pose[:3] for g in bank.grasps]).reshape(-1, 3) + np.array(
                [0.0, 0.0, LABEL_RISE_M]
            )
            for pos, text in candidate_labels(at, intended):
                draw_label(scn, pos, text, TARGET_RGBA if "*" in text else LABEL_RGBA)
        self.n_static, self.faded = scn.ngeom, faded

    def update(self, trial: SpatialTeleopTrial, data: mujoco.MjData) -> None:
        """Redraw the dynamic overlays of ``trial`` on its state copied into ``data``."""
        d, setup = self.draw, trial.setup
        if setup is not self.setup or (trial.phase != "reach") != self.faded:
            self.setup = setup
            self._draw_static(faded=trial.phase != "reach")
        d.scn.ngeom = self.n_static
        obj = _spatial_scene(setup).objects[setup.target_object]
        lo, hi = obj.mesh_vertices.min(0), obj.mesh_vertices.max(0)
        box = 0.5 * (lo + hi) + _CUBE * (0.5 * (hi - lo))  # (8, 3) in the body frame
        pos, quat = data.xpos[obj.body_id], data.xquat[obj.body_id]
        corners = pos + box @ se3.matrix_from_quat(quat).T
        for i, j in _EDGES:
            d.draw_polyline3d(corners[[i, j]], TARGET_RGBA, TARGET_PX)
        bank = _bank(setup)
        if 0 <= trial.selected < len(self.paths):
            d.draw_polyline3d(self.paths[trial.selected], SELECTED_RGBA, SELECTED_TRAJECTORY_PX)
            if trial.phase == "reach":
                grasp = bank.grasps[trial.selected]
                d.draw_spatial_hand(grasp.pose, grasp.open_aperture_m, self.hand, SELECTED_HAND_RGBA)
        if np.linalg.norm(trial.user) > 1e-9:
            tcp = trial.grip.tcp_pose(data)[:3]
            d.draw_arrow3d(tcp, tcp + ARROW_S * trial.user, USER_RGBA, ARROW_RADIUS_M)


def _spatial_scene(setup: SpatialTrialSetup) -> SpatialScene:
    return setup.scene  # type: ignore[return-value]  # a SpatialTrialSetup's


def _bank(setup: SpatialTrialSetup) -> SpatialTrajectoryBank:
    return setup.plan.bank  # type: ignore[return-value]  # a SpatialAssistancePlan's


def _view_points(setup: SpatialTrialSetup) -> FloatArray:
    """(k, 3) world points the camera frames: every object's bounding box at the settled
    state, the hand's TCP there and every candidate's trajectory."""
    scene, bank = _spatial_scene(setup), _bank(setup)
    points = [scene.gripper.tcp_pose(scene.new_data())[None, :3]]
    for obj in scene.objects:
        lo, hi = obj.mesh_vertices.min(0), obj.mesh_vertices.max(0)
        box = 0.5 * (lo + hi) + _CUBE * (0.5 * (hi - lo))
        points.append(obj.pose[:3] + box @ se3.matrix_from_quat(obj.pose[3:]).T)
    points += [bank.poses[k, : bank.lengths[k], :3] for k in range(len(bank))]
    return np.concatenate(points)


class _SpatialSession(_Session):
    """``session._Session`` with the spatial world's parts."""

    keymap = SPATIAL_KEYMAP  # type: ignore[assignment]  # the spatial bindings

    def keymap_help(self) -> str:
        return spatial_keymap_text()

    def help_columns(self) -> tuple[str, str]:
        return spatial_overlay_columns()

    def _new_held(self) -> SpatialHeldKeys:  # type: ignore[override]  # the spatial world's
        return SpatialHeldKeys()

    def _new_trial(self) -> SpatialTeleopTrial:  # type: ignore[override]  # the spatial world's
        assert isinstance(self.setup, SpatialTrialSetup)
        return SpatialTeleopTrial(
            self.setup, self.data, self.assist_mode, assisted=self.assisted, timeout_s=self.timeout_s
        )

    def _new_overlay(self, scn: mujoco.MjvScene) -> _SpatialOverlay:  # type: ignore[override]
        assert isinstance(self.setup, SpatialTrialSetup)
        # The viewer takes its rendering flags from its user scene: no shadows (``SHADOWS``).
        scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(SHADOWS)
        return _SpatialOverlay(scn, self.setup)

    def _place_camera(self, cam: mujoco.MjvCamera) -> None:
        assert isinstance(self.setup, SpatialTrialSetup)
        place_framed(
            cam,
            _view_points(self.setup),
            azimuth_deg=CAMERA_AZIMUTH_DEG,
            elevation_deg=CAMERA_ELEVATION_DEG,
            fovy_deg=float(self.setup.scene.model.vis.global_.fovy),
            margin=CAMERA_MARGIN,
        )

    robot: Robot = Robot.FLOATING  # what carries the gripper in every scene of the session

    def _prepare_scene(self, seed: int) -> SpatialTrialSetup:
        return _prepare_spatial(seed, self.n_objects, self.scene_file, robot=self.robot)


def _prepare_spatial(
    seed: int,
    n_objects: int,
    scene: Path | None,
    target: int | None = None,
    *,
    robot: Robot = Robot.FLOATING,
) -> SpatialTrialSetup:
    """A spatial setup on generated clutter from ``seed``, or on the user's ``scene`` file (its
    grasps sampled with ``seed``, so the new-scene key gives new candidates on the same objects),
    the gripper carried by ``robot``."""
    if scene is None:
        return SpatialTrialSetup.prepare(seed, n_objects, target=target, robot=robot)
    return SpatialTrialSetup.prepare(
        seed, target=target, scene=SpatialScene.from_mjcf(scene).with_robot(robot)
    )


def run_spatial_teleop(
    *,
    seed: int = 0,
    n_objects: int = DEFAULT_SPATIAL_OBJECTS,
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
    robot: Robot | str = Robot.FLOATING,
) -> TeleopSummary:
    """``session.run_teleop`` in the spatial world (the same options): teleoperate in the viewer
    until quit, then write each trial's recordings. ``scene`` is a user's MJCF file of free-joint
    bodies instead of clutter from ``seed``; ``robot`` carries the gripper ("floating" or "jaco").
    Raises ``session.NoDisplayError`` without a display."""
    mode, robot = Mode.parse(mode), Robot.parse(robot)
    _check_options(rerun=rerun, video=video, width=width, height=height, max_seconds=max_seconds)
    check_timeout(timeout_s)
    scene_path = Path(scene) if scene is not None else None
    setup = _prepare_spatial(seed, n_objects, scene_path, target, robot=robot)
    session = _SpatialSession(setup, mode, seed, n_objects, scene_path, timeout_s=timeout_s)
    session.robot = robot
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
