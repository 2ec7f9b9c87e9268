"""Range scanning and surface features against the true geometry of the objects."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import generated

import mjassist as mja
from mjassist.perception.features import DEFAULT_RADIUS_M


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, k) distances from points p (n, 2) to segments a-b (k, 2)."""
    ab = b - a
    t = np.clip(np.einsum("nki,ki->nk", p[:, None] - a, ab) / np.einsum("ki,ki->k", ab, ab), 0, 1)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p[:, None] - closest, axis=-1)


def surface_distance(obj: mja.ObjectInfo, p: np.ndarray) -> np.ndarray:
    """Distance of points to the object's true boundary (analytic for discs)."""
    if obj.shape is mja.ShapeKind.DISC:
        return np.abs(np.linalg.norm(p - obj.pose[:2], axis=1) - obj.size[0])
    poly = obj.outline_world()
    return segment_distance(p, poly, np.roll(poly, -1, 0)).min(1)


@pytest.mark.parametrize("seed", range(10))
def test_scan_points_lie_on_object_surfaces(seed: int) -> None:
    scene = generated(seed)
    scan = mja.range_scan(scene)
    assert len(scan) > 300
    assert np.all(scan.object_id >= 0)  # the floor and the gripper are never seen
    for obj in scene.objects:
        mine = scan.object_id == obj.id
        if mine.any():
            assert surface_distance(obj, scan.points[mine]).max() < 5e-4


def test_scanner_ignores_the_gripper_in_front_of_an_object() -> None:
    scene = generated(0)
    data = scene.new_data()
    target = max(scene.objects, key=lambda o: o.outline_world()[:, 1].max())
    top = target.outline_world()[:, 1].max()
    scene.gripper.set_pose(data, np.array([target.pose[0], top + 0.02, 0.0]), 0.03)
    import mujoco

    mujoco.mj_forward(scene.model, data)
    with_gripper = mja.range_scan(scene, data)
    without = mja.range_scan(scene)
    assert not np.isin(with_gripper.geom_id, scene.gripper.geom_ids).any()
    np.testing.assert_array_equal(with_gripper.points, without.points)


def _flat_face_features(scene: mja.Scene, feats: mja.SurfaceFeatures, margin: float):
    """Per feature on a box or polygon face (away from corners): its true outward normal."""
    idx, normals = [], []
    for obj in scene.objects:
        if obj.shape not in (mja.ShapeKind.BOX, mja.ShapeKind.POLYGON):
            continue
        poly = obj.outline_world()
        a, b = poly, np.roll(poly, -1, 0)
        for i in np.flatnonzero(feats.object_id == obj.id):
            p = feats.points[i]
            d = segment_distance(p[None], a, b)[0]
            k = int(np.argmin(d))
            if min(np.linalg.norm(p - a[k]), np.linalg.norm(p - b[k])) < margin:
                continue
            e = b[k] - a[k]
            idx.append(i)
            normals.append(np.array([e[1], -e[0]]) / np.linalg.norm(e))  # outward for CCW
    return np.array(idx), np.array(normals)


def _isolated(feats: mja.SurfaceFeatures, scan: mja.RangeScan, radius: float) -> np.ndarray:
    """Features whose whole neighbourhood lies on their own object (no neighbour nearby)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(scan.points)
    ok = np.zeros(len(feats), bool)
    for i, nbrs in enumerate(tree.query_ball_point(feats.points, 2 * radius)):
        ok[i] = np.all(scan.object_id[nbrs] == feats.object_id[i])
    return ok


@pytest.mark.parametrize("seed", range(5))
def test_flat_faces_have_true_normals_and_zero_curvature(seed: int) -> None:
    scene = generated(seed)
    scan = mja.range_scan(scene)
    feats = mja.estimate_features(scan)
    idx, true_n = _flat_face_features(scene, feats, margin=DEFAULT_RADIUS_M + 1e-3)
    keep = _isolated(feats, scan, DEFAULT_RADIUS_M)[idx]
    idx, true_n = idx[keep], true_n[keep]
    assert len(idx) > 100
    cos = np.einsum("ni,ni->n", feats.normals[idx], true_n)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 5.0
    assert np.abs(feats.curvature[idx]).max() < 2.0  # 1/m: a radius beyond half a metre


def test_disc_curvature_is_one_over_radius_and_corners_are_sharp(user_scene_file) -> None:
    scene = mja.Scene.from_mjcf(user_scene_file)
    scan = mja.range_scan(scene)
    feats = mja.estimate_features(scan)
    wheel = scene.objects[1]
    on_wheel = (feats.object_id == wheel.id) & _isolated(feats, scan, DEFAULT_RADIUS_M)
    assert on_wheel.sum() > 30
    rel = feats.curvature[on_wheel] * wheel.size[0]
    assert np.all(np.abs(rel - 1.0) < 0.2), rel
    # Outward normals of a disc point away from its centre.
    radial = feats.points[on_wheel] - wheel.pose[:2]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.einsum("ni,ni->n", radial, feats.normals[on_wheel]).min() > np.cos(np.radians(5))
    block = scene.objects[0]
    corners = block.outline_world()
    corners = corners[corners[:, 1] > 0.01]  # the top ones: at the floor only one face is seen
    near_corner = np.linalg.norm(feats.points[:, None] - corners[None], axis=-1).min(1) < 1.5e-3
    near_corner &= feats.object_id == block.id
    idx, _ = _flat_face_features(scene, feats, margin=DEFAULT_RADIUS_M + 1e-3)
    flat = np.abs(feats.curvature[idx[feats.object_id[idx] == block.id]])
    assert near_corner.sum() >= 2
    assert feats.curvature[near_corner].min() > 100.0  # convex corner: far above any flat face
    assert feats.curvature[near_corner].min() > 50 * max(flat.max(), 1.0)


def test_features_are_reproducible_and_noise_needs_a_generator() -> None:
    scene = generated(3)
    a, b = mja.scan(scene), mja.scan(scene)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.curvature, b.curvature)
    with pytest.raises(mja.InvalidArgumentError, match="rng"):
        mja.scan(scene, range_noise_m=1e-3)
    n1 = mja.scan(scene, range_noise_m=5e-4, rng=np.random.default_rng(1))
    n2 = mja.scan(scene, range_noise_m=5e-4, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(n1.points, n2.points)
    assert not np.array_equal(n1.points[: len(a)], a.points[: len(n1)])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"angular_step_rad": 0.0}, "angular_step_rad"),
        ({"angular_step_rad": float("nan")}, "angular_step_rad"),
        ({"radius_m": -1.0}, "radius_m"),
        ({"range_noise_m": -0.1, "rng": np.random.default_rng(0)}, "range_noise_m"),
    ],
)
def test_bad_scan_arguments(kwargs, match) -> None:
    with pytest.raises(mja.InvalidArgumentError, match=match):
        mja.scan(generated(0), **kwargs)


def test_feature_poses_point_along_normals() -> None:
    feats = mja.scan(generated(1))
    poses = feats.poses
    assert poses.shape == (len(feats), 3)
    np.testing.assert_allclose(
        mja.se2.transform_points(poses, np.array([1.0, 0.0])) - feats.points,
        feats.normals,
        atol=1e-12,
    )
    assert np.all(np.abs(feats.theta) <= np.pi)
