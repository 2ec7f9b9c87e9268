"""SE(2) algebra on poses ``[..., 3] = (x, z, theta)`` in the world x-z plane.

``theta`` is the rotation about world -y: positive turns counter-clockwise when x points right
and z up, so the frame's first axis is ``(cos theta, sin theta)`` in (x, z). Angles are wrapped
to (-pi, pi]. All functions broadcast over leading dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def wrap_angle(theta_rad: ArrayLike) -> FloatArray:
    """Wrap angles to (-pi, pi]. Shape preserved."""
    theta = np.asarray(theta_rad, dtype=np.float64)
    wrapped = np.pi - np.mod(np.pi - theta, 2.0 * np.pi)
    return wrapped


def _as_pose(pose: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(pose, dtype=np.float64)
    if arr.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (..., 3) = (x, z, theta); got shape {arr.shape}")
    return arr


def rotation(theta_rad: ArrayLike) -> FloatArray:
    """Rotation matrices ``[..., 2, 2]`` mapping frame (x, z) coordinates to world (x, z)."""
    theta = np.asarray(theta_rad, dtype=np.float64)
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def compose(T_a_b: ArrayLike, T_b_c: ArrayLike) -> FloatArray:
    """Pose composition ``T_a_c = T_a_b o T_b_c``. Shapes ``[..., 3]``, broadcast."""
    a = _as_pose(T_a_b, "T_a_b")
    b = _as_pose(T_b_c, "T_b_c")
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    z = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, z, wrap_angle(a[..., 2] + b[..., 2])], -1)


def inverse(T_a_b: ArrayLike) -> FloatArray:
    """Pose inverse ``T_b_a``. Shape ``[..., 3]``."""
    a = _as_pose(T_a_b, "T_a_b")
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -(c * a[..., 0] + s * a[..., 1])
    z = -(-s * a[..., 0] + c * a[..., 1])
    return np.stack([x, z, wrap_angle(-a[..., 2])], -1)


def between(T_w_a: ArrayLike, T_w_b: ArrayLike) -> FloatArray:
    """Relative pose ``T_a_b = T_w_a^-1 o T_w_b`` (the paper's z = v^-1 o l)."""
    return compose(inverse(T_w_a), T_w_b)


def transform_points(T_a_b: ArrayLike, p_b: ArrayLike) -> FloatArray:
    """Map points ``[..., 2]`` from frame b to frame a."""
    a = _as_pose(T_a_b, "T_a_b")
    p = np.asarray(p_b, dtype=np.float64)
    R = rotation(a[..., 2])
    return np.einsum("...ij,...j->...i", R, p) + a[..., :2]


def identity(shape: tuple[int, ...] = ()) -> FloatArray:
    """Identity poses of the given leading shape."""
    return np.zeros((*shape, 3))
