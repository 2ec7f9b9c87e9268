"""Users' own scenes: an MJCF file of planar-constrained bodies, merged into the gripper scene.

The contract: every top-level body of the file's worldbody is one object on exactly three
joints, a slide along x, a slide along z and a hinge about y (either sign), at y = 0 and
rotated, if at all, only about y; child bodies are rigid parts of it (no joints). Every number
in the file is finite. Objects start at most ``MAX_PENETRATION_M`` into each other and into the
gripper at its home pose (they may start sunk into the floor: settling lifts them) and, once
settled, at most that deep into anything. The gripper, floor, lights, camera and scanner
viewpoints come from the shipped ``scene.xml``.

Each check raises ``SceneFileError`` with a one-line message naming the file, the body and the
field or the other body; the checks beyond the planar contract are in ``scene_checks``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from mjassist.errors import SceneFileError
from mjassist.scene.checks import USER_PREFIX, check_finite_file
from mjassist.scene.objects import OBJECT_GROUP

_AXIS_TOL = 1e-6
_PLANAR_RULE = "slide-x (axis 1 0 0), slide-z (axis 0 0 1) and hinge-y (axis 0 -1 0 or 0 1 0)"


def one_line(err: BaseException) -> str:
    """MuJoCo's multi-line parser and compiler messages, on one line."""
    text = ""
    for line in (ln.strip() for ln in str(err).splitlines()):
        if line:
            text += line if not text else (" " if text.endswith(":") else "; ") + line
    return text.removeprefix("Error: ")


def _is_axis(axis: np.ndarray, target: tuple[float, float, float], either_sign: bool = False) -> bool:
    a = np.asarray(axis, float)
    n = np.linalg.norm(a)
    if n == 0:
        return False
    cos = float(np.dot(a / n, target))
    return abs(abs(cos) - 1.0) < _AXIS_TOL if either_sign else abs(cos - 1.0) < _AXIS_TOL


def _check_planar(body: mujoco.MjsBody, path: Path, label: str) -> None:
    joints = list(body.joints)
    kinds = []
    for j in joints:
        if j.type == mujoco.mjtJoint.mjJNT_SLIDE and _is_axis(j.axis, (1, 0, 0)):
            kinds.append("x")
        elif j.type == mujoco.mjtJoint.mjJNT_SLIDE and _is_axis(j.axis, (0, 0, 1)):
            kinds.append("z")
        elif j.type == mujoco.mjtJoint.mjJNT_HINGE and _is_axis(j.axis, (0, 1, 0), either_sign=True):
            kinds.append("theta")
        else:
            kinds.append(f"{j.type.name[6:].lower()} axis {np.round(list(j.axis), 3).tolist()}")
    if sorted(kinds) != ["theta", "x", "z"]:
        raise SceneFileError(
            f"{path}: body {label} is not planar-constrained: its joints are {kinds or 'none'}; "
            f"an object needs exactly {_PLANAR_RULE}"
        )
    for child in body.bodies:
        if list(child.joints):
            raise SceneFileError(
                f"{path}: child body {child.name or '(unnamed)'} of {label} has joints; an object's "
                "child bodies must be rigidly attached (no joints)"
            )


# -- every number finite -----------------------------------------------------------------


def load_user_objects(
    path: Path,
    scene: mujoco.MjSpec,
    *,
    check_body: Callable[[mujoco.MjsBody, Path, str], None] | None = None,
    kind: str = "planar",
) -> tuple[mujoco.MjSpec, list[str]]:
    """Attach the objects of the MJCF at ``path`` to ``scene``; returns it and the body names.

    ``check_body(body, path, label)`` raises SceneFileError for a top-level body that breaks the
    world's rule (default the planar one); ``kind`` names the objects in the missing-file message."""
    check = _check_planar if check_body is None else check_body
    if not path.is_file():
        raise SceneFileError(f"scene file {path} does not exist (give an MJCF .xml of {kind} objects)")
    check_finite_file(path)
    try:
        user = mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        raise SceneFileError(f"{path} does not parse as MJCF: {one_line(err)}") from err
    bodies = list(user.worldbody.bodies)
    if not bodies:
        raise SceneFileError(f"{path} has no bodies in its worldbody; it must hold at least one object")
    for i, body in enumerate(bodies):
        if not body.name:
            body.name = f"object_{i}"
        check(body, path, repr(body.name))
    for geom in user.geoms:
        # Groups 1-3 belong to the floor or table and the gripper, which the sensors ignore.
        geom.group = OBJECT_GROUP
    names = [USER_PREFIX + b.name for b in bodies]
    try:
        scene.attach(user, frame=scene.worldbody.add_frame(), prefix=USER_PREFIX)
    except ValueError as err:
        raise SceneFileError(
            f"{path}: the objects do not merge into the gripper scene: {one_line(err)}"
        ) from err
    return scene, names


def check_in_plane(model: mujoco.MjModel, names: list[str], path: Path) -> None:
    """After compiling (so euler or axis-angle orientations are resolved): each object sits at
    y = 0 and is rotated only about y."""
    for name in names:
        b = model.body(name).id
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.body_quat[b])
        if abs(model.body_pos[b][1]) > _AXIS_TOL or not _is_axis(R.reshape(3, 3)[:, 1], (0, 1, 0)):
            raise SceneFileError(
                f"{path}: body {name[len(USER_PREFIX) :]!r} must sit in the plane y = 0 and be "
                f"rotated only about y; it has pos {model.body_pos[b].tolist()} "
                f"and quat {model.body_quat[b].tolist()}"
            )
