"""The pose-space interface every stage reaches poses through, and its SE(2) and SE(3) implementations.

A pose space says how poses are stored (``dim`` numbers, the translation first), how they
compose and invert, how far apart two are (translation and rotation separately, as the kernels,
selection, intent and trajectories need them), how to wrap or normalise a pose to its canonical
form and how to interpolate. ``SE2`` is the paper's plane, poses ``[..., 3] = (x, z, theta)``;
``SE3`` is MuJoCo's space, poses ``[..., 7] = (x, y, z, qw, qx, qy, qz)`` with unit quaternions
(q and -q the same rotation), with the same methods. All methods broadcast over leading
dimensions and return new arrays.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.geometry import se2, se3


@runtime_checkable
class PoseSpace(Protocol):
    """What a stage may do with poses, whatever the world's dimension."""

    name: str
    dim: int  # numbers per pose
    translation_dim: int  # numbers per translation (the first ``translation_dim`` of a pose)

    def identity(self, shape: tuple[int, ...] = ()) -> FloatArray:
        """Identity poses of leading shape ``shape``."""
        ...

    def compose(self, T_a_b: ArrayLike, T_b_c: ArrayLike) -> FloatArray:
        """``T_a_c = T_a_b o T_b_c``."""
        ...

    def inverse(self, T_a_b: ArrayLike) -> FloatArray:
        """``T_b_a``."""
        ...

    def between(self, T_w_a: ArrayLike, T_w_b: ArrayLike) -> FloatArray:
        """``T_a_b = T_w_a^-1 o T_w_b`` (the paper's z = v^-1 o l)."""
        ...

    def translation(self, pose: ArrayLike) -> FloatArray:
        """``[..., translation_dim]`` positions (m), a copy."""
        ...

    def with_translation(self, pose: ArrayLike, translation: ArrayLike) -> FloatArray:
        """``pose`` with its translation replaced by ``translation``."""
        ...

    def translation_distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """Euclidean distance between the translations (m)."""
        ...

    def rotation_distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """The angle of the rotation from a to b, in [0, pi] (rad)."""
        ...

    def normalize(self, pose: ArrayLike) -> FloatArray:
        """The canonical form of a pose (wrapped angle; unit quaternion with w >= 0)."""
        ...

    def kernel_coordinates(self, poses: ArrayLike, origin: ArrayLike) -> FloatArray:
        """Euclidean coordinates of poses (the translation relative to ``origin``, then the
        rotation's embedding) in which squared distances split into a translation and a rotation
        part, as kernel densities and k-d trees need."""
        ...

    def interpolate(self, a: ArrayLike, b: ArrayLike, s: ArrayLike) -> FloatArray:
        """Poses a fraction ``s`` (0 at a, 1 at b) of the way from a to b: linear in
        translation, the short way in rotation."""
        ...


class SE2Space:
    """SE(2) on the world x-z plane: poses ``[..., 3] = (x, z, theta)``, theta about world -y."""

    name = "SE(2)"
    dim = 3
    translation_dim = 2

    def identity(self, shape: tuple[int, ...] = ()) -> FloatArray:
        return se2.identity(shape)

    def compose(self, T_a_b: ArrayLike, T_b_c: ArrayLike) -> FloatArray:
        return se2.compose(T_a_b, T_b_c)

    def inverse(self, T_a_b: ArrayLike) -> FloatArray:
        return se2.inverse(T_a_b)

    def between(self, T_w_a: ArrayLike, T_w_b: ArrayLike) -> FloatArray:
        return se2.between(T_w_a, T_w_b)

    def translation(self, pose: ArrayLike) -> FloatArray:
        return np.array(np.asarray(pose, dtype=np.float64)[..., :2])

    def with_translation(self, pose: ArrayLike, translation: ArrayLike) -> FloatArray:
        out = np.array(pose, dtype=np.float64)
        out[..., :2] = translation
        return out

    def angle(self, pose: ArrayLike) -> FloatArray:
        """The rotation angle theta (rad) of planar poses: SE(2)'s whole rotation."""
        return np.array(np.asarray(pose, dtype=np.float64)[..., 2])

    def translation_distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        d = np.asarray(a, dtype=np.float64)[..., :2] - np.asarray(b, dtype=np.float64)[..., :2]
        return np.asarray(np.hypot(d[..., 0], d[..., 1]))

    def angle_difference(self, theta_a: ArrayLike, theta_b: ArrayLike) -> FloatArray:
        """The signed angle from theta_b to theta_a, wrapped to [-pi, pi] (rad)."""
        return se2.angle_difference(theta_a, theta_b)

    def rotation_distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        theta_a = np.asarray(a, dtype=np.float64)[..., 2]
        theta_b = np.asarray(b, dtype=np.float64)[..., 2]
        return np.abs(se2.angle_difference(theta_a, theta_b))

    def kernel_coordinates(self, poses: ArrayLike, origin: ArrayLike) -> FloatArray:
        """``[..., 4]`` = (x - x0, z - z0, cos theta, sin theta): coordinates in which a squared
        Euclidean distance splits into the squared translation and 2 - 2 cos(dtheta), the form
        Gaussian x von Mises kernels and k-d trees on the translation use. ``origin`` (3,)
        centres the translation (keeping the numbers small)."""
        p = np.asarray(poses, dtype=np.float64)
        o = np.asarray(origin, dtype=np.float64)
        xz = p[..., :2] - o[:2]
        return np.concatenate([xz, np.cos(p[..., 2:3]), np.sin(p[..., 2:3])], axis=-1)

    def normalize(self, pose: ArrayLike) -> FloatArray:
        out = np.array(pose, dtype=np.float64)
        out[..., 2] = se2.wrap_angle(out[..., 2])
        return out

    def interpolate(self, a: ArrayLike, b: ArrayLike, s: ArrayLike) -> FloatArray:
        pa = np.asarray(a, dtype=np.float64)
        pb = np.asarray(b, dtype=np.float64)
        frac = np.asarray(s, dtype=np.float64)[..., None]
        xz = pa[..., :2] + frac * (pb[..., :2] - pa[..., :2])
        theta = pa[..., 2] + frac[..., 0] * se2.angle_difference(pb[..., 2], pa[..., 2])
        return np.concatenate([xz, se2.wrap_angle(theta)[..., None]], axis=-1)


SE2 = SE2Space()


class SE3Space:
    """SE(3) in MuJoCo's world frame: poses ``[..., 7] = (x, y, z, qw, qx, qy, qz)``, unit
    quaternions in MuJoCo's order with q and -q the same rotation (canonically w >= 0)."""

    name = "SE(3)"
    dim = 7
    translation_dim = 3

    def identity(self, shape: tuple[int, ...] = ()) -> FloatArray:
        return se3.identity(shape)

    def compose(self, T_a_b: ArrayLike, T_b_c: ArrayLike) -> FloatArray:
        return se3.compose(T_a_b, T_b_c)

    def inverse(self, T_a_b: ArrayLike) -> FloatArray:
        return se3.inverse(T_a_b)

    def between(self, T_w_a: ArrayLike, T_w_b: ArrayLike) -> FloatArray:
        return se3.between(T_w_a, T_w_b)

    def translation(self, pose: ArrayLike) -> FloatArray:
        return np.array(np.asarray(pose, dtype=np.float64)[..., :3])

    def with_translation(self, pose: ArrayLike, translation: ArrayLike) -> FloatArray:
        out = np.array(pose, dtype=np.float64)
        out[..., :3] = translation
        return out

    def translation_distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        d = np.asarray(a, dtype=np.float64)[..., :3] - np.asarray(b, dtype=np.float64)[..., :3]
        return np.asarray(np.linalg.norm(d, axis=-1))

    def rotation_distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        qa = np.asarray(a, dtype=np.float64)[..., 3:]
        qb = np.asarray(b, dtype=np.float64)[..., 3:]
        return se3.quat_angle(qa, qb)

    def kernel_coordinates(self, poses: ArrayLike, origin: ArrayLike) -> FloatArray:
        """``[..., 12]`` = (t - t0, R.flatten() / sqrt 2): the rotation matrix, unlike the
        quaternion, is the same for q and -q, and ``|R_a - R_b|_F^2 = 4 - 4 cos(dtheta)``, so a
        squared Euclidean distance splits into the squared translation and 2 - 2 cos(dtheta),
        as SE(2)'s (cos theta, sin theta) gives. ``origin`` (7,) centres the translation."""
        p = np.asarray(poses, dtype=np.float64)
        o = np.asarray(origin, dtype=np.float64)
        R = se3.rotation_matrix(p)
        flat = R.reshape(*R.shape[:-2], 9) / np.sqrt(2.0)
        return np.concatenate([p[..., :3] - o[:3], flat], axis=-1)

    def normalize(self, pose: ArrayLike) -> FloatArray:
        out = np.array(pose, dtype=np.float64)
        out[..., 3:] = se3.quat_normalize(out[..., 3:])
        return out

    def interpolate(self, a: ArrayLike, b: ArrayLike, s: ArrayLike) -> FloatArray:
        pa = np.asarray(a, dtype=np.float64)
        pb = np.asarray(b, dtype=np.float64)
        frac = np.asarray(s, dtype=np.float64)
        t = pa[..., :3] + frac[..., None] * (pb[..., :3] - pa[..., :3])
        q = se3.slerp(pa[..., 3:], pb[..., 3:], frac)
        shape = np.broadcast_shapes(t.shape[:-1], q.shape[:-1])
        return np.concatenate([np.broadcast_to(t, (*shape, 3)), np.broadcast_to(q, (*shape, 4))], -1)


SE3 = SE3Space()
