"""The demonstration, the contact model learnt from it, and the query density on a scene."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import mjassist as mja
from mjassist.errors import DataFileError, InvalidArgumentError
from mjassist.geometry import se2
from mjassist.grasping.contact_model import ContactModel, LinkContacts
from mjassist.grasping.demo import Demonstration, available_demos, load_demo, record_pinch
from mjassist.grasping.query import QueryDensity
from mjassist.hands.hand import shipped_hand
from mjassist.scene.objects import PropSpec, disc_outline


@functools.cache
def demo_scene_and_features():
    demo = load_demo("pinch")
    scene = demo.scene()
    return demo, scene, mja.scan(scene)


@functools.cache
def pinch_model() -> ContactModel:
    return ContactModel.from_demo("pinch")


def test_shipped_pinch_is_a_top_down_pinch_on_the_box_sides() -> None:
    assert "pinch" in available_demos()
    demo = load_demo("pinch")
    w, h = demo.box_half_size_m
    left, right = demo.link_poses_in_box
    # Fingertip centres one radius outside the side faces (minus the sub-mm grip penetration),
    # level with each other, hand upright.
    assert left[0] == pytest.approx(-(w + shipped_hand().fingertip_radius_m), abs=5e-4)
    assert right[0] == pytest.approx(w + shipped_hand().fingertip_radius_m, abs=5e-4)
    assert left[1] == pytest.approx(right[1], abs=1e-4) and -h < left[1] < h
    assert abs(demo.tcp_pose[2]) < 1e-3
    assert demo.aperture_m == pytest.approx(2 * (w + shipped_hand().fingertip_radius_m), abs=1e-3)
    assert demo.lift_m > 0.025  # the recorded hold lifted the box with the hand


def test_recording_again_reproduces_the_shipped_file() -> None:
    shipped, fresh = load_demo("pinch"), record_pinch()
    np.testing.assert_allclose(fresh.link_poses_in_box, shipped.link_poses_in_box, atol=1e-6)
    np.testing.assert_allclose(fresh.tcp_pose, shipped.tcp_pose, atol=1e-6)


def test_unknown_demo_name_lists_the_shipped_ones() -> None:
    with pytest.raises(InvalidArgumentError, match="available: \\['pinch'"):
        load_demo("power")


def test_demo_save_load_round_trip(tmp_path) -> None:
    demo = load_demo("pinch")
    back = Demonstration.load(demo.save(tmp_path / "d.npz"))
    np.testing.assert_array_equal(back.link_poses, demo.link_poses)
    assert back.name == demo.name and back.aperture_m == demo.aperture_m


def test_contact_model_reassembles_the_demonstrated_links() -> None:
    demo, scene, features = demo_scene_and_features()
    model = pinch_model()
    links = demo.link_poses_on(scene.objects[0].pose)
    box = features.object_id == 0
    for link_pose, contacts in zip(links, model.links, strict=True):
        assert len(contacts) >= 10
        assert contacts.weights.sum() == pytest.approx(1.0)
        assert np.all(contacts.distance_m <= model.cutoff_m)
        # Every contact is a feature v_j with v_j o z_j = l: recover the features and compose back.
        v = se2.compose(links[0][None] * 0 + link_pose, se2.inverse(contacts.link_in_feature))
        nearest = np.min(np.linalg.norm(features.points[box][None] - v[:, None, :2], axis=-1), axis=1)
        assert nearest.max() < 1e-9
        np.testing.assert_allclose(
            se2.compose(v, contacts.link_in_feature), np.tile(link_pose, (len(v), 1)), atol=1e-12
        )
        # A pinch on flat faces: the contacts' curvature is flat and the weights fall with distance.
        assert np.all(np.abs(contacts.curvature) < 5.0)
        order = np.argsort(contacts.distance_m)
        assert np.all(np.diff(contacts.weights[order]) <= 1e-15)


def test_contact_model_round_trip_and_corrupt_files(tmp_path) -> None:
    model = pinch_model()
    path = model.save(tmp_path / "model.npz")
    back = ContactModel.load(path)
    for a, b in zip(model.links, back.links, strict=True):
        np.testing.assert_array_equal(a.link_in_feature, b.link_in_feature)
        np.testing.assert_array_equal(a.weights, b.weights)
    assert back.cutoff_m == model.cutoff_m and back.demo_name == "pinch"

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(DataFileError, match="truncated or corrupt"):
        ContactModel.load(truncated)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(DataFileError, match="truncated or corrupt"):
        ContactModel.load(garbage)
    foreign = load_demo("pinch").save(tmp_path / "demo.npz")
    with pytest.raises(DataFileError, match="holds 'mjassist-demonstration' data"):
        ContactModel.load(foreign)
    plain = tmp_path / "plain.npz"
    np.savez(plain, x=np.zeros(3))
    with pytest.raises(DataFileError, match="holds 'none' data"):
        ContactModel.load(plain)
    with pytest.raises(DataFileError, match="no such file"):
        ContactModel.load(tmp_path / "missing.npz")


def test_contact_model_rejects_bad_arguments() -> None:
    with pytest.raises(InvalidArgumentError, match="cutoff_m"):
        ContactModel.from_demo("pinch", cutoff_m=float("nan"))
    with pytest.raises(InvalidArgumentError, match="available"):
        ContactModel.from_demo("nope")
    with pytest.raises(TypeError, match="Demonstration"):
        ContactModel.from_demo(3)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="sum to 1"):
        LinkContacts(np.zeros((3, 3)), np.zeros(3), np.ones(3), np.zeros(3))


def test_query_density_peaks_at_the_demonstrated_links() -> None:
    demo, scene, features = demo_scene_and_features()
    model = pinch_model()
    links = demo.link_poses_on(scene.objects[0].pose)
    for i in range(2):
        q = QueryDensity.build(model.links[i], features, np.random.default_rng(0))
        here = q.log_density(links[i][None])[0]
        off_surface = q.log_density((links[i] + [(-1) ** (i + 1) * 0.015, 0.0, 0.0])[None])[0]
        turned = q.log_density((links[i] + [0.0, 0.0, 0.5])[None])[0]
        assert here > off_surface + 3.0 and here > turned + 3.0
        # The same generator state gives the same density and samples.
        q2 = QueryDensity.build(model.links[i], features, np.random.default_rng(0))
        np.testing.assert_array_equal(q.kde.centres, q2.kde.centres)
        np.testing.assert_array_equal(
            q.sample(np.random.default_rng(1), 5), q2.sample(np.random.default_rng(1), 5)
        )


def test_query_density_weights_follow_curvature_similarity() -> None:
    """On a disc-only scene a pinch learnt on flat faces still has mass, but far less per
    kernel than on the flat faces of the demonstration's box."""
    model = pinch_model()
    _, _, box_features = demo_scene_and_features()
    q_box = QueryDensity.build(model.links[0], box_features, np.random.default_rng(0))
    disc = mja.Scene.from_props(
        [PropSpec(mja.ShapeKind.DISC, np.array([0.02]), disc_outline(0.02))],
        [(0.0, 0.0)],
    )
    q_disc = QueryDensity.build(model.links[0], mja.scan(disc), np.random.default_rng(0))
    assert q_disc.sigma_r == q_box.sigma_r >= 20.0
    assert q_box.mean_match > 0.8  # the box is flat but for its corners
    assert 0.0 < q_disc.mean_match < 0.3 * q_box.mean_match
