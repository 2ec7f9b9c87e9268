"""The pose-space interface's axioms, written once and run on every implementation (as mink
tests SO3/SE3): identity, inverse, associativity, ``between``, interpolation end-points,
distance symmetry and canonical forms. The planar embedding is checked against MuJoCo."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjassist.geometry import plane, se2
from mjassist.geometry.space import SE2, SE3, PoseSpace

SPACES = [SE2, SE3]


def random_poses(space: PoseSpace, rng: np.random.Generator, n: int) -> np.ndarray:
    if space.dim == 3:
        return np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    q = rng.normal(size=(n, 4))
    return np.column_stack([rng.uniform(-0.5, 0.5, (n, 3)), q / np.linalg.norm(q, axis=1, keepdims=True)])


def assert_same_pose(space: PoseSpace, a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(space.translation(a), space.translation(b), atol=1e-12)
    np.testing.assert_allclose(space.rotation_distance(a, b), 0.0, atol=1e-12)


@pytest.fixture(params=SPACES, ids=lambda s: s.name)
def space(request: pytest.FixtureRequest) -> PoseSpace:
    return request.param


def test_implements_the_interface(space: PoseSpace) -> None:
    assert isinstance(space, PoseSpace)
    assert space.identity((4,)).shape == (4, space.dim)
    assert space.translation(space.identity()).shape == (space.translation_dim,)


def test_identity_and_inverse(space: PoseSpace) -> None:
    T = random_poses(space, np.random.default_rng(0), 50)
    eye = space.identity((50,))
    assert_same_pose(space, space.compose(eye, T), T)
    assert_same_pose(space, space.compose(T, eye), T)
    assert_same_pose(space, space.compose(T, space.inverse(T)), eye)
    assert_same_pose(space, space.compose(space.inverse(T), T), eye)
    assert_same_pose(space, space.inverse(space.inverse(T)), T)


def test_composition_is_associative_and_between_undoes_it(space: PoseSpace) -> None:
    rng = np.random.default_rng(1)
    a, b, c = (random_poses(space, rng, 40) for _ in range(3))
    assert_same_pose(space, space.compose(space.compose(a, b), c), space.compose(a, space.compose(b, c)))
    assert_same_pose(space, space.compose(a, space.between(a, b)), b)


def test_distances_are_symmetric_non_negative_and_zero_on_the_diagonal(space: PoseSpace) -> None:
    rng = np.random.default_rng(2)
    a, b = random_poses(space, rng, 60), random_poses(space, rng, 60)
    for distance in (space.translation_distance, space.rotation_distance):
        np.testing.assert_allclose(distance(a, b), distance(b, a), atol=1e-12)
        assert np.all(distance(a, b) >= 0.0)
        np.testing.assert_allclose(distance(a, a), 0.0, atol=1e-12)
    assert np.all(space.rotation_distance(a, b) <= math.pi + 1e-12)
    # Left-invariant: moving both poses by the same frame keeps their rotation apart.
    g = random_poses(space, rng, 1)[0]
    np.testing.assert_allclose(
        space.rotation_distance(space.compose(g, a), space.compose(g, b)),
        space.rotation_distance(a, b),
        atol=1e-9,
    )


def test_interpolation_end_points_and_midpoint(space: PoseSpace) -> None:
    rng = np.random.default_rng(3)
    a, b = random_poses(space, rng, 30), random_poses(space, rng, 30)
    assert_same_pose(space, space.interpolate(a, b, 0.0), a)
    assert_same_pose(space, space.interpolate(a, b, 1.0), b)
    mid = space.interpolate(a, b, 0.5)
    np.testing.assert_allclose(space.rotation_distance(a, mid), space.rotation_distance(mid, b), atol=1e-9)
    np.testing.assert_allclose(
        space.rotation_distance(a, mid) + space.rotation_distance(mid, b),
        space.rotation_distance(a, b),
        atol=1e-9,
    )


def test_normalize_is_canonical_and_idempotent(space: PoseSpace) -> None:
    T = random_poses(space, np.random.default_rng(4), 30)
    turned = space.compose(T, space.identity((30,)))
    if space.dim == 3:
        turned = T + np.array([0.0, 0.0, 4.0 * math.pi])
    once = space.normalize(turned)
    np.testing.assert_array_equal(space.normalize(once), once)
    assert_same_pose(space, once, T)


def test_with_translation_replaces_only_the_translation(space: PoseSpace) -> None:
    T = random_poses(space, np.random.default_rng(5), 10)
    moved = space.with_translation(T, np.zeros((10, space.translation_dim)))
    np.testing.assert_array_equal(space.translation(moved), 0.0)
    np.testing.assert_allclose(space.rotation_distance(moved, T), 0.0, atol=1e-12)


def test_kernel_coordinates_split_translation_and_rotation(space: PoseSpace) -> None:
    rng = np.random.default_rng(6)
    a, b = random_poses(space, rng, 40), random_poses(space, rng, 40)
    origin = random_poses(space, rng, 1)[0]
    ka, kb = space.kernel_coordinates(a, origin), space.kernel_coordinates(b, origin)
    d2 = np.sum((ka - kb) ** 2, axis=-1)
    if space.dim == 3:
        want = space.translation_distance(a, b) ** 2 + 2.0 - 2.0 * np.cos(space.rotation_distance(a, b))
        np.testing.assert_allclose(d2, want, atol=1e-12)
    moved = space.translation(a) - space.translation(origin)
    np.testing.assert_allclose(ka[..., : space.translation_dim], moved)


def test_se2_angle_difference_is_the_short_way() -> None:
    assert SE2.angle_difference(math.pi - 0.1, -math.pi + 0.1) == pytest.approx(-0.2)
    assert se2.wrap_angle_scalar(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    np.testing.assert_allclose(SE2.angle_difference([0.3, -3.0], [0.1, 3.0]), [0.2, 2 * math.pi - 6.0])


def test_the_plane_embedding_matches_mujoco() -> None:
    """A body turned by theta about -y (the convention) reads back as (x, z, theta)."""
    theta = 0.7
    xml = f"""<mujoco><compiler angle="radian"/><worldbody>
      <body name="b" pos="0.1 0 0.2" axisangle="0 -1 0 {theta}"><geom size="0.01"/></body>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(plane.planar_pose(data.xpos[1], data.xmat[1]), [0.1, 0.2, theta], atol=1e-12)
    np.testing.assert_allclose(plane.to_world([[0.1, 0.2]]), [[0.1, 0.0, 0.2]])
    np.testing.assert_allclose(plane.from_world(data.xpos[1]), [0.1, 0.2])
    # The frame's first axis is (cos theta, sin theta) in (x, z), as se2.rotation says.
    R = data.xmat[1].reshape(3, 3)
    np.testing.assert_allclose(plane.from_world(R[:, 0]), se2.rotation(theta)[:, 0], atol=1e-12)
