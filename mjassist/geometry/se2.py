"""SE(2) algebra on poses ``[..., 3] = (x, z, theta)`` in the world x-z plane.

``theta`` is the rotation about world -y: positive turns counter-clockwise when x points right
and z up, so the frame's first axis is ``(cos theta, sin theta)`` in (x, z). Angles are wrapped
to (-pi, pi]. All functions broadcast over leading dimensions.

Inputs must be arrays of real numbers (strings, bools, complex numbers and ragged nesting raise
``InvalidTypeError``) of the documented trailing shape, with leading shapes that broadcast
(``InvalidArgumentError`` otherwise). Like numpy, the algebra passes NaN and inf through: callers
that need finite poses check them where they enter.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError


def _as_real(value: ArrayLike, name: str) -> FloatArray:
    """``value`` as a float64 array; InvalidTypeError unless it holds real numbers."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as err:  # ragged nesting
        raise InvalidTypeError(f"{name} must be an array of real numbers; got {_brief(value)}") from err
    if arr.dtype.kind not in "iuf":
        raise InvalidTypeError(
            f"{name} must be an array of real numbers; got dtype {arr.dtype}: {_brief(value)}"
        )
    return arr.astype(np.float64, copy=False)


def _broadcast(name_a: str, a: tuple[int, ...], name_b: str, b: tuple[int, ...]) -> None:
    try:
        np.broadcast_shapes(a, b)
    except ValueError:
        raise InvalidArgumentError(
            f"the leading shapes of {name_a} {a} and {name_b} {b} must broadcast against each other"
        ) from None


def wrap_angle(theta_rad: ArrayLike) -> FloatArray:
    """Wrap angles to (-pi, pi]. Shape preserved."""
    theta = _as_real(theta_rad, "theta_rad")
    wrapped = np.pi - np.mod(np.pi - theta, 2.0 * np.pi)
    return wrapped


def angle_difference(theta_a_rad: ArrayLike, theta_b_rad: ArrayLike) -> FloatArray:
    """The signed angle from b to a, in [-pi, pi] (rad): ``atan2(sin d, cos d)`` of d = a - b,
    the form every distance between planar orientations uses. Broadcasts."""
    d = np.subtract(theta_a_rad, theta_b_rad, dtype=np.float64)
    unit = np.exp(1j * d)
    return np.arctan2(unit.imag, unit.real)  # np.angle(unit), without its wrapper's overhead


def wrap_angle_scalar(theta_rad: float) -> float:
    """One angle wrapped to [-pi, pi] by the exact IEEE remainder: the cheap form for a Python
    float in a control loop (it and ``angle_difference`` may differ in the last bit)."""
    return math.remainder(theta_rad, 2.0 * math.pi)


def _as_pose(pose: ArrayLike, name: str) -> FloatArray:
    arr = _as_real(pose, name)
    if arr.shape[-1:] != (3,):
        raise InvalidArgumentError(f"{name} must have shape (..., 3) = (x, z, theta); got shape {arr.shape}")
    return arr


def rotation(theta_rad: ArrayLike) -> FloatArray:
    """Rotation matrices ``[..., 2, 2]`` mapping frame (x, z) coordinates to world (x, z)."""
    theta = _as_real(theta_rad, "theta_rad")
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def compose(T_a_b: ArrayLike, T_b_c: ArrayLike) -> FloatArray:
    """Pose composition ``T_a_c = T_a_b o T_b_c``. Shapes ``[..., 3]``, broadcast."""
    a = _as_pose(T_a_b, "T_a_b")
    b = _as_pose(T_b_c, "T_b_c")
    _broadcast("T_a_b", a.shape[:-1], "T_b_c", b.shape[:-1])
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
    p = _as_real(p_b, "p_b")
    if p.shape[-1:] != (2,):
        raise InvalidArgumentError(f"p_b must have shape (..., 2) = (x, z); got shape {p.shape}")
    _broadcast("T_a_b", a.shape[:-1], "p_b", p.shape[:-1])
    R = rotation(a[..., 2])
    return np.einsum("...ij,...j->...i", R, p) + a[..., :2]


def identity(shape: tuple[int, ...] = ()) -> FloatArray:
    """Identity poses of the given leading shape."""
    if not isinstance(shape, tuple) or not all(
        isinstance(n, int | np.integer) and not isinstance(n, bool) and n >= 0 for n in shape
    ):
        raise InvalidTypeError(f"shape must be a tuple of non-negative ints; got {_brief(shape)}")
    return np.zeros((*shape, 3))
