"""Candidate grasps: geometry, the closing-line search, the KDE method and the antipodal baseline."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from conftest import generated

import mjassist as mja
from mjassist.errors import InvalidArgumentError
from mjassist.grasping.antipodal import antipodal_grasps
from mjassist.grasping.closing import closing_contacts, cone_angles, enclosure_notch_m
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.demo import load_demo
from mjassist.grasping.generate import DEFAULT_FRICTION, generate_grasps
from mjassist.grasping.grasps import (
    CollisionChecker,
    GraspCandidate,
    Method,
    approach_axis,
    closing_axis,
    fingertip_centres,
)
from mjassist.grasping.select import DUPLICATE_ANGLE_RAD, DUPLICATE_DISTANCE_M
from mjassist.scene.objects import PropSpec, ShapeKind, box_outline, disc_outline
from mjassist.scene.truth import outline_features


@functools.cache
def pinch_model() -> ContactModel:
    return ContactModel.from_demo("pinch")


@functools.cache
def kde_and_antipodal(seed: int, n_objects: int):
    scene = generated(seed, n_objects)
    features = mja.scan(scene)
    return (
        scene,
        features,
        generate_grasps(scene, features, pinch_model(), seed=seed),
        antipodal_grasps(scene, features, seed=seed),
    )


def test_gripper_axes_follow_the_convention() -> None:
    """At theta = 0 the fingers point down and close along +x; theta turns counter-clockwise."""
    np.testing.assert_allclose(closing_axis(0.0), [1.0, 0.0])
    np.testing.assert_allclose(approach_axis(0.0), [0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(approach_axis(np.pi / 2), [1.0, 0.0], atol=1e-15)
    tips = fingertip_centres(np.array([0.1, 0.2, np.pi / 2]), 0.06)
    np.testing.assert_allclose(tips, [[0.1, 0.17], [0.1, 0.23]], atol=1e-15)


def test_fingertip_centres_match_mujoco(scene0) -> None:
    """The candidate geometry is the gripper model's: compare with the fingertip geoms' positions."""
    data = scene0.new_data()
    pose, aperture = np.array([0.05, 0.25, 0.7]), 0.07
    scene0.gripper.set_pose(data, pose, aperture)
    import mujoco

    mujoco.mj_kinematics(scene0.model, data)
    tips = np.array([data.geom(n).xpos[[0, 2]] for n in ("fingertip_left", "fingertip_right")])
    np.testing.assert_allclose(fingertip_centres(pose, aperture), tips, atol=1e-9)


def test_candidate_validation_and_pregrasp() -> None:
    c = GraspCandidate(np.array([0.0, 0.05, 0.0]), 0.06, np.zeros((2, 2)), 1.0, Method.KDE)
    np.testing.assert_allclose(c.pregrasp_pose(0.03), [0.0, 0.08, 0.0], atol=1e-15)
    assert c.open_aperture_m == pytest.approx(0.068)
    with pytest.raises(InvalidArgumentError, match="aperture_m"):
        GraspCandidate(np.zeros(3), 0.5, np.zeros((2, 2)), 0.0, Method.KDE)
    with pytest.raises(InvalidArgumentError, match="pose"):
        GraspCandidate(np.array([0.0, np.nan, 0.0]), 0.05, np.zeros((2, 2)), 0.0, Method.KDE)


def test_closing_line_meets_a_box_at_its_faces() -> None:
    """Analytic truth: a horizontal line through a 5 cm box meets its side faces at x = -+w."""
    scene = mja.Scene.from_props(
        [PropSpec(ShapeKind.BOX, np.array([0.025, 0.03]), box_outline(0.025, 0.03))], [(0.0, 0.0)]
    )
    features = outline_features(scene, spacing_m=0.0005)
    box, r = scene.objects[0], scene.hand.fingertip_radius_m
    z = box.pose[1] + np.array([-0.01, 0.0, 0.015])
    origins = np.stack([np.full(3, -0.025 - r), z], -1)
    d = np.tile([1.0, 0.0], (3, 1))
    hits = closing_contacts(features, origins, d, hand=scene.hand)
    assert hits.found.all()
    np.testing.assert_allclose(hits.near_s, r, atol=6e-4)
    np.testing.assert_allclose(hits.far_s, r + 0.05, atol=6e-4)
    np.testing.assert_allclose(cone_angles(features, hits, d), 0.0, atol=1e-6)
    # Above the box, and pointing away from it, there is nothing to close on.
    miss = closing_contacts(
        features,
        np.array([[-0.04, box.pose[1] + 0.05], [-0.04, box.pose[1]]]),
        np.array([[1.0, 0.0], [-1.0, 0.0]]),
        hand=scene.hand,
    )
    assert not miss.found.any()


@pytest.mark.parametrize("method", ["kde", "antipodal"])
def test_candidates_sit_on_sensed_surfaces_and_are_collision_free(method: str) -> None:
    # How many candidates a seed yields moves with MuJoCo's contact and ray casting releases
    # (seed 1 gave 3 KDE candidates on mujoco 4.0.1 and 2 on 4.1.0): the count is asserted as a
    # rate over seeds, the geometry of every candidate exactly.
    counts = {}
    for seed in range(6):
        scene, features, kde, anti = kde_and_antipodal(seed, 8)
        grasps = kde if method == "kde" else anti
        counts[seed] = len(grasps)
        assert grasps.method.value == method
        checker = CollisionChecker(scene)
        scores = [c.score for c in grasps]
        assert scores == sorted(scores, reverse=True)
        for c in grasps:
            # Both contact points within 2 mm of a sensed feature.
            gap = np.linalg.norm(features.points[None] - c.contacts[:, None], axis=-1).min(axis=1)
            assert gap.max() <= 0.002
            # The fingertip centres stand one radius off their contacts along the closing axis.
            assert c.hand == scene.hand
            tips = fingertip_centres(c.pose, c.aperture_m)
            axis, r = closing_axis(c.pose[2]), scene.hand.fingertip_radius_m
            np.testing.assert_allclose(tips[0] + r * axis, c.contacts[0], atol=1e-9)
            np.testing.assert_allclose(tips[1] - r * axis, c.contacts[1], atol=1e-9)
            assert abs(c.pose[2]) <= np.deg2rad(60.0) + 1e-9
            assert checker.penetration_m(c.pose, c.open_aperture_m) <= checker.tolerance_m
            assert checker.penetration_m(c.pregrasp_pose(0.03), c.open_aperture_m) <= checker.tolerance_m
        poses = grasps.poses
        dp = np.linalg.norm(poses[:, None, :2] - poses[None, :, :2], axis=-1)
        da = np.abs(np.angle(np.exp(1j * (poses[:, None, 2] - poses[None, :, 2]))))
        duplicate = (dp < DUPLICATE_DISTANCE_M) & (da < DUPLICATE_ANGLE_RAD)
        assert not duplicate[~np.eye(len(poses), dtype=bool)].any()
    # 8-object clutter holds about 10 distinct candidates a scene (the grasp benchmark's figure);
    # every scene has some, and they average well above a handful.
    assert min(counts.values()) >= 1 and np.mean(list(counts.values())) >= 6, counts


def test_kde_candidates_pass_the_friction_cone() -> None:
    _, features, kde, _ = kde_and_antipodal(0, 8)
    for c in kde:
        d = closing_axis(c.pose[2])
        for k, sign in ((0, -1.0), (1, 1.0)):
            i = np.argmin(np.linalg.norm(features.points - c.contacts[k], axis=1))
            # Within the cone up to the 2 mm line width's worth of normal noise.
            assert sign * features.normals[i] @ d >= np.cos(np.arctan(DEFAULT_FRICTION)) - 0.05


def test_demonstration_scene_recovers_the_demonstrated_grasp() -> None:
    demo = load_demo("pinch")
    scene = demo.scene()
    grasps = generate_grasps(scene, mja.scan(scene), pinch_model(), seed=0)
    links = demo.link_poses_on(scene.objects[0].pose)
    truth = np.r_[links[:, :2].mean(0), links[0, 2]]
    top = grasps.poses[:10]
    dist = np.linalg.norm(top[:, :2] - truth[:2], axis=1)
    angle = np.abs(np.angle(np.exp(1j * (top[:, 2] - truth[2]))))
    assert np.any((dist < 0.005) & (angle < np.deg2rad(5.0)))
    assert all(c.object_id == 0 for c in grasps)


def test_same_seed_same_candidates() -> None:
    scene, features, kde, anti = kde_and_antipodal(1, 8)
    again = generate_grasps(scene, features, pinch_model(), seed=1)
    np.testing.assert_array_equal(again.poses, kde.poses)
    assert [c.score for c in again] == [c.score for c in kde]
    np.testing.assert_array_equal(antipodal_grasps(scene, features, seed=1).poses, anti.poses)
    other = generate_grasps(scene, features, pinch_model(), seed=2)
    assert other.poses.shape != kde.poses.shape or not np.array_equal(other.poses, kde.poses)


def test_generation_rejects_bad_arguments(scene0) -> None:
    features = mja.scan(scene0)
    with pytest.raises(InvalidArgumentError, match="n_samples"):
        generate_grasps(scene0, features, pinch_model(), n_samples=0)
    with pytest.raises(InvalidArgumentError, match="max_tilt_rad"):
        antipodal_grasps(scene0, features, max_tilt_rad=float("nan"))
    with pytest.raises(InvalidArgumentError, match="friction"):
        antipodal_grasps(scene0, features, friction=-1.0)
    with pytest.raises(TypeError, match="seed"):
        generate_grasps(scene0, features, pinch_model(), seed=1.5)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="ContactModel"):
        generate_grasps(scene0, features, "pinch")  # type: ignore[arg-type]


def test_notch_tells_one_box_from_two_side_by_side() -> None:
    """Between the contacts, one box's sensed top is flat (no dip below its convex cap); a disc
    beside a box leaves a notch at the seam as deep as the disc's shoulder."""
    box = PropSpec(ShapeKind.BOX, np.array([0.025, 0.03]), box_outline(0.025, 0.03))
    one = mja.Scene.from_props([box], [(0.0, 0.0)])
    f_one = mja.scan(one)
    z = one.objects[0].pose[1]
    contacts = np.array([[-0.025, z], [0.025, z]])
    assert enclosure_notch_m(f_one, contacts, 0.0, hand=one.hand) < 0.001
    disc = PropSpec(ShapeKind.DISC, np.array([0.02]), disc_outline(0.02))
    two = mja.Scene.from_props([box, disc], [(0.0, 0.0), (0.0455, 0.0)])
    f_two = mja.scan(two)
    zd = two.objects[1].pose[1]
    right = two.objects[1].pose[0] + 0.02
    contacts = np.array([[-0.025, zd], [right, zd]])
    # The box top is at 0.06, the disc's top at 0.04: the seam dips well below the cap between them.
    assert enclosure_notch_m(f_two, contacts, 0.0, hand=two.hand) > 0.004
