"""SE(3) and quaternion algebra on poses ``[..., 7] = (x, y, z, qw, qx, qy, qz)`` in MuJoCo's world.

Quaternions are in MuJoCo's order ``(w, x, y, z)``, unit, with q and -q the same rotation; the
canonical form has w >= 0 (at w = 0 both signs remain, as they are the same half-turn). A pose
``T_a_b`` maps frame-b coordinates to frame a: ``p_a = R(q) p_b + t``. Functions returning
quaternions or poses renormalise and canonicalise them, except the raw algebra
``quat_multiply``, ``quat_conjugate`` (which, like MuJoCo's, keep the signs the product gives).
All functions broadcast over leading dimensions.

Inputs must be arrays of real numbers (``InvalidTypeError`` otherwise) of the documented trailing
shape, with leading shapes that broadcast (``InvalidArgumentError`` otherwise); a quaternion of
zero norm raises ``InvalidArgumentError``. As in ``se2``, NaN and inf pass through.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError

# The sibling's checks, so both modules reject bad input with the same words.
from mjassist.geometry.se2 import _as_real, _broadcast

_SHAPES = {
    3: "(..., 3) = (x, y, z)",
    4: "(..., 4) = (qw, qx, qy, qz)",
    7: "(..., 7) = (x, y, z, qw, qx, qy, qz)",
}


def _as_trailing(value: ArrayLike, name: str, n: int) -> FloatArray:
    arr = _as_real(value, name)
    if arr.shape[-1:] != (n,):
        raise InvalidArgumentError(f"{name} must have shape {_SHAPES[n]}; got shape {arr.shape}")
    return arr


def _as_matrix(value: ArrayLike, name: str) -> FloatArray:
    arr = _as_real(value, name)
    if arr.shape[-2:] != (3, 3):
        raise InvalidArgumentError(f"{name} must have shape (..., 3, 3); got shape {arr.shape}")
    return arr


def _canonical(q: FloatArray) -> FloatArray:
    """Unit ``q`` with w >= 0, without the checks (the callers have made them)."""
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0.0):
        where = tuple(int(i) for i in np.argwhere(norm[..., 0] == 0.0)[0])
        raise InvalidArgumentError(
            f"a quaternion must have non-zero norm; got {_brief(q[where])} at index {where}"
        )
    # A norm already 1 to rounding is left alone, so normalising twice changes no bit.
    norm = np.where(np.abs(norm - 1.0) <= 8 * np.finfo(np.float64).eps, 1.0, norm)
    return np.where(q[..., :1] < 0.0, -q, q) / norm


def identity(shape: tuple[int, ...] = ()) -> FloatArray:
    """Identity poses ``[*shape, 7]`` (zero translation, q = (1, 0, 0, 0))."""
    if not isinstance(shape, tuple) or not all(
        isinstance(n, int | np.integer) and not isinstance(n, bool) and n >= 0 for n in shape
    ):
        raise InvalidTypeError(f"shape must be a tuple of non-negative ints; got {_brief(shape)}")
    out = np.zeros((*shape, 7))
    out[..., 3] = 1.0
    return out


def quat_normalize(q: ArrayLike) -> FloatArray:
    """Unit quaternions ``[..., 4]`` with w >= 0."""
    return _canonical(_as_trailing(q, "q", 4))


def _mul(a: FloatArray, b: FloatArray) -> FloatArray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def quat_multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` ``[..., 4]`` (rotate by b, then by a), as ``mju_mulQuat``."""
    qa, qb = _as_trailing(a, "a", 4), _as_trailing(b, "b", 4)
    _broadcast("a", qa.shape[:-1], "b", qb.shape[:-1])
    return _mul(qa, qb)


def quat_conjugate(q: ArrayLike) -> FloatArray:
    """``(w, -x, -y, -z)`` ``[..., 4]``: the inverse rotation of a unit quaternion."""
    return _as_trailing(q, "q", 4) * np.array([1.0, -1.0, -1.0, -1.0])


def _rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    # v + 2 w (u x v) + 2 u x (u x v): two cross products, cheaper than building R.
    w, u = q[..., :1], q[..., 1:]
    uv = np.cross(u, v)
    return v + 2.0 * (w * uv + np.cross(u, uv))


def quat_rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Vectors ``v`` ``[..., 3]`` rotated by ``q`` ``[..., 4]`` (normalised first)."""
    qq, vv = _as_trailing(q, "q", 4), _as_trailing(v, "v", 3)
    _broadcast("q", qq.shape[:-1], "v", vv.shape[:-1])
    return _rotate(_canonical(qq), vv)


def matrix_from_quat(q: ArrayLike) -> FloatArray:
    """Rotation matrices ``[..., 3, 3]`` of quaternions ``[..., 4]`` (normalised first)."""
    w, x, y, z = np.moveaxis(_canonical(_as_trailing(q, "q", 4)), -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, -1) for r in rows], -2)


def quat_from_matrix(R: ArrayLike) -> FloatArray:
    """Canonical unit quaternions ``[..., 4]`` of rotation matrices ``[..., 3, 3]``.

    Shepperd's method: of the four quantities 4 q_k q (k = w, x, y, z), each a linear function of
    R, take the one with the largest diagonal 4 q_k^2 and normalise it, so no square root of a
    small, cancelling number is ever taken, whatever the angle."""
    M = _as_matrix(R, "R")
    r = {(i, j): M[..., i, j] for i in range(3) for j in range(3)}
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    cand = np.stack(
        [
            np.stack([1 + tr, r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]], -1),
            np.stack([r[2, 1] - r[1, 2], 1 + 2 * r[0, 0] - tr, r[0, 1] + r[1, 0], r[0, 2] + r[2, 0]], -1),
            np.stack([r[0, 2] - r[2, 0], r[0, 1] + r[1, 0], 1 + 2 * r[1, 1] - tr, r[1, 2] + r[2, 1]], -1),
            np.stack([r[1, 0] - r[0, 1], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], 1 + 2 * r[2, 2] - tr], -1),
        ],
        -2,
    )  # [..., 4, 4], row k = 4 q_k q
    k = np.argmax(np.diagonal(cand, axis1=-2, axis2=-1), axis=-1)
    best = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    return _canonical(best)


def quat_exp(rotvec: ArrayLike) -> FloatArray:
    """Canonical unit quaternions ``[..., 4]`` of rotation vectors ``[..., 3]`` (axis * angle, rad)."""
    r = _as_trailing(rotvec, "rotvec", 3)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    # sin(angle / 2) / angle = sinc(angle / 2pi) / 2, exact at 0 and accurate near it.
    q = np.concatenate([np.cos(angle / 2), r * (0.5 * np.sinc(angle / (2 * np.pi)))], -1)
    return np.where(q[..., :1] < 0.0, -q, q)


def _log(q: FloatArray) -> FloatArray:
    q = _canonical(q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])  # in [0, pi] as w >= 0; accurate at both ends
    # angle / s tends to 2 / w = 2 as s -> 0, and atan2 keeps the ratio accurate until s is 0.
    factor = np.where(s > 0.0, angle / np.where(s > 0.0, s, 1.0), 2.0)
    return q[..., 1:] * factor


def quat_log(q: ArrayLike) -> FloatArray:
    """Rotation vectors ``[..., 3]`` (axis * angle, angle in [0, pi] rad) of quaternions ``[..., 4]``."""
    return _log(_as_trailing(q, "q", 4))


def _angle(a: FloatArray, b: FloatArray) -> FloatArray:
    rel = _mul(_canonical(a) * np.array([1.0, -1.0, -1.0, -1.0]), _canonical(b))
    # atan2 of |vector| and |scalar| is sign invariant and, unlike acos|<a, b>|, accurate near 0.
    return 2.0 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), np.abs(rel[..., 0]))


def quat_angle(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Angle (rad, in [0, pi]) of the rotation from a to b, ``[...]``; the same for -a or -b."""
    qa, qb = _as_trailing(a, "a", 4), _as_trailing(b, "b", 4)
    _broadcast("a", qa.shape[:-1], "b", qb.shape[:-1])
    return _angle(qa, qb)


def slerp(a: ArrayLike, b: ArrayLike, s: ArrayLike) -> FloatArray:
    """Canonical quaternions ``[..., 4]`` a fraction ``s`` ``[...]`` of the way from a to b along
    the shorter great arc: ``a * exp(s log(a^-1 b))``."""
    qa, qb, ss = _as_trailing(a, "a", 4), _as_trailing(b, "b", 4), _as_real(s, "s")
    _broadcast("a", qa.shape[:-1], "b", qb.shape[:-1])
    _broadcast("a and b", np.broadcast_shapes(qa.shape[:-1], qb.shape[:-1]), "s", ss.shape)
    qa = _canonical(qa)
    # _log canonicalises a^-1 b, which is what makes the arc the short one.
    rel = _log(_mul(qa * np.array([1.0, -1.0, -1.0, -1.0]), _canonical(qb)))
    return _canonical(_mul(qa, quat_exp(ss[..., None] * rel)))


def compose(T_a_b: ArrayLike, T_b_c: ArrayLike) -> FloatArray:
    """Pose composition ``T_a_c = T_a_b o T_b_c``. Shapes ``[..., 7]``, broadcast."""
    a, b = _as_trailing(T_a_b, "T_a_b", 7), _as_trailing(T_b_c, "T_b_c", 7)
    _broadcast("T_a_b", a.shape[:-1], "T_b_c", b.shape[:-1])
    qa = _canonical(a[..., 3:])
    t = a[..., :3] + _rotate(qa, b[..., :3])
    # Renormalising every product stops the norm drifting over long chains.
    return np.concatenate([t, _canonical(_mul(qa, b[..., 3:]))], -1)


def inverse(T_a_b: ArrayLike) -> FloatArray:
    """Pose inverse ``T_b_a`` ``[..., 7]``."""
    a = _as_trailing(T_a_b, "T_a_b", 7)
    q_inv = _canonical(a[..., 3:]) * np.array([1.0, -1.0, -1.0, -1.0])
    return np.concatenate([-_rotate(q_inv, a[..., :3]), q_inv], -1)


def between(T_w_a: ArrayLike, T_w_b: ArrayLike) -> FloatArray:
    """Relative pose ``T_a_b = T_w_a^-1 o T_w_b`` (the paper's z = v^-1 o l)."""
    return compose(inverse(T_w_a), T_w_b)


def from_rotation_translation(R: ArrayLike, t: ArrayLike) -> FloatArray:
    """Poses ``[..., 7]`` from rotation matrices ``[..., 3, 3]`` and translations ``[..., 3]`` (m)."""
    M, tt = _as_matrix(R, "R"), _as_trailing(t, "t", 3)
    _broadcast("R", M.shape[:-2], "t", tt.shape[:-1])
    q = quat_from_matrix(M)
    shape = np.broadcast_shapes(q.shape[:-1], tt.shape[:-1])
    return np.concatenate([np.broadcast_to(tt, (*shape, 3)), np.broadcast_to(q, (*shape, 4))], -1)


def rotation_matrix(T: ArrayLike) -> FloatArray:
    """Rotation matrices ``[..., 3, 3]`` of poses ``[..., 7]`` (frame axes as columns, in world)."""
    return matrix_from_quat(_as_trailing(T, "T", 7)[..., 3:])


def transform_points(T_a_b: ArrayLike, p_b: ArrayLike) -> FloatArray:
    """Map points ``[..., 3]`` (m) from frame b to frame a."""
    a, p = _as_trailing(T_a_b, "T_a_b", 7), _as_trailing(p_b, "p_b", 3)
    _broadcast("T_a_b", a.shape[:-1], "p_b", p.shape[:-1])
    return _rotate(_canonical(a[..., 3:]), p) + a[..., :3]
