"""Spatial candidate geometry (facing surface, friction cone, approach prior, suppression, collision
check) and the 3D antipodal baseline, against known truth."""

from __future__ import annotations

import textwrap

import mujoco
import numpy as np
import pytest
from scipy.spatial import cKDTree

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.grasps import Method
from mjassist.grasping.spatial_antipodal import SpatialGraspSet, spatial_antipodal_grasps
from mjassist.grasping.spatial_filters import (
    DEFAULT_FRICTION,
    SpatialCollisionChecker,
    approach_axes,
    approach_tilt,
    cone_angles,
    facing_surface,
    facing_surfaces,
    grasp_poses,
    in_friction_cones,
    max_roll_rad,
    suppress_spatial_duplicates,
    symmetric_rotation_distance,
    tilt_ok,
)
from mjassist.grasping.spatial_grasps import approach_axis, closing_axis
from mjassist.perception.sense import spatial_point_cloud
from mjassist.perception.surface3d import estimate_spatial_features
from mjassist.scene.spatial_scene import SpatialScene

BOX_HALF = (0.02, 0.03, 0.025)  # m: 40 x 60 mm across its side faces, 50 mm tall
BOX_YAW = np.deg2rad(25.0)
BOX_XY = (0.03, -0.02)


def _unit(v: object) -> np.ndarray:
    a = np.asarray(v, float)
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def box_scene(tmp_dir: str) -> SpatialScene:
    hx, hy, hz = BOX_HALF
    q = [np.cos(BOX_YAW / 2), 0.0, 0.0, np.sin(BOX_YAW / 2)]
    xml = textwrap.dedent(f"""
        <mujoco><worldbody>
          <body name="block" pos="{BOX_XY[0]} {BOX_XY[1]} {hz + 0.001}" quat="{" ".join(map(str, q))}">
            <freejoint/><geom type="box" size="{hx} {hy} {hz}" mass="0.06" rgba="0.9 0.5 0.2 1"/>
          </body>
        </worldbody></mujoco>""")
    path = f"{tmp_dir}/block.xml"
    with open(path, "w") as f:
        f.write(xml)
    return SpatialScene.from_mjcf(path)


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    scene = box_scene(str(tmp_path_factory.mktemp("box")))
    cloud = spatial_point_cloud(scene)
    return scene, cloud, estimate_spatial_features(cloud)


@pytest.fixture(scope="module")
def clutter():
    scene = SpatialScene.generate(3, 8)  # a development seed
    cloud = spatial_point_cloud(scene)
    return scene, cloud, estimate_spatial_features(cloud)


def _full_model_penetration(scene: SpatialScene, pose: np.ndarray, aperture: float) -> float:
    """Deepest gripper penetration with the scene's own model and set_pose (the reference)."""
    data = scene.new_data()
    scene.gripper.set_pose(data, pose, aperture)
    mujoco.mj_forward(scene.model, data)
    mine = np.isin(np.arange(scene.model.ngeom), scene.gripper.geom_ids)
    n = data.ncon
    g1, g2 = data.contact.geom1[:n], data.contact.geom2[:n]
    sel = mine[g1] != mine[g2]
    return float(max(0.0, -data.contact.dist[:n][sel].min())) if sel.any() else 0.0


# --- facing surface --------------------------------------------------------------------------


def test_facing_surface_on_a_plane_finds_the_analytic_hit() -> None:
    g = np.arange(-0.05, 0.0501, 0.001)
    plane = np.stack(np.meshgrid(g, g, [0.0]), -1).reshape(-1, 3)
    origin = np.array([0.01, 0.02, 0.05])
    direction = _unit([0.2, 0.1, -1.0])
    s_true = 0.05 / -direction[2]
    hit = facing_surface(plane, origin, direction, radius_m=0.002, max_distance_m=0.2)
    assert hit is not None
    point, s = hit
    assert abs(s - s_true) < 0.0005
    assert np.linalg.norm(point - (origin + s_true * direction)) < 0.0025
    # Behind the origin, beyond the range, or off the plane: nothing.
    assert facing_surface(plane, origin, -direction, radius_m=0.002, max_distance_m=0.2) is None
    assert facing_surface(plane, origin, direction, radius_m=0.002, max_distance_m=0.04) is None
    assert (
        facing_surface(
            plane, origin + np.array([0.2, 0.0, 0.0]), direction, radius_m=0.002, max_distance_m=0.2
        )
        is None
    )


def _sphere_points(centre: np.ndarray, radius: float, n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + np.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z**2)
    return centre + radius * np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def test_facing_surfaces_on_a_sphere_find_the_analytic_hits() -> None:
    c, rho = np.array([0.1, -0.05, 0.2]), 0.03
    pts = _sphere_points(c, rho, 40000)  # ~0.5 mm apart
    rng = np.random.default_rng(0)
    origins = c + _unit(rng.normal(size=(50, 3))) * 0.08
    # Aim at points within 2 cm of the centre: every ray crosses the sphere.
    directions = _unit(c + rng.uniform(-0.012, 0.012, (50, 3)) - origins)
    rel = origins - c
    b = np.einsum("ij,ij->i", rel, directions)
    s_true = -b - np.sqrt(b**2 - (np.einsum("ij,ij->i", rel, rel) - rho**2))
    points, found = facing_surfaces(pts, origins, directions, radius_m=0.0015, max_distance_m=0.15)
    assert found.all()
    s = np.einsum("ij,ij->i", points - origins, directions)
    np.testing.assert_allclose(s, s_true, atol=0.001)
    # From inside, the first sensed point is the far wall, one radius away.
    tree = cKDTree(pts)
    inside = facing_surface(tree, c, _unit([1.0, 2.0, -0.5]), radius_m=0.0015, max_distance_m=0.1)
    assert inside is not None and abs(inside[1] - rho) < 0.0005
    # The batch equals one ray at a time.
    for k in range(5):
        one = facing_surface(tree, origins[k], directions[k], radius_m=0.0015, max_distance_m=0.15)
        assert one is not None
        np.testing.assert_array_equal(one[0], points[k])


def test_facing_surface_refuses_bad_rays() -> None:
    pts = np.zeros((3, 3))
    with pytest.raises(InvalidArgumentError, match="non-zero"):
        facing_surface(pts, np.zeros(3), np.zeros(3), max_distance_m=0.1)
    with pytest.raises(InvalidArgumentError, match="max_distance_m"):
        facing_surface(pts, np.zeros(3), np.ones(3), max_distance_m=0.0)


# --- friction cone, approach prior, poses ------------------------------------------------------


def test_friction_cone_accepts_and_rejects_constructed_pairs() -> None:
    x = np.array([1.0, 0.0, 0.0])
    cone = np.arctan(DEFAULT_FRICTION)

    def tilted(n: np.ndarray, deg: float) -> np.ndarray:
        a = np.deg2rad(deg)
        return n * np.cos(a) + np.array([0.0, 0.0, 1.0]) * np.sin(a)

    left, right = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(cone_angles(x, left, right), [0.0, 0.0], atol=1e-12)
    ok = in_friction_cones(
        np.tile(x, (5, 1)),
        np.stack([left, tilted(left, 20), tilted(left, 30), left, right]),
        np.stack([right, right, right, tilted(right, 26), right]),
    )
    np.testing.assert_array_equal(ok, [True, True, False, True, False])
    np.testing.assert_allclose(cone_angles(x, tilted(left, 20), right)[0], np.deg2rad(20))
    assert np.rad2deg(cone) == pytest.approx(26.565, abs=1e-3)
    with pytest.raises(InvalidArgumentError, match="friction"):
        in_friction_cones(x, left, right, friction=0.0)


def test_approach_prior_and_axes() -> None:
    down = np.array([0.0, 0.0, -1.0])
    tilt = np.deg2rad([0, 59, 61, 120])
    axes = np.stack([np.sin(tilt), np.zeros(4), -np.cos(tilt)], -1)
    np.testing.assert_array_equal(tilt_ok(axes), [True, True, False, False])
    np.testing.assert_allclose(approach_tilt(down), 0.0)
    rng = np.random.default_rng(1)
    x = _unit(rng.normal(size=(200, 3)) * [1, 1, 0.5])
    a0 = approach_axes(x, np.zeros(200))
    np.testing.assert_allclose(np.einsum("ij,ij->i", a0, x), 0.0, atol=1e-12)
    # Roll 0 is the most downward perpendicular: tilt = asin |x_z|.
    np.testing.assert_allclose(approach_tilt(a0), np.arcsin(np.abs(x[:, 2])), atol=1e-9)
    roll = max_roll_rad(x, np.deg2rad(60))
    feasible = np.abs(x[:, 2]) <= np.sin(np.deg2rad(60))
    np.testing.assert_array_equal(np.isfinite(roll), feasible)
    edge = approach_axes(x[feasible], roll[feasible])
    np.testing.assert_allclose(approach_tilt(edge), np.deg2rad(60), atol=1e-9)
    poses = grasp_poses(x, a0, np.zeros((200, 3)))
    np.testing.assert_allclose(closing_axis(poses), x, atol=1e-12)
    np.testing.assert_allclose(approach_axis(poses), a0, atol=1e-12)


# --- suppression -----------------------------------------------------------------------------


def test_suppression_merges_pi_symmetric_duplicates_and_keeps_the_best() -> None:
    x = _unit([1.0, 0.2, 0.3])
    base = grasp_poses(x, approach_axes(x, 0.4), np.array([0.1, 0.0, 0.05]))
    flipped = se3.compose(base, [0.002, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])  # pi about the approach
    reversed_approach = se3.compose(base, [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0])  # pi about x
    rolled = se3.compose(base, np.r_[0.0, 0.0, 0.0, se3.quat_exp([np.deg2rad(20), 0.0, 0.0])])
    far = base + np.r_[0.02, 0.0, 0.0, np.zeros(4)]
    assert symmetric_rotation_distance(base, flipped) == pytest.approx(0.0, abs=1e-7)
    assert se3.quat_angle(base[3:], flipped[3:]) == pytest.approx(np.pi)
    assert symmetric_rotation_distance(base, rolled) == pytest.approx(np.deg2rad(20), abs=1e-9)
    poses = np.stack([base, flipped, reversed_approach, rolled, far])
    keep = suppress_spatial_duplicates(poses, np.array([0.5, 0.9, 0.1, 0.2, 0.3]))
    # The flipped pose scores best and absorbs the base; the others are different grasps.
    np.testing.assert_array_equal(keep, [1, 4, 3, 2])
    assert list(suppress_spatial_duplicates(poses, np.ones(5), max_keep=2)) == [0, 2]


# --- collision checker -------------------------------------------------------------------------


def test_collision_checker_flags_a_hand_in_a_box_and_passes_one_above_the_table(box) -> None:
    scene = box[0]
    checker = SpatialCollisionChecker(scene)
    top = 2 * BOX_HALF[2]
    q = [1.0, 0.0, 0.0, 0.0]
    inside = np.r_[BOX_XY, BOX_HALF[2], q]
    above_table = np.r_[0.2, 0.1, 0.03, q]
    into_table = np.r_[0.2, 0.1, 0.005, q]  # pad bottoms 5 mm into the table
    over_box = np.r_[BOX_XY, top + 0.05, q]
    poses = np.stack([inside, above_table, into_table, over_box])
    np.testing.assert_array_equal(checker.collides(poses, 0.02), [True, False, True, False])
    depth = checker.penetrations_m(poses, 0.02)
    for pose, d in zip(poses, depth, strict=True):
        assert d == pytest.approx(_full_model_penetration(scene, pose, 0.02), abs=1e-9)
    assert depth[2] == pytest.approx(0.005, abs=2e-4)
    # The scene's own model is untouched by the checker's private copy.
    assert scene.model.geom_contype[scene.gripper.pad_geom_ids].tolist() == [1, 1]


def test_sweep_catches_an_obstacle_on_the_approach_path(box) -> None:
    scene = box[0]
    checker = SpatialCollisionChecker(scene)
    c = np.array([np.cos(BOX_YAW), np.sin(BOX_YAW), 0.0])  # the box's x axis (its 40 mm side)
    side = np.array([-np.sin(BOX_YAW), np.cos(BOX_YAW), 0.0])
    # A hand 8 cm off the box's +x face, fingers pointing away from it, closing along the box's
    # y: its palm (4.5-7.5 cm behind the TCP) clears the face by 5 mm where it ends, but 5 cm
    # back, at the pre-grasp, the palm is inside the box.
    tcp = np.r_[BOX_XY, 0.0] + 0.10 * c + [0.0, 0.0, 0.03]
    pose = grasp_poses(side, c, tcp)
    assert not checker.collides(pose, 0.09)[0]
    assert checker.sweep_collides(pose, 0.09)[0]
    first = checker.first_collision(pose, 0.09)
    assert first is not None and first[0] < 0.03
    clear = grasp_poses(side, -c, tcp + 0.02 * c)  # fingers toward the box, backing away from it
    assert not checker.sweep_collides(clear, 0.09)[0]
    assert checker.first_collision(clear, 0.09) is None


# --- the antipodal baseline --------------------------------------------------------------------


def test_antipodal_pinches_a_box_across_opposite_faces(box) -> None:
    scene, cloud, features = box
    grasps = spatial_antipodal_grasps(scene, features, cloud, seed=0)
    assert isinstance(grasps, SpatialGraspSet) and grasps.method is Method.ANTIPODAL
    assert len(grasps) >= 10, grasps.counts
    R_box = se3.matrix_from_quat(scene.object_poses(scene.new_data())[0, 3:])
    centre = scene.object_poses(scene.new_data())[0, :3]
    checker = SpatialCollisionChecker(scene)
    scores = [g.score for g in grasps]
    assert scores == sorted(scores, reverse=True)
    for g in grasps:
        x_box = R_box.T @ g.closing_axis
        axis = int(np.argmax(np.abs(x_box)))
        assert axis in (0, 1), "never across the unseen bottom"
        assert abs(x_box[axis]) > np.cos(np.deg2rad(5.0))
        width = 2 * BOX_HALF[axis]
        assert g.aperture_m == pytest.approx(width, abs=0.002)
        local = (g.contacts - centre) @ R_box  # contacts in the box frame
        np.testing.assert_allclose(np.abs(local[:, axis]), BOX_HALF[axis], atol=0.002)
        assert np.all(np.abs(local) <= np.array(BOX_HALF) + 0.002)
        assert approach_tilt(g.approach_axis) <= np.deg2rad(60.0) + 1e-9
        assert g.object_id == 0
        assert checker.first_collision(g.pose, g.open_aperture_m) is None
        assert _full_model_penetration(scene, g.pose, g.open_aperture_m) <= 0.001
    counts = grasps.counts
    assert counts["kept"] == len(grasps) and counts["sampled"] == 2000
    # The features' own points as the cloud (no PointCloud) pinch the same faces.
    coarse = spatial_antipodal_grasps(scene, features, None, seed=0, max_candidates=10)
    assert len(coarse) >= 5
    for g in coarse:
        axis = int(np.argmax(np.abs(R_box.T @ g.closing_axis)))
        assert g.aperture_m == pytest.approx(2 * BOX_HALF[axis], abs=0.002)


def test_antipodal_is_reproducible_by_seed(box) -> None:
    scene, cloud, features = box
    a = spatial_antipodal_grasps(scene, features, cloud, seed=7, n_samples=500)
    b = spatial_antipodal_grasps(scene, features, cloud, seed=np.random.default_rng(7), n_samples=500)
    c = spatial_antipodal_grasps(scene, features, cloud, seed=8, n_samples=500)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert a.counts == b.counts
    assert a.poses.shape != c.poses.shape or not np.array_equal(a.poses, c.poses)


def test_antipodal_in_clutter_gives_diverse_collision_free_candidates(clutter) -> None:
    scene, cloud, features = clutter
    grasps = spatial_antipodal_grasps(scene, features, cloud, seed=0)
    assert len(grasps) >= 20, grasps.counts
    lo, hi = scene.hand.aperture_range_m
    poses = grasps.poses
    for i, g in enumerate(grasps):
        assert lo <= g.aperture_m <= hi
        assert approach_tilt(g.approach_axis) <= np.deg2rad(60.0) + 1e-9
        assert _full_model_penetration(scene, g.pose, g.open_aperture_m) <= 0.001
        others = np.delete(poses, i, 0)
        near = np.linalg.norm(others[:, :3] - g.pose[:3], axis=1) < 0.01
        assert np.all(symmetric_rotation_distance(others[near], g.pose) >= np.deg2rad(15.0))
    assert len({g.object_id for g in grasps} - {-1}) >= 2
    off = spatial_antipodal_grasps(scene, features, cloud, seed=0, collision=False)
    assert off.counts["collision"] == 0 and off.counts["checked"] == 0


def test_antipodal_refuses_bad_arguments(box) -> None:
    scene, cloud, features = box
    with pytest.raises(InvalidArgumentError, match="n_approaches"):
        spatial_antipodal_grasps(scene, features, cloud, n_approaches=0)
    with pytest.raises(InvalidArgumentError, match="friction"):
        spatial_antipodal_grasps(scene, features, cloud, friction=-1.0)
    with pytest.raises(InvalidTypeError, match="SpatialFeatures"):
        spatial_antipodal_grasps(scene, cloud, cloud)  # type: ignore[arg-type]
