"""Users' own spatial scenes: an MJCF file of free-joint bodies, merged into the spatial scene.

The contract: every top-level body of the file's worldbody is one object with exactly one free
joint; child bodies are rigid parts of it (no joints). Every number in the file is finite.
Objects start at most ``MAX_PENETRATION_M`` into each other and into the gripper at its home
pose (they may start sunk into the table: settling lifts them) and, once settled, at most that
deep into anything. The gripper, table, lights and cameras come from the shipped spatial
``scene.xml``. Each check raises ``SceneFileError`` with a one-line message naming the file and
the body; the checks shared with the planar world are in ``checks``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from mjassist.errors import SceneFileError
from mjassist.hands.spatial import SpatialGripperIndex
from mjassist.scene.checks import check_overlaps, not_settled_message
from mjassist.scene.physics import NotSettledError
from mjassist.scene.user_scene import load_user_objects


def _check_free(body: mujoco.MjsBody, path: Path, label: str) -> None:
    kinds = [j.type.name[6:].lower() for j in body.joints]
    if kinds != ["free"]:
        raise SceneFileError(
            f"{path}: body {label} must have exactly one free joint (<freejoint/>); its joints are "
            f"{kinds or 'none'}"
        )
    for child in body.bodies:
        if list(child.joints):
            raise SceneFileError(
                f"{path}: child body {child.name or '(unnamed)'} of {label} has joints; an object's "
                "child bodies must be rigidly attached (no joints)"
            )


def load_spatial_objects(path: Path, scene: mujoco.MjSpec) -> tuple[mujoco.MjSpec, list[str]]:
    """Attach the free-joint objects of the MJCF at ``path`` to ``scene``; returns it and the
    objects' body names (``user_scene.load_user_objects`` with the spatial rule)."""
    return load_user_objects(path, scene, check_body=_check_free, kind="free-joint")


def check_spatial_overlaps(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    names: list[str],
    gripper: SpatialGripperIndex,
    path: Path,
    *,
    settled: bool,
) -> None:
    """``checks.check_overlaps`` with the spatial gripper's bodies and home pose."""
    x, y, z = gripper.tcp_pose(data)[:3]
    home = f"TCP at x = {x:.2f}, y = {y:.2f}, z = {z:.2f} m, open"
    check_overlaps(
        model, data, names, frozenset(int(b) for b in gripper.body_ids), home, path, settled=settled
    )


def spatial_not_settled_message(
    model: mujoco.MjModel, err: NotSettledError, names: list[str], path: Path, max_time_s: float
) -> str:
    """``checks.not_settled_message`` for objects on the table."""
    return not_settled_message(model, err, names, path, max_time_s, support="table", axes="xyz")
