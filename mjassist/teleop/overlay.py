"""What the viewer draws over a trial (either world's session): numbered candidates, the
selected one, the target, the user's input; and where its camera looks.

``PlanarOverlay`` draws into the viewer's user scene as ``video.TrialRenderer`` draws into a
video: every candidate with its number (``candidate_labels``: the bank index, the intended one
starred; near ones share a label) and trajectory once (static; faint once the hand closed), then
each frame the target's outline, the selected candidate highlighted and the user's input arrow.
``place_framed`` frames a free camera on the workspace below the top ``HELP_TOP`` of the window,
where the session's status and key map sit (``spatial_session`` uses both for its world).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.experiment.setup import TrialSetup
from mjassist.geometry.space import SE2
from mjassist.scene.clutter import WORKSPACE_HALF_WIDTH_M
from mjassist.scene.outline import body_pose
from mjassist.teleop.trial import TeleopTrial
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

# The camera keeps the top third of the window clear of the workspace: the status (top left) and
# the key map (top right) sit there, off the hand's start and the clutter.
HELP_TOP = 0.34
CAMERA_ASPECT = 1.25  # the viewer's window (framed for it; wider windows show more at the sides)
CAMERA_MARGIN = 0.08
HAND_HEIGHT_M = 0.1  # the planar gripper's body above its TCP
HAND_HALF_WIDTH_M = 0.06  # and its open fingers either side
FADED_ALPHA = 0.25  # the candidates' overlays once the hand closed: the grasp itself shows
LABEL_RGBA = (1.0, 1.0, 1.0, 1.0)  # candidates' numbers; the intended one's in the target's magenta
LABEL_RISE_M = 0.012  # a number sits this far above its candidate's TCP
LABEL_MERGE_M = 0.015  # candidates nearer than this share one label


def draw_label(scn: mujoco.MjvScene, pos_m: ArrayLike, text: str, rgba: ArrayLike) -> None:
    """A text label at ``pos_m`` (3,) world m in the viewer's user scene (the viewer draws
    labels in its own font, legible at window size)."""
    if scn.ngeom >= scn.maxgeom:
        return
    geom = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(
        geom,
        mujoco.mjtGeom.mjGEOM_LABEL,
        np.zeros(3),
        np.asarray(pos_m, float),
        np.eye(3).ravel(),
        np.asarray(rgba, np.float32),
    )
    geom.label = text
    scn.ngeom += 1


def candidate_labels(
    positions_m: ArrayLike, intended: int, near_m: float = LABEL_MERGE_M
) -> list[tuple[np.ndarray, str]]:
    """The candidates' labels: (position (3,), text) per group of candidates whose ``positions_m``
    (m, 3) lie within ``near_m`` of the group's first (one label "0*/4" instead of two drawn over
    each other); a candidate's text is its index in the bank (as the logs' ``selected`` and
    ``intended``), the intended one starred."""
    p = np.asarray(positions_m, float).reshape(-1, 3)
    labels, taken = [], np.zeros(len(p), bool)
    for k in range(len(p)):
        if taken[k]:
            continue
        group = np.flatnonzero(~taken & (np.linalg.norm(p - p[k], axis=1) <= near_m))
        taken[group] = True
        labels.append((p[k], "/".join(f"{j}*" if j == intended else str(j) for j in group)))
    return labels


class PlanarOverlay:
    """The trial's overlays in the viewer's user scene, as ``TrialRenderer`` draws them in videos:
    every candidate with its number and trajectory once (static; faint once the hand closed),
    then each frame the target's outline, the selected candidate highlighted and the user's
    input arrow."""

    def __init__(self, scn: mujoco.MjvScene, setup: TrialSetup) -> None:
        self.draw, self.setup, bank = SceneDrawer(scn), setup, setup.plan.bank
        self.outlines = [gripper_outline(g.pose, g.open_aperture_m) for g in bank.grasps]
        self.paths = [path_corners(bank.states[k, : bank.lengths[k], :2]) for k in range(len(bank))]
        self._draw_static(faded=False)

    def _draw_static(self, *, faded: bool) -> None:
        scn, bank, intended = self.draw.scn, self.setup.plan.bank, self.setup.intended
        scn.ngeom = 0
        for k, (outline, path) in enumerate(zip(self.outlines, self.paths, strict=True)):
            rgba = np.array(grasp_rgba(bank.grasps[k], k, len(bank)), float)
            rgba[3] *= FADED_ALPHA if faded else 1.0
            self.draw.draw_polyline(path, (*rgba[:3], 0.5 * rgba[3]), TRAJECTORY_PX)
            for line in outline:
                self.draw.draw_polyline(line, rgba, CANDIDATE_PX)
        if not faded:
            poses = np.array([g.pose for g in bank.grasps]).reshape(-1, 3)
            at = np.column_stack([poses[:, 0], np.full(len(poses), OVERLAY_Y_M - 2 * FRONT_M), poses[:, 1]])
            for pos, text in candidate_labels(at + np.array([0.0, 0.0, LABEL_RISE_M]), intended):
                draw_label(scn, pos, text, TARGET_RGBA if "*" in text else LABEL_RGBA)
        self.n_static, self.faded = scn.ngeom, faded

    def update(self, trial: TeleopTrial, data: mujoco.MjData) -> None:
        """Redraw the dynamic overlays of ``trial`` on its state copied into ``data``."""
        d, setup = self.draw, trial.setup
        if setup is not self.setup or (trial.phase != "reach") != self.faded:
            self.setup = setup  # the next target: the same scene and bank, another intended
            self._draw_static(faded=trial.phase != "reach")
        d.scn.ngeom = self.n_static
        obj = setup.scene.objects[setup.target_object]
        d.draw_polyline(obj.outline_world(body_pose(data, obj.body_id)), TARGET_RGBA, TARGET_PX, closed=True)
        front = OVERLAY_Y_M - FRONT_M
        if 0 <= trial.selected < len(self.paths):
            d.draw_polyline(self.paths[trial.selected], SELECTED_RGBA, SELECTED_TRAJECTORY_PX, y_m=front)
            for line in self.outlines[trial.selected]:
                d.draw_polyline(line, SELECTED_RGBA, SELECTED_PX, y_m=front)
        if np.hypot(*trial.user) > 1e-9:
            tcp = SE2.translation(trial.grip.tcp_pose(data))
            d.draw_arrow(tcp, tcp + ARROW_S * trial.user, USER_RGBA, ARROW_RADIUS_M, y_m=front - FRONT_M)


def workspace_points(setup: TrialSetup) -> np.ndarray:
    """(k, 3) world points the planar viewer frames: the clutter's whole width, the objects'
    outlines where they settled, every candidate's open-hand outline and the hand at its start
    (with its body above the TCP)."""
    scene = setup.scene
    data = scene.new_data()
    xz = [obj.outline_world(body_pose(data, obj.body_id)) for obj in scene.objects]
    xz += [line for g in setup.plan.bank.grasps for line in gripper_outline(g.pose, g.open_aperture_m)]
    x, z, _ = scene.gripper.tcp_pose(data)
    xz.append(np.array([[x, z], [x, z + HAND_HEIGHT_M]]))
    edge = WORKSPACE_HALF_WIDTH_M + HAND_HALF_WIDTH_M  # where props may lie, and the hand reaching them
    xz.append(np.array([[-edge, 0.0], [edge, 0.0]]))
    points = np.concatenate(xz)
    return np.column_stack([points[:, 0], np.zeros(len(points)), points[:, 1]])


def place_framed(
    cam: mujoco.MjvCamera,
    points: np.ndarray,
    *,
    azimuth_deg: float,
    elevation_deg: float,
    fovy_deg: float,
    margin: float = CAMERA_MARGIN,
) -> None:
    """Make ``cam`` a free camera looking along (``azimuth_deg``, ``elevation_deg``) with every
    point of ``points`` (k, 3) in view below the top ``HELP_TOP`` of a ``CAMERA_ASPECT`` window."""
    from mjassist.viz.spatial_video import framing_camera

    framed = framing_camera(
        points,
        azimuth_deg=azimuth_deg,
        elevation_deg=elevation_deg,
        fovy_deg=fovy_deg,
        aspect=CAMERA_ASPECT,
        top_reserved=HELP_TOP,
        margin=margin,
    )
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:], cam.distance = framed.lookat, framed.distance
    cam.azimuth, cam.elevation = framed.azimuth, framed.elevation
