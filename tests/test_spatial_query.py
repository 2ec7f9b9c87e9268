"""The spatial query density: kernels at v_i o z_j, weighted by curvature match, built from
constructed contacts and features whose composition is known."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.spatial_query import SpatialQueryDensity
from mjassist.perception.surface3d import SpatialFeatures


@dataclass(frozen=True)
class Contacts:
    pad_in_feature: np.ndarray
    curvature: np.ndarray
    weights: np.ndarray


def features_of(frames: np.ndarray, curvatures: np.ndarray) -> SpatialFeatures:
    n = len(frames)
    R = se3.rotation_matrix(frames)
    return SpatialFeatures(
        points=frames[:, :3].copy(),
        normals=R[:, :, 2].copy(),
        curvatures=curvatures,
        k1_directions=R[:, :, 0].copy(),
        frames=frames,
        umbilic=np.zeros(n, bool),
        camera_id=np.zeros(n, np.int64),
        object_id=np.zeros(n, np.int64),
    )


def _frames(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return np.c_[rng.normal(0, 0.05, (n, 3)), q / np.linalg.norm(q, axis=1, keepdims=True)]


def test_kernels_are_features_composed_with_contacts():
    rng = np.random.default_rng(0)
    z = np.array([[0.0, 0.0, 0.004, 0.0, 1.0, 0.0, 0.0]])  # 4 mm out along the normal, facing it
    pad = Contacts(z, np.array([[0.0, 0.0]]), np.array([1.0]))
    frames = _frames(rng, 10)
    features = features_of(frames, np.zeros((10, 2)))
    density = SpatialQueryDensity.build(pad, features, np.random.default_rng(1), n_kernels=200)
    want = se3.compose(frames, z)
    centres = density.kde.centres
    # every kernel is one of the ten compositions, exactly
    d = np.abs(centres[:, None, :3] - want[None, :, :3]).max(-1)
    nearest = d.argmin(1)
    np.testing.assert_allclose(centres[:, :3], want[nearest, :3], atol=1e-12)
    assert np.all(se3.quat_angle(centres[:, 3:], want[nearest, 3:]) < 1e-7)
    assert density.mean_match == pytest.approx(1.0)


def test_curvature_mismatch_weighs_features_down():
    rng = np.random.default_rng(2)
    z = np.array([[0.0, 0.0, 0.004, 1.0, 0.0, 0.0, 0.0]])
    pad = Contacts(z, np.array([[0.0, 0.0]]), np.array([1.0]))  # learnt on flat faces
    frames = _frames(rng, 2)
    features = features_of(frames, np.array([[0.0, 0.0], [200.0, 150.0]]))  # a face and a corner
    density = SpatialQueryDensity.build(pad, features, np.random.default_rng(3), n_kernels=400, sigma_r=20.0)
    at_face = se3.compose(frames[:1], z)
    at_corner = se3.compose(frames[1:], z)
    assert density.log_density(at_face)[0] > density.log_density(at_corner)[0] + 20.0
    samples = density.sample(np.random.default_rng(4), 500)
    near_face = np.linalg.norm(samples[:, :3] - at_face[0, :3], axis=1) < 0.02
    assert near_face.mean() > 0.99


def test_the_defensive_mixture_also_reaches_surfaces_unlike_the_contacts():
    """With uniform_fraction f, kernel k is drawn with probability (1 - f) w_k + f / n: the
    corner, whose kernels weigh ~0, gets f times its share of the kernels; scores are unchanged."""
    rng = np.random.default_rng(2)
    z = np.array([[0.0, 0.0, 0.004, 1.0, 0.0, 0.0, 0.0]])
    pad = Contacts(z, np.array([[0.0, 0.0]]), np.array([1.0]))
    frames = _frames(rng, 2)
    frames[1, :3] = frames[0, :3] + [0.2, 0.0, 0.0]  # far apart: a draw's kernel is plain
    features = features_of(frames, np.array([[0.0, 0.0], [200.0, 150.0]]))
    density = SpatialQueryDensity.build(pad, features, np.random.default_rng(3), n_kernels=400, sigma_r=20.0)
    at_corner = se3.compose(frames[1:], z)[0, :3]
    corner_share = float(np.mean(np.linalg.norm(density.kde.centres[:, :3] - at_corner, axis=1) < 1e-9))
    assert 0.4 < corner_share < 0.6  # features are picked uniformly
    n = 20_000
    for f in (0.0, 0.5, 1.0):
        s = density.sample(np.random.default_rng(4), n, uniform_fraction=f)
        near_corner = np.mean(np.linalg.norm(s[:, :3] - at_corner, axis=1) < 0.05)
        want = f * corner_share
        assert abs(near_corner - want) < 4 * np.sqrt(max(want * (1 - want), 1e-4) / n) + 1e-3
    probe = se3.compose(frames, z)
    before = density.log_density(probe)
    density.sample(np.random.default_rng(5), 10, uniform_fraction=1.0)
    np.testing.assert_array_equal(density.log_density(probe), before)
    for bad in (-0.1, 1.5, float("nan"), True, "half"):
        with pytest.raises(InvalidArgumentError, match=r"uniform_fraction must be a number in \[0, 1\]"):
            density.sample(np.random.default_rng(0), 5, uniform_fraction=bad)  # type: ignore[arg-type]


def test_bad_inputs():
    pad = Contacts(np.zeros((1, 7)), np.zeros((1, 2)), np.ones(1))
    features = features_of(_frames(np.random.default_rng(5), 3), np.zeros((3, 2)))
    with pytest.raises(InvalidArgumentError, match="pad contacts"):
        SpatialQueryDensity.build(
            Contacts(np.zeros((1, 3)), np.zeros((1, 2)), np.ones(1)), features, np.random.default_rng(0)
        )
    with pytest.raises(InvalidTypeError, match="SpatialFeatures"):
        SpatialQueryDensity.build(pad, "features", np.random.default_rng(0))  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="n_kernels"):
        SpatialQueryDensity.build(pad, features, np.random.default_rng(0), n_kernels=0)


def test_contacts_are_drawn_by_weight_times_curvature_match():
    """Contacts sharing a curvature are grouped for speed; the draw must still pick contact j
    with probability w_j N(k | k_j) / sum: check the frequencies on one feature."""
    z = np.tile([0.0, 0.0, 0.004, 1.0, 0.0, 0.0, 0.0], (5, 1))
    z[:, 0] = np.arange(5) * 0.01  # tell the contacts apart by their x offset
    k = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [20.0, 0.0], [20.0, 0.0]])
    w = np.array([0.1, 0.2, 0.3, 0.15, 0.25])
    pad = Contacts(z, k, w)
    frame = np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
    features = features_of(frame, np.array([[0.0, 0.0]]))
    density = SpatialQueryDensity.build(
        pad, features, np.random.default_rng(9), n_kernels=100_000, sigma_r=20.0
    )
    j = np.rint(density.kde.centres[:, 0] / 0.01).astype(int)
    want = w * np.exp(-0.5 * (k[:, 0] / 20.0) ** 2)
    np.testing.assert_allclose(np.bincount(j, minlength=5) / len(j), want / want.sum(), atol=0.005)
