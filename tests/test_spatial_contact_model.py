"""The 3D pinch demonstration (mjassist.grasping.spatial_demo) and the per-pad contact model learnt
from it (mjassist.grasping.spatial_contact_model), checked against what the recording and the
definitions make true."""

from __future__ import annotations

import dataclasses
import functools
import sys

import numpy as np
import pytest

from mjassist.errors import DataFileError, InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.spatial_contact_model import (
    DEFAULT_UMBILIC_TURNS,
    PAD_SIDES,
    SpatialContactModel,
    SpatialLinkContacts,
    pad_box_distance_m,
    sense_demo,
)
from mjassist.grasping.spatial_demo import (
    DEMO_LIFT_M,
    SpatialDemonstration,
    available_spatial_demos,
    load_spatial_demo,
    record_spatial_demo,
    spatial_demo_path,
)
from mjassist.hands.spatial_hand import shipped_spatial_hand
from mjassist.perception.surface3d import SpatialFeatures

DEMO_ARRAYS = (
    "pad_half_size_m",
    "box_half_size_m",
    "box_settled_pose",
    "box_pose",
    "tcp_pose",
    "pad_poses",
    "pad_poses_in_box",
)
UP_20_CM = np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0])  # added to a pose: 20 cm higher
PAD_ARRAYS = (
    "pad_in_feature",
    "curvature",
    "weights",
    "distance_m",
    "feature_frames",
    "feature_index",
    "turn_rad",
)


@functools.cache
def demo() -> SpatialDemonstration:
    return load_spatial_demo("pinch")


@functools.cache
def demo_features() -> SpatialFeatures:
    return sense_demo(demo())


@functools.cache
def pinch_model() -> SpatialContactModel:
    return SpatialContactModel.from_demo("pinch")  # senses the demonstration itself


def on_object(features: SpatialFeatures) -> SpatialFeatures:
    return features.subset(features.object_id == 0)


def assert_same_model(a: SpatialContactModel, b: SpatialContactModel) -> None:
    for pa, pb in zip(a.pads, b.pads, strict=True):
        for key in PAD_ARRAYS:
            np.testing.assert_array_equal(getattr(pa, key), getattr(pb, key), err_msg=key)
    np.testing.assert_array_equal(a.pad_poses, b.pad_poses)
    np.testing.assert_array_equal(a.pad_half_size_m, b.pad_half_size_m)
    assert (a.cutoff_m, a.lambda_per_m2, a.umbilic_turns, a.demo_name) == (
        b.cutoff_m,
        b.lambda_per_m2,
        b.umbilic_turns,
        b.demo_name,
    )


# --- the demonstration ---------------------------------------------------------------------------


def test_shipped_demo_is_a_top_down_pinch_on_opposite_faces_that_lifted_the_box() -> None:
    assert available_spatial_demos() == ["pinch"]
    d = demo()
    hx, _, hz = d.box_half_size_m
    left, right = d.pad_poses_in_box
    assert d.hand == "spatial_gripper" and d.name == "pinch"
    assert tuple(d.pad_half_size_m) == shipped_spatial_hand().pad_half_size_m
    # The pads' faces on the box's -x and +x faces (pressed in by a fraction of a mm), centred on
    # them, at the box's mid-height; the hand upright over the box and turned as the box is.
    assert -hx <= left[0] < -hx + 5e-4 and hx - 5e-4 < right[0] <= hx
    np.testing.assert_allclose(left[1:3], [0.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(right[1:3], [0.0, 0.0], atol=1e-3)
    assert np.degrees(se3.quat_angle(left[3:], [1.0, 0.0, 0.0, 0.0])) < 0.1
    assert np.degrees(se3.quat_angle(d.tcp_pose[3:], [1.0, 0.0, 0.0, 0.0])) < 0.1
    assert d.aperture_m == pytest.approx(2 * hx, abs=5e-4)
    # The box stood on the table (z = 0) and rose with the hand.
    assert d.box_settled_pose[2] == pytest.approx(hz, abs=2e-4)
    assert d.lift_m >= 0.045 and d.lift_m <= DEMO_LIFT_M + 1e-3
    np.testing.assert_allclose(se3.compose(d.box_pose, d.pad_poses_in_box), d.pad_poses, atol=1e-12)


def test_recording_again_with_the_tool_reproduces_the_shipped_file_bit_for_bit(tmp_path, monkeypatch) -> None:
    sys.path.insert(0, str(spatial_demo_path("pinch").parents[2] / "tools"))
    try:
        import record_spatial_demo as tool  # type: ignore[import-not-found]
    finally:
        sys.path.pop(0)
    out = tmp_path / "pinch_spatial.npz"
    monkeypatch.setattr(sys, "argv", ["record_spatial_demo.py", "--out", str(out)])
    tool.main()
    fresh, shipped = SpatialDemonstration.load(out), demo()
    for key in DEMO_ARRAYS:
        np.testing.assert_array_equal(getattr(fresh, key), getattr(shipped, key), err_msg=key)
    assert (fresh.aperture_m, fresh.lift_m) == (shipped.aperture_m, shipped.lift_m)
    # The function itself gives the same, called twice in one process.
    again = record_spatial_demo()
    np.testing.assert_array_equal(again.pad_poses, shipped.pad_poses)


def test_demo_save_load_round_trip_and_bad_files(tmp_path) -> None:
    d = demo()
    back = SpatialDemonstration.load(d.save(tmp_path / "d.npz"))
    for key in DEMO_ARRAYS:
        np.testing.assert_array_equal(getattr(back, key), getattr(d, key))
    assert (back.name, back.hand, back.aperture_m, back.lift_m) == (d.name, d.hand, d.aperture_m, d.lift_m)
    bad = dataclasses.replace(d, name="x")
    object.__setattr__(
        bad, "pad_poses", d.pad_poses + np.array([0.01, 0, 0, 0, 0, 0, 0])
    )  # breaks consistency
    with pytest.raises(DataFileError, match="invalid spatial demonstration: pad_poses must be"):
        SpatialDemonstration.load(bad.save(tmp_path / "bad.npz"))
    with pytest.raises(DataFileError, match="holds 'mjassist-spatial-demonstration' data"):
        SpatialContactModel.load(tmp_path / "d.npz")
    with pytest.raises(InvalidArgumentError, match="available: \\['pinch'\\]"):
        load_spatial_demo("power")


def test_demo_refuses_inconsistent_or_impossible_values() -> None:
    d = demo()
    with pytest.raises(InvalidArgumentError, match="hand must be one of"):
        dataclasses.replace(d, hand="jaco")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="the right pad must sit aperture_m"):
        dataclasses.replace(d, aperture_m=d.aperture_m + 1e-3)
    with pytest.raises(InvalidArgumentError, match="box_half_size_m\\[0\\]"):
        dataclasses.replace(d, box_half_size_m=np.array([0.2, 0.03, 0.03]))
    with pytest.raises(InvalidArgumentError, match="unit"):
        dataclasses.replace(d, tcp_pose=np.zeros(7))
    with pytest.raises(InvalidArgumentError, match="pads' lower edges on the table"):
        record_spatial_demo(box_half_size_m=(0.02, 0.02, 0.01), grasp_height=0.2)


# --- the contact model ---------------------------------------------------------------------------


def test_every_contact_is_a_demo_feature_near_its_pad_and_composes_back_to_the_pad() -> None:
    d, model = demo(), pinch_model()
    box = on_object(demo_features())
    half = d.pad_half_size_m
    reach = float(np.linalg.norm([2 * half[0], half[1], half[2]]))  # face centre to the far corners
    for i, pad in enumerate(model.pads):
        assert len(np.unique(pad.feature_index)) >= 30  # measured: 84 features, 672 frames
        assert np.all(pad.distance_m <= model.cutoff_m)
        # The frames are the sensed features' frames: their points and normals, exactly.
        np.testing.assert_array_equal(pad.feature_frames[:, :3], box.points[pad.feature_index])
        normals = se3.rotation_matrix(pad.feature_frames)[:, :, 2]
        np.testing.assert_allclose(normals, box.normals[pad.feature_index], atol=1e-12)
        np.testing.assert_array_equal(pad.curvature, box.curvatures[pad.feature_index])
        # The definition: v_j o z_j = l.
        np.testing.assert_allclose(
            se3.compose(pad.feature_frames, pad.pad_in_feature),
            np.tile(d.pad_poses[i], (len(pad), 1)),
            atol=1e-12,
        )
        # From z_j alone: the feature point lies within the cut-off of the pad's box, so the
        # pad's face centre is at most cutoff + the box's reach from it.
        point_in_pad = se3.inverse(pad.pad_in_feature)[:, :3]
        local = se3.transform_points(d.pad_poses[i], point_in_pad)
        np.testing.assert_allclose(
            pad_box_distance_m(local, d.pad_poses[i], half, PAD_SIDES[i]), pad.distance_m, atol=1e-12
        )
        assert np.linalg.norm(pad.pad_in_feature[:, :3], axis=1).max() <= model.cutoff_m + reach
        # Known truth of a pinch on a flat face: the pad's face lies on the face (its offset along
        # the normal is the sub-mm grip penetration) and presses along the normal, into the box.
        assert np.abs(pad.pad_in_feature[:, 2]).max() < 5e-4
        closing_in_feature = se3.rotation_matrix(pad.pad_in_feature)[:, :, 0]
        # The pad's x (left to right) is the normal times its side: +x world at the -x face.
        along_normal = closing_in_feature[:, 2] * PAD_SIDES[i]
        assert np.degrees(np.arccos(np.clip(along_normal, -1, 1))).max() < 1.0  # measured: 2e-4


def test_weights_sum_to_one_and_fall_with_distance_as_exp_minus_lambda_d2() -> None:
    model = pinch_model()
    assert model.lambda_per_m2 == pytest.approx(1.0 / model.cutoff_m**2)
    for pad in model.pads:
        assert pad.weights.sum() == pytest.approx(1.0, abs=1e-12) and np.all(pad.weights > 0)
        ids, first = np.unique(pad.feature_index, return_index=True)
        per_feature = np.bincount(pad.feature_index, weights=pad.weights)[ids]
        d = pad.distance_m[first]
        order = np.argsort(d, kind="stable")
        assert np.all(np.diff(per_feature[order]) <= 1e-15)
        expected = np.exp(-model.lambda_per_m2 * d**2)
        np.testing.assert_allclose(per_feature, expected / expected.sum(), rtol=1e-12)
        assert d.min() < 1e-6 and d.max() > 0.8 * model.cutoff_m  # under the pad and out to the cut-off


@pytest.mark.parametrize("turns", [DEFAULT_UMBILIC_TURNS, 4])
def test_umbilic_features_are_spread_into_evenly_turned_frames(turns: int) -> None:
    features = demo_features()
    model = (
        pinch_model()
        if turns == DEFAULT_UMBILIC_TURNS
        else SpatialContactModel.from_demo(demo(), umbilic_turns=turns, features=features)
    )
    box = on_object(features)
    for pad in model.pads:
        assert np.all(box.umbilic[pad.feature_index])  # flat faces: k1 ~= k2 everywhere
        for j in np.unique(pad.feature_index):
            rows = np.flatnonzero(pad.feature_index == j)
            assert len(rows) == turns
            np.testing.assert_allclose(pad.turn_rad[rows], 2 * np.pi * np.arange(turns) / turns, atol=1e-15)
            assert np.ptp(pad.weights[rows]) <= 1e-18
            R = se3.rotation_matrix(pad.feature_frames[rows])
            x, z = R[:, :, 0], R[:, :, 2]
            np.testing.assert_allclose(z, np.tile(z[0], (turns, 1)), atol=1e-12)  # one normal
            # Consecutive x axes turn by 2 pi / K about the normal, the first is the sensed one.
            sensed_x = se3.rotation_matrix(box.frames[j])[:, 0]
            np.testing.assert_allclose(x[0], sensed_x, atol=1e-12)
            steps = np.arctan2(
                np.einsum("ij,ij->i", np.cross(x, np.roll(x, -1, 0)), z),
                np.einsum("ij,ij->i", x, np.roll(x, -1, 0)),
            )
            np.testing.assert_allclose(steps, 2 * np.pi / turns, atol=1e-12)


def test_frames_with_a_principal_direction_are_stored_both_ways_with_equal_weights() -> None:
    features = demo_features()
    # The demonstrated box is flat (umbilic everywhere): declare every feature's k1 direction
    # known, and every contact must come as v and v turned by pi about its normal.
    directed = dataclasses.replace(features, umbilic=np.zeros(len(features), bool))
    model = SpatialContactModel.from_demo(demo(), features=directed)
    for i, pad in enumerate(model.pads):
        counts = np.bincount(pad.feature_index)
        assert set(counts[counts > 0]) == {2}
        a, b = pad.feature_index[0::2], pad.feature_index[1::2]
        np.testing.assert_array_equal(a, b)  # the copies are adjacent
        np.testing.assert_array_equal(pad.turn_rad[0::2], 0.0)
        np.testing.assert_array_equal(pad.turn_rad[1::2], np.pi)
        np.testing.assert_array_equal(pad.weights[0::2], pad.weights[1::2])
        Ra, Rb = se3.rotation_matrix(pad.feature_frames[0::2]), se3.rotation_matrix(pad.feature_frames[1::2])
        np.testing.assert_allclose(Rb[:, :, 0], -Ra[:, :, 0], atol=1e-12)  # x flipped
        np.testing.assert_allclose(Rb[:, :, 2], Ra[:, :, 2], atol=1e-12)  # same normal
        # z_j in the flipped frame: the offset's tangential part negated, the normal part kept.
        za, zb = pad.pad_in_feature[0::2], pad.pad_in_feature[1::2]
        np.testing.assert_allclose(zb[:, :3], za[:, :3] * [-1, -1, 1], atol=1e-12)
        np.testing.assert_allclose(
            se3.compose(pad.feature_frames, pad.pad_in_feature),
            np.tile(demo().pad_poses[i], (len(pad), 1)),
            atol=1e-12,
        )


def test_sensing_the_demo_is_deterministic() -> None:
    assert_same_model(pinch_model(), SpatialContactModel.from_demo(demo(), features=demo_features()))


def test_model_save_load_round_trip_bit_for_bit_and_bad_files(tmp_path) -> None:
    model = pinch_model()
    path = model.save(tmp_path / "model.npz")
    assert_same_model(model, SpatialContactModel.load(path))

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    plain = tmp_path / "plain.npz"
    np.savez(plain, x=np.zeros(3))
    foreign = demo().save(tmp_path / "demo.npz")
    arrays = dict(np.load(path))
    arrays["left_weights"] = arrays["left_weights"] * 2.0
    tampered = tmp_path / "tampered.npz"
    np.savez(tampered, **arrays)
    arrays = dict(np.load(path))
    arrays["right_curvature"] = arrays["right_curvature"][:, :1]
    misshapen = tmp_path / "misshapen.npz"
    np.savez(misshapen, **arrays)
    for file, message in (
        (truncated, "truncated or corrupt"),
        (garbage, "truncated or corrupt"),
        (plain, "holds 'none' data"),
        (foreign, "holds 'mjassist-spatial-demonstration' data, not 'mjassist-spatial-contact-model'"),
        (tmp_path / "missing.npz", "no such file"),
        (tmp_path, "is a folder"),
        (tampered, "invalid spatial contact model: contact weights must be non-negative and sum to 1"),
        (misshapen, "'right_curvature' has shape"),
    ):
        with pytest.raises(DataFileError, match=message) as err:
            SpatialContactModel.load(file)
        assert "\n" not in str(err.value)
    for file in (truncated, plain, tmp_path / "missing.npz", path):
        with pytest.raises(DataFileError) as err:
            SpatialDemonstration.load(file)
        assert "\n" not in str(err.value)


def test_contact_model_refuses_bad_arguments() -> None:
    with pytest.raises(InvalidArgumentError, match="cutoff_m"):
        SpatialContactModel.from_demo(demo(), cutoff_m=float("nan"), features=demo_features())
    with pytest.raises(InvalidArgumentError, match="lambda_per_m2"):
        SpatialContactModel.from_demo(demo(), lambda_per_m2=-1.0, features=demo_features())
    with pytest.raises(InvalidArgumentError, match="umbilic_turns must be even"):
        SpatialContactModel.from_demo(demo(), umbilic_turns=7, features=demo_features())
    with pytest.raises(InvalidTypeError, match="umbilic_turns must be an int"):
        SpatialContactModel.from_demo(demo(), umbilic_turns=True, features=demo_features())
    with pytest.raises(InvalidArgumentError, match="available"):
        SpatialContactModel.from_demo("nope")
    with pytest.raises(InvalidTypeError, match="SpatialDemonstration"):
        SpatialContactModel.from_demo(3)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="SpatialFeatures"):
        SpatialContactModel.from_demo(demo(), features=np.zeros((3, 3)))  # type: ignore[arg-type]
    # A pad in the air has no contacts.
    lifted = dataclasses.replace(
        demo(),
        box_pose=demo().box_pose + UP_20_CM,
        pad_poses=demo().pad_poses + UP_20_CM,
        tcp_pose=demo().tcp_pose + UP_20_CM,
    )
    with pytest.raises(InvalidArgumentError, match=r"surface features lie within 0\.01 m of the left pad"):
        SpatialContactModel.from_demo(lifted, features=demo_features())
    pad = pinch_model().pads[0]
    with pytest.raises(InvalidArgumentError, match="sum to 1"):
        dataclasses.replace(pad, weights=pad.weights * 2)
    with pytest.raises(InvalidArgumentError, match="must give its pad pose"):
        dataclasses.replace(pinch_model(), pad_poses=pinch_model().pad_poses + UP_20_CM / 200)
    assert isinstance(pad, SpatialLinkContacts) and len(pad) == len(pad.weights)
