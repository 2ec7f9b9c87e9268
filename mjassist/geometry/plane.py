"""The planar world's embedding in MuJoCo's 3D world: the x-z plane at y = 0.

The paper's (x, y) are world (x, z); a planar orientation theta is a rotation about world -y
(counter-clockwise with x right and z up). This module is the only place that knows which world
axes the plane uses: stages convert between plane points ``[..., 2] = (x, z)`` and world points
``[..., 3] = (x, y, z)`` and read planar poses of MuJoCo bodies through it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray

WORLD_AXES = (0, 2)  # the world axes (x, z) spanned by the plane
NORMAL_AXIS = 1  # the world axis (y) normal to the plane; the plane is at y = 0


def to_world(p_plane: ArrayLike) -> FloatArray:
    """Plane points ``[..., 2]`` (x, z) as world points ``[..., 3]`` (x, 0, z)."""
    p = np.asarray(p_plane, dtype=np.float64)
    out = np.zeros((*p.shape[:-1], 3))
    out[..., 0] = p[..., 0]
    out[..., 2] = p[..., 1]
    return out


def from_world(p_world: ArrayLike) -> FloatArray:
    """World points ``[..., 3]`` projected onto the plane: ``[..., 2]`` (x, z), a copy."""
    return np.array(np.asarray(p_world, dtype=np.float64)[..., WORLD_AXES])


def theta_of(xmat: ArrayLike) -> FloatArray:
    """The planar angle (rad) of rotations ``[..., 9]`` (MuJoCo's row-major ``xmat``) that turn
    only about y: the angle of the body's x axis in the (x, z) plane."""
    R = np.asarray(xmat, dtype=np.float64)
    return np.arctan2(R[..., 6], R[..., 0])


def planar_pose(xpos: ArrayLike, xmat: ArrayLike) -> FloatArray:
    """Planar poses ``[..., 3]`` (x, z, theta) of bodies at world positions ``[..., 3]`` with
    rotations ``[..., 9]`` (``data.xpos[b]``, ``data.xmat[b]``)."""
    p = np.asarray(xpos, dtype=np.float64)
    return np.stack([p[..., 0], p[..., 2], theta_of(xmat)], -1)
