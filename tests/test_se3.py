"""SE(3) algebra against known truth: group axioms (hypothesis), q = -q, Shepperd's branches,
scipy's Rotation and MuJoCo's own quaternion routines, exp/log near 0 and pi, slerp, and the
SE3 pose space's interface, kernel embedding and bad-input errors."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation, Slerp

from mjassist.errors import InvalidArgumentError, InvalidTypeError, MjassistError
from mjassist.geometry import se3
from mjassist.geometry.space import SE3, PoseSpace


def random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)  # uniform on SO(3), both signs of w
    return np.column_stack([rng.uniform(-0.5, 0.5, (n, 3)), q])


def to_scipy(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.roll(q, -1, axis=-1))  # scipy is (x, y, z, w)


def from_scipy(r: Rotation) -> np.ndarray:
    return np.roll(r.as_quat(), 1, axis=-1)


def homogeneous(T: np.ndarray) -> np.ndarray:
    M = np.zeros((*T.shape[:-1], 4, 4))
    M[..., :3, :3] = to_scipy(T[..., 3:].reshape(-1, 4)).as_matrix().reshape(*T.shape[:-1], 3, 3)
    M[..., :3, 3] = T[..., :3]
    M[..., 3, 3] = 1.0
    return M


def assert_same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-12) -> None:
    """Equal as rotations: q and -q both count."""
    np.testing.assert_allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=atol)


def assert_same_pose(a: np.ndarray, b: np.ndarray, atol: float = 1e-12) -> None:
    np.testing.assert_allclose(a[..., :3], b[..., :3], atol=atol)
    assert_same_rotation(a[..., 3:], b[..., 3:], atol)


_unit = st.floats(-1.0, 1.0, allow_nan=False)
_quat = st.tuples(_unit, _unit, _unit, _unit).filter(lambda q: sum(x * x for x in q) > 1e-2)
_pose = st.tuples(st.tuples(_unit, _unit, _unit), _quat).map(
    lambda tq: np.r_[tq[0], np.array(tq[1]) / np.linalg.norm(tq[1])]
)


@settings(max_examples=100, deadline=None)
@given(_pose, _pose, _pose)
def test_group_axioms(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> None:
    eye = se3.identity()
    assert_same_pose(se3.compose(se3.compose(a, b), c), se3.compose(a, se3.compose(b, c)), 1e-9)
    assert_same_pose(se3.compose(a, eye), a)
    assert_same_pose(se3.compose(eye, a), a)
    assert_same_pose(se3.compose(a, se3.inverse(a)), eye)
    assert_same_pose(se3.compose(se3.inverse(a), a), eye)
    assert_same_pose(se3.inverse(se3.inverse(a)), a)
    assert_same_pose(se3.compose(a, se3.between(a, b)), b, 1e-9)
    np.testing.assert_allclose(homogeneous(se3.compose(a, b)), homogeneous(a) @ homogeneous(b), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(_pose, st.tuples(_unit, _unit, _unit))
def test_transform_points_matches_homogeneous_matrices(T: np.ndarray, p: tuple[float, ...]) -> None:
    want = (homogeneous(T) @ np.r_[p, 1.0])[:3]
    np.testing.assert_allclose(se3.transform_points(T, p), want, atol=1e-12)
    # Mapping into frame b with the inverse undoes it.
    np.testing.assert_allclose(se3.transform_points(se3.inverse(T), want), p, atol=1e-12)


def test_q_and_minus_q_are_the_same_rotation() -> None:
    T = random_poses(np.random.default_rng(0), 50)
    flipped = T * np.r_[1, 1, 1, -1, -1, -1, -1]
    np.testing.assert_allclose(se3.quat_angle(T[:, 3:], flipped[:, 3:]), 0.0, atol=1e-7)
    np.testing.assert_allclose(se3.rotation_matrix(T), se3.rotation_matrix(flipped), atol=1e-15)
    np.testing.assert_allclose(se3.quat_normalize(T[:, 3:]), se3.quat_normalize(flipped[:, 3:]))
    np.testing.assert_allclose(se3.quat_log(T[:, 3:]), se3.quat_log(flipped[:, 3:]), atol=1e-12)
    np.testing.assert_allclose(se3.compose(T, T[::-1]), se3.compose(flipped, T[::-1]), atol=1e-12)
    np.testing.assert_allclose(se3.inverse(T), se3.inverse(flipped), atol=1e-12)
    np.testing.assert_allclose(se3.transform_points(T, T[:, :3]), se3.transform_points(flipped, T[:, :3]))
    # Every quaternion the pose functions return is canonical: unit with w >= 0.
    for out in (se3.compose(T, T[::-1]), se3.inverse(flipped), se3.between(T, flipped)):
        assert np.all(out[:, 3] >= 0.0)
        np.testing.assert_allclose(np.linalg.norm(out[:, 3:], axis=-1), 1.0, atol=1e-15)


def test_quat_normalize() -> None:
    np.testing.assert_allclose(se3.quat_normalize([-2.0, 0.0, 0.0, 0.0]), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(se3.quat_normalize([[0.0, 0.0, 3.0, 4.0]]), [[0.0, 0.0, 0.6, 0.8]])
    with pytest.raises(InvalidArgumentError, match="non-zero norm"):
        se3.quat_normalize([[1.0, 0, 0, 0], [0.0, 0, 0, 0]])


def test_matrix_round_trips_and_shepperd_branches() -> None:
    rng = np.random.default_rng(1)
    R = Rotation.random(200, random_state=1).as_matrix()
    # Half-turns have w = 0: each axis makes a different diagonal the largest (every branch).
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, -1], [1, 1, 1]], float)
    half_turns = Rotation.from_rotvec(math.pi * axes / np.linalg.norm(axes, axis=-1)[:, None]).as_matrix()
    near = Rotation.from_rotvec(rng.normal(size=(20, 3)) * 1e-9).as_matrix()
    for mats in (R, half_turns, near, np.eye(3)):
        q = se3.quat_from_matrix(mats)
        assert np.all(q[..., 0] >= 0.0)
        np.testing.assert_allclose(se3.matrix_from_quat(q), mats, atol=1e-14)
    q = random_poses(rng, 100)[:, 3:]
    np.testing.assert_allclose(
        se3.quat_from_matrix(se3.matrix_from_quat(q)), se3.quat_normalize(q), atol=1e-14
    )
    # Leading dimensions broadcast through.
    assert se3.quat_from_matrix(R.reshape(10, 20, 3, 3)).shape == (10, 20, 4)


def test_matches_scipy() -> None:
    rng = np.random.default_rng(2)
    a, b = random_poses(rng, 100)[:, 3:], random_poses(rng, 100)[:, 3:]
    v = rng.normal(size=(100, 3))
    np.testing.assert_allclose(se3.matrix_from_quat(a), to_scipy(a).as_matrix(), atol=1e-14)
    assert_same_rotation(se3.quat_multiply(a, b), from_scipy(to_scipy(a) * to_scipy(b)), 1e-14)
    np.testing.assert_allclose(se3.quat_rotate(a, v), to_scipy(a).apply(v), atol=1e-14)
    rotvec = rng.normal(size=(100, 3))
    assert_same_rotation(se3.quat_exp(rotvec), from_scipy(Rotation.from_rotvec(rotvec)))
    np.testing.assert_allclose(se3.quat_log(a), to_scipy(a).as_rotvec(), atol=1e-12)  # scipy: w >= 0 too
    np.testing.assert_allclose(
        se3.quat_angle(a, b), (to_scipy(a).inv() * to_scipy(b)).magnitude(), atol=1e-12
    )
    s = rng.uniform(0, 1, 100)
    want = np.array(
        [from_scipy(Slerp([0, 1], to_scipy(np.stack([x, y])))(t)) for x, y, t in zip(a, b, s, strict=True)]
    )
    assert_same_rotation(se3.slerp(a, b, s), want, 1e-12)


def test_matches_mujoco() -> None:
    rng = np.random.default_rng(3)
    for a, b in zip(random_poses(rng, 30)[:, 3:], random_poses(rng, 30)[:, 3:], strict=True):
        res = np.zeros(4)
        mujoco.mju_mulQuat(res, a, b)
        np.testing.assert_allclose(se3.quat_multiply(a, b), res, atol=1e-15)  # same signs, no canonical flip
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, a)
        np.testing.assert_allclose(se3.matrix_from_quat(a).ravel(), mat, atol=1e-15)
        mujoco.mju_mat2Quat(res, mat)
        assert_same_rotation(se3.quat_from_matrix(mat.reshape(3, 3)), res, 1e-14)


def test_pose_of_a_mujoco_child_body_is_the_composition_of_its_parent_and_local_pose() -> None:
    xml = """<mujoco><worldbody>
      <body pos="0.1 -0.2 0.3" quat="0.3 -0.5 0.7 0.2"><geom size="0.01"/>
        <body name="child" pos="0.05 0.02 -0.04" quat="-0.6 0.1 0.4 0.3"><geom size="0.01"/></body>
      </body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    T_w_p = np.r_[model.body_pos[1], model.body_quat[1]]
    T_p_c = np.r_[model.body_pos[2], model.body_quat[2]]
    T_w_c = se3.compose(T_w_p, T_p_c)
    assert_same_pose(T_w_c, np.r_[data.xpos[2], data.xquat[2]])
    np.testing.assert_allclose(se3.rotation_matrix(T_w_c).ravel(), data.xmat[2], atol=1e-12)
    # Placing the child pose back in the parent frame recovers the MJCF values.
    assert_same_pose(se3.between(T_w_p, np.r_[data.xpos[2], data.xquat[2]]), T_p_c)


def test_exp_log_round_trip_small_angles_and_half_turns() -> None:
    rng = np.random.default_rng(4)
    axis = rng.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(0, math.pi, (100, 1))
    np.testing.assert_allclose(se3.quat_log(se3.quat_exp(axis * angle)), axis * angle, atol=1e-12)
    q = random_poses(rng, 100)[:, 3:]
    np.testing.assert_allclose(se3.quat_exp(se3.quat_log(q)), se3.quat_normalize(q), atol=1e-14)
    # Near zero both stay accurate to relative precision: no 0/0, no acos cancellation.
    np.testing.assert_array_equal(se3.quat_exp(np.zeros(3)), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(se3.quat_log([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
    tiny = np.array([1e-10, -2e-12, 3e-11])
    np.testing.assert_allclose(se3.quat_exp(tiny)[1:], tiny / 2, rtol=1e-12)
    np.testing.assert_allclose(se3.quat_log(se3.quat_exp(tiny)), tiny, rtol=1e-12)
    np.testing.assert_allclose(
        se3.quat_angle(se3.quat_exp(tiny), [1.0, 0, 0, 0]), np.linalg.norm(tiny), rtol=1e-9
    )
    # A rotation past pi comes back as the shorter one the other way; a half-turn's log has angle pi.
    np.testing.assert_allclose(se3.quat_log(se3.quat_exp([0.0, 0.0, 1.5 * math.pi])), [0, 0, -0.5 * math.pi])
    np.testing.assert_allclose(np.linalg.norm(se3.quat_log([0.0, 0.0, 1.0, 0.0])), math.pi)
    assert np.all(np.linalg.norm(se3.quat_log(q), axis=-1) <= math.pi)


def test_slerp_end_points_midpoint_and_short_way() -> None:
    rng = np.random.default_rng(5)
    a, b = random_poses(rng, 50)[:, 3:], random_poses(rng, 50)[:, 3:]
    assert_same_rotation(se3.slerp(a, b, 0.0), a)
    assert_same_rotation(se3.slerp(a, b, 1.0), b)
    mid = se3.slerp(a, b, 0.5)
    np.testing.assert_allclose(se3.quat_angle(a, mid), se3.quat_angle(a, b) / 2, atol=1e-12)
    np.testing.assert_allclose(se3.quat_angle(mid, b), se3.quat_angle(a, b) / 2, atol=1e-12)
    np.testing.assert_allclose(se3.slerp(a, -b, 0.3), se3.slerp(a, b, 0.3), atol=1e-14)
    # s broadcasts against the quaternions' leading shape.
    s = np.linspace(0, 1, 7)[:, None]
    path = se3.slerp(a[:1], b[:1], s)
    assert path.shape == (7, 1, 4)
    np.testing.assert_allclose(se3.quat_angle(a[:1], path), s * se3.quat_angle(a[:1], b[:1]), atol=1e-12)
    np.testing.assert_allclose(se3.slerp(a[0], a[0], 0.7), se3.quat_normalize(a[0]), atol=1e-15)


def test_from_rotation_translation_and_rotation_matrix() -> None:
    R = Rotation.random(20, random_state=6).as_matrix()
    t = np.random.default_rng(6).normal(size=(20, 3))
    T = se3.from_rotation_translation(R, t)
    assert T.shape == (20, 7)
    np.testing.assert_allclose(se3.rotation_matrix(T), R, atol=1e-14)
    np.testing.assert_array_equal(T[:, :3], t)
    assert se3.from_rotation_translation(np.eye(3), t).shape == (20, 7)
    np.testing.assert_array_equal(se3.from_rotation_translation(np.eye(3), np.zeros(3)), se3.identity())


def test_identity() -> None:
    assert se3.identity((2, 3)).shape == (2, 3, 7)
    np.testing.assert_array_equal(se3.identity(), [0, 0, 0, 1, 0, 0, 0])
    with pytest.raises(InvalidTypeError):
        se3.identity(3)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: se3.compose("pose", se3.identity()), InvalidTypeError, "real numbers"),
        (lambda: se3.compose(np.ones(7, complex), se3.identity()), InvalidTypeError, "complex"),
        (lambda: se3.inverse([[0, 0, 0, 1, 0, 0, 0], [1, 2]]), InvalidTypeError, "real numbers"),
        (lambda: se3.quat_normalize([True, False, False, False]), InvalidTypeError, "bool"),
        (lambda: se3.compose(np.zeros(3), se3.identity()), InvalidArgumentError, r"\(\.\.\., 7\)"),
        (lambda: se3.quat_multiply(np.ones(3), np.ones(4)), InvalidArgumentError, r"\(\.\.\., 4\)"),
        (lambda: se3.quat_rotate(np.ones(4), np.ones(4)), InvalidArgumentError, r"\(\.\.\., 3\)"),
        (lambda: se3.quat_from_matrix(np.eye(4)), InvalidArgumentError, r"\(\.\.\., 3, 3\)"),
        (lambda: se3.compose(se3.identity((2,)), se3.identity((3,))), InvalidArgumentError, "broadcast"),
        (lambda: se3.slerp(np.ones((2, 4)), np.ones(4), np.ones(3)), InvalidArgumentError, "broadcast"),
        (
            lambda: se3.transform_points(se3.identity((2,)), np.ones((3, 3))),
            InvalidArgumentError,
            "broadcast",
        ),
        (
            lambda: se3.from_rotation_translation(np.ones((2, 3, 3)), np.ones((3, 3))),
            InvalidArgumentError,
            "broadcast",
        ),
        (lambda: se3.compose(np.zeros(7), se3.identity()), InvalidArgumentError, "non-zero norm"),
        (lambda: se3.quat_angle(np.zeros(4), np.ones(4)), InvalidArgumentError, "non-zero norm"),
    ],
)
def test_bad_input_raises_the_library_errors(call, error, match) -> None:
    with pytest.raises(error, match=match):
        call()


_junk = st.one_of(
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, max_side=7)),
    hnp.arrays(
        np.float64,
        st.sampled_from([(3,), (4,), (7,), (2, 7), (3, 3), (2, 3, 3), (1, 4)]),
        elements=st.sampled_from([0.0, -0.0, 1.0, -1.0, np.nan, np.inf, 1e300, 1e-300]),  # degenerate
    ),
    st.sampled_from(["x", None, True, 1j, [1, [2]], {"a": 1}, (), 0.5]),
)


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(a=_junk, b=_junk, c=_junk)
def test_any_input_works_or_raises_a_library_error(a: object, b: object, c: object) -> None:
    calls = [
        lambda: se3.compose(a, b), lambda: se3.inverse(a), lambda: se3.between(a, b),
        lambda: se3.transform_points(a, b), lambda: se3.rotation_matrix(a),
        lambda: se3.from_rotation_translation(a, b), lambda: se3.quat_normalize(a),
        lambda: se3.quat_multiply(a, b), lambda: se3.quat_conjugate(a), lambda: se3.quat_rotate(a, b),
        lambda: se3.quat_from_matrix(a), lambda: se3.matrix_from_quat(a), lambda: se3.quat_exp(a),
        lambda: se3.quat_log(a), lambda: se3.quat_angle(a, b), lambda: se3.slerp(a, b, c),
        lambda: se3.identity(a),  # type: ignore[arg-type]
    ]  # fmt: skip
    for call in calls:
        with np.errstate(invalid="ignore", over="ignore"):  # NaN and inf pass through
            try:
                call()
            except MjassistError as err:
                assert "\n" not in str(err)


def test_nan_passes_through_like_numpy() -> None:
    out = se3.compose(np.full(7, np.nan), se3.identity())
    assert np.all(np.isnan(out))


# The pose space -------------------------------------------------------------------------------


def test_se3_space_implements_the_interface() -> None:
    assert isinstance(SE3, PoseSpace)
    assert (SE3.name, SE3.dim, SE3.translation_dim) == ("SE(3)", 7, 3)
    assert SE3.identity((4,)).shape == (4, 7)
    assert SE3.translation(SE3.identity()).shape == (3,)


def test_se3_space_axioms() -> None:
    rng = np.random.default_rng(7)
    a, b, c = (random_poses(rng, 40) for _ in range(3))
    eye = SE3.identity((40,))
    assert_same_pose(SE3.compose(a, SE3.inverse(a)), eye)
    assert_same_pose(SE3.compose(SE3.compose(a, b), c), SE3.compose(a, SE3.compose(b, c)))
    assert_same_pose(SE3.compose(a, SE3.between(a, b)), b)
    for distance in (SE3.translation_distance, SE3.rotation_distance):
        np.testing.assert_allclose(distance(a, b), distance(b, a), atol=1e-12)
        np.testing.assert_allclose(distance(a, a), 0.0, atol=1e-7)
    g = random_poses(rng, 1)[0]
    np.testing.assert_allclose(
        SE3.rotation_distance(SE3.compose(g, a), SE3.compose(g, b)), SE3.rotation_distance(a, b), atol=1e-9
    )
    np.testing.assert_allclose(SE3.translation_distance(a, b), np.linalg.norm(a[:, :3] - b[:, :3], axis=-1))


def test_se3_space_normalize_interpolate_and_with_translation() -> None:
    rng = np.random.default_rng(8)
    a, b = random_poses(rng, 30), random_poses(rng, 30)
    scaled = a * np.r_[1, 1, 1, -3, -3, -3, -3]
    once = SE3.normalize(scaled)
    assert np.all(once[:, 3] >= 0.0)
    np.testing.assert_array_equal(SE3.normalize(once), once)
    assert_same_pose(once, a)
    assert_same_pose(SE3.interpolate(a, b, 0.0), a)
    assert_same_pose(SE3.interpolate(a, b, 1.0), b)
    mid = SE3.interpolate(a, b, 0.5)
    np.testing.assert_allclose(SE3.translation(mid), (a[:, :3] + b[:, :3]) / 2)
    np.testing.assert_allclose(SE3.rotation_distance(a, mid), SE3.rotation_distance(mid, b), atol=1e-9)
    assert SE3.interpolate(a[0], b[0], np.linspace(0, 1, 5)).shape == (5, 7)
    moved = SE3.with_translation(a, np.zeros((30, 3)))
    np.testing.assert_array_equal(SE3.translation(moved), 0.0)
    np.testing.assert_array_equal(moved[:, 3:], a[:, 3:])


def test_kernel_coordinates_split_translation_and_rotation() -> None:
    rng = np.random.default_rng(9)
    a, b = random_poses(rng, 40), random_poses(rng, 40)
    origin = random_poses(rng, 1)[0]
    ka, kb = SE3.kernel_coordinates(a, origin), SE3.kernel_coordinates(b, origin)
    assert ka.shape == (40, 12)
    d2 = np.sum((ka - kb) ** 2, axis=-1)
    want = SE3.translation_distance(a, b) ** 2 + 2.0 - 2.0 * np.cos(SE3.rotation_distance(a, b))
    np.testing.assert_allclose(d2, want, atol=1e-12)
    np.testing.assert_allclose(ka[:, :3], a[:, :3] - origin[:3])
    # The embedding does not see the quaternion's sign.
    flipped = a * np.r_[1, 1, 1, -1, -1, -1, -1]
    np.testing.assert_allclose(SE3.kernel_coordinates(flipped, origin), ka, atol=1e-15)
