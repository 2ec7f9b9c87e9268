"""3D surface features against the primitives' true normals, curvatures and principal directions;
frames, spacing, determinism and bad inputs."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.spatial import cKDTree
from test_depth import BOX, CYLINDER, SPHERE, World, build_world, signed_distance

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry.se3 import matrix_from_quat
from mjassist.perception import depth
from mjassist.perception.depth import PointCloud, depth_point_cloud
from mjassist.perception.surface3d import (
    DEFAULT_SPACING_M,
    SpatialFeatures,
    estimate_spatial_features,
    even_subsample,
)

RHO_SPHERE, RHO_CYL = 0.03, 0.025
# Each curved object is alone in its neighbourhood, so every feature's patch is its own surface.
OBJECTS = (
    (SPHERE, (RHO_SPHERE, 0, 0), (0.0, 0.0, 0.08), (0, 0, 0)),
    (BOX, (0.03, 0.02, 0.03), (0.13, 0.06, 0.03), (0, 0, 30)),
    (CYLINDER, (RHO_CYL, 0.05, 0), (-0.13, 0.06, RHO_CYL), (90, 0, 30)),  # lying, axis horizontal
    (CYLINDER, (0.02, 0.04, 0), (0.1, -0.11, 0.04), (0, 0, 0)),  # standing
)


@functools.cache
def scene() -> tuple[World, PointCloud, SpatialFeatures]:
    w = build_world(objects=OBJECTS, gripper_pos=(0.0, 0.0, 3.0))
    with depth.depth_renderer(w.model) as r:
        cloud = depth_point_cloud(w.model, w.data, geom_object=w.geom_object, renderer=r)
    return w, cloud, estimate_spatial_features(cloud)


def on(obj: int) -> tuple[World, SpatialFeatures, np.ndarray, np.ndarray]:
    """Object ``obj``'s features, its geom's position (3,) and rotation (3, 3) in world."""
    w, _, f = scene()
    g = w.object_geoms[obj]
    return w, f.subset(f.object_id == obj), w.data.geom_xpos[g], w.data.geom_xmat[g].reshape(3, 3)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("ni,ni->n", a, b), -1.0, 1.0)))


def test_flat_faces_have_the_face_normal_and_no_curvature() -> None:
    w, f, c, R = on(1)
    half = w.model.geom_size[w.object_geoms[1]]
    local = (f.points - c) @ R
    axis = np.argmax(np.abs(local) / half, 1)
    true = R[:, axis].T * np.sign(local[np.arange(len(f)), axis])[:, None]
    err = angle_deg(f.normals, true)
    assert len(f) > 150
    assert np.median(err) <= 5.0
    # Away from the edges (farther than the fitting radius) the face is fitted exactly.
    inner = np.sort(half - np.abs(local), 1)[:, 1] > 0.009
    assert inner.sum() > 50
    assert err[inner].max() < 1.0
    assert np.abs(f.curvatures[inner]).max() < 1.0  # 1/m; 1/rho of the curved objects is 33-50
    assert f.umbilic[inner].all()


def test_sphere_curvatures_are_one_over_its_radius() -> None:
    _, f, c, _ = on(0)
    true = (f.points - c) / np.linalg.norm(f.points - c, axis=1, keepdims=True)
    assert len(f) > 200
    assert (np.einsum("ni,ni->n", f.normals, true) > 0).all()  # outward
    assert np.median(angle_deg(f.normals, true)) < 1.0
    rel = f.curvatures * RHO_SPHERE - 1.0
    assert np.abs(rel).max() < 0.15
    assert np.abs(np.median(rel, 0)).max() < 0.05
    assert f.umbilic.mean() > 0.95


def _cylinder_side(obj: int, rho: float) -> tuple[SpatialFeatures, np.ndarray, np.ndarray]:
    """Features on the side of cylinder ``obj`` (1 cm clear of the caps' edges), with the true
    outward normals and the unit axis."""
    w, f, c, R = on(obj)
    half_len = w.model.geom_size[w.object_geoms[obj]][1]
    axis = R[:, 2]
    along = (f.points - c) @ axis
    radial = f.points - c - along[:, None] * axis
    dist = np.linalg.norm(radial, axis=1)
    side = (np.abs(along) < half_len - 0.01) & (np.abs(dist - rho) < 5e-4)
    return f.subset(side), (radial / dist[:, None])[side], axis


@pytest.mark.parametrize(("obj", "rho"), [(2, RHO_CYL), (3, 0.02)])
def test_cylinder_k1_is_around_its_circumference(obj: int, rho: float) -> None:
    f, normal, axis = _cylinder_side(obj, rho)
    assert len(f) > 60
    assert np.median(angle_deg(f.normals, normal)) < 1.0
    k1, k2 = f.curvatures[:, 0] * rho, f.curvatures[:, 1] * rho
    assert np.abs(k1 - 1.0).max() < 0.15
    assert np.abs(k2).max() < 0.15
    assert not f.umbilic.any()
    circumference = np.cross(axis, normal)
    # x and -x are the same principal direction: compare up to sign.
    off = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ni,ni->n", f.k1_directions, circumference)), 0, 1)))
    assert off.max() < 10.0


def test_frames_are_rotations_with_z_the_normal_and_x_the_k1_direction() -> None:
    _, _, f = scene()
    R = matrix_from_quat(f.frames[:, 3:])
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    np.testing.assert_allclose(R[:, :, 2], f.normals, atol=1e-9)
    np.testing.assert_allclose(R[:, :, 0], f.k1_directions, atol=1e-9)
    np.testing.assert_array_equal(f.frames[:, :3], f.points)
    np.testing.assert_allclose(np.linalg.norm(f.normals, axis=1), 1.0)
    assert (f.curvatures[:, 0] >= f.curvatures[:, 1]).all()
    assert f.frames[:, 3].min() >= 0.0  # canonical quaternions, w >= 0


def test_normals_point_out_of_every_object() -> None:
    """Against the true outward direction (the signed distance's gradient), edges and silhouettes
    included: orientation toward the cameras never flips a normal inward."""
    w, _, f = scene()
    for obj, geom in enumerate(w.object_geoms):
        p = f.points[f.object_id == obj]
        h = 1e-5
        grad = np.stack(
            [
                signed_distance(w.model, w.data, geom, p + h * e)
                - signed_distance(w.model, w.data, geom, p - h * e)
                for e in np.eye(3)
            ],
            -1,
        )
        assert (np.einsum("ni,ni->n", f.normals[f.object_id == obj], grad) > 0).all()


def test_features_are_evenly_spaced_and_cover_the_cloud() -> None:
    _, cloud, f = scene()
    d, _ = cKDTree(f.points).query(f.points, k=2)
    assert d[:, 1].min() >= DEFAULT_SPACING_M / 2
    kept = even_subsample(cloud.points, DEFAULT_SPACING_M)
    cover, _ = cKDTree(cloud.points[kept]).query(cloud.points)
    assert cover.max() <= (np.sqrt(3) + 0.5) * DEFAULT_SPACING_M  # voxel diagonal + conflict radius
    assert len(f) > 0.9 * len(kept)  # few dropped for lack of neighbours


def test_features_are_deterministic() -> None:
    _, cloud, f = scene()
    again = estimate_spatial_features(cloud)
    for name in ("points", "normals", "curvatures", "frames", "umbilic", "object_id"):
        np.testing.assert_array_equal(getattr(again, name), getattr(f, name))


def test_noisy_sphere_curvature_stays_close() -> None:
    """0.3 mm range noise (a good structured-light sensor at 0.7 m): median curvature within 15 %."""
    w = build_world(objects=OBJECTS[:1], gripper_pos=(0.0, 0.0, 3.0))
    with depth.depth_renderer(w.model) as r:
        cloud = depth_point_cloud(
            w.model,
            w.data,
            geom_object=w.geom_object,
            renderer=r,
            range_noise_m=3e-4,
            rng=np.random.default_rng(0),
        )
    f = estimate_spatial_features(cloud, radius_m=0.012)
    f = f.subset(f.object_id == 0)
    assert len(f) > 200
    assert np.abs(np.median(f.curvatures, 0) * RHO_SPHERE - 1.0).max() < 0.15


def test_subset_and_shape_checks() -> None:
    _, _, f = scene()
    sub = f.subset(np.arange(len(f)) < 5)
    assert len(sub) == 5 and sub.frames.shape == (5, 7)
    with pytest.raises(InvalidArgumentError, match=r"curvatures must have shape \(5, 2\)"):
        SpatialFeatures(
            sub.points, sub.normals, sub.curvatures[:, :1], sub.k1_directions, sub.frames,
            sub.umbilic, sub.camera_id, sub.object_id,
        )  # fmt: skip


def test_an_empty_cloud_gives_no_features() -> None:
    _, cloud, _ = scene()
    empty = PointCloud(
        np.zeros((0, 3)), np.zeros(0, np.int64), cloud.camera_names, cloud.camera_positions,
        np.zeros(0, np.int64), np.zeros(0, np.int64),
    )  # fmt: skip
    assert len(estimate_spatial_features(empty)) == 0


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"spacing_m": 0.0}, InvalidArgumentError, r"spacing_m must be in \[0.0005, 0.05\] m"),
        ({"radius_m": float("inf")}, InvalidArgumentError, r"radius_m must be in \[0.0005, 0.05\] m"),
        ({"min_neighbours": 3}, InvalidArgumentError, r"min_neighbours must be in \[6, 64\]"),
        ({"min_neighbours": 12.0}, InvalidTypeError, "min_neighbours must be an int"),
    ],
)
def test_bad_arguments_name_what_is_valid(kwargs, error, match) -> None:
    _, cloud, _ = scene()
    with pytest.raises(error, match=match):
        estimate_spatial_features(cloud, **kwargs)


def test_a_non_cloud_is_refused() -> None:
    with pytest.raises(InvalidTypeError, match="cloud must be a PointCloud"):
        estimate_spatial_features(np.zeros((10, 3)))  # type: ignore[arg-type]
