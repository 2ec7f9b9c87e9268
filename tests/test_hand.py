"""The Hand read from the MjModel: the shipped gripper's numbers, and every stage following a
gripper whose MJCF was changed (larger fingertips, a wider palm, another aperture and speed range)."""

from __future__ import annotations

import dataclasses
import functools
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

import mjassist as mja
from mjassist.assistance.trajectory import SKYLINE_CLEARANCE_M, Schedule, _depth_below_tcp, plan_trajectories
from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.grasping import grasps, verify
from mjassist.grasping.antipodal import antipodal_grasps
from mjassist.grasping.closing import closing_contacts
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.generate import generate_grasps
from mjassist.grasping.grasps import CollisionChecker, GraspCandidate, Method, closing_axis, fingertip_centres
from mjassist.hands.hand import Hand, shipped_hand
from mjassist.resources import PLANAR_GRIPPER, PLANAR_SCENE, model_file
from mjassist.scene.objects import PropSpec, ShapeKind, box_outline
from mjassist.scene.truth import outline_features
from mjassist.viz.render import SceneDrawer, gripper_outline

# The changed gripper: (old text, new text, occurrences) in gripper.xml.
RADIUS_M, APERTURE_RANGE_M, SPEED_MPS, PALM_HALF_M = 0.012, (0.026, 0.14), 0.4, (0.07, 0.015, 0.012)
CHANGES = [
    ('size="0.008"', f'size="{RADIUS_M}"', 3),  # the fingertip class and the two visual tips
    ('ctrlrange="0.018 0.12"', 'ctrlrange="{} {}"'.format(*APERTURE_RANGE_M), 1),
    ('range="0.009 0.06"', 'range="0.013 0.07"', 2),  # the finger slides: q = half the aperture
    ('size="0.06 0.015 0.01"', 'size="{} {} {}"'.format(*PALM_HALF_M), 2),  # palm, visual and collision
    ('ctrlrange="-0.5 0.5"', f'ctrlrange="-{SPEED_MPS} {SPEED_MPS}"', 2),  # vx, vz
]


def box(half_width: float, half_height: float) -> PropSpec:
    return PropSpec(ShapeKind.BOX, np.array([half_width, half_height]), box_outline(half_width, half_height))


def write_changed_gripper(folder: Path) -> Path:
    """Copies of the shipped gripper.xml (changed by CHANGES) and scene.xml; the scene's path."""
    text = model_file(PLANAR_GRIPPER).read_text()
    for old, new, n in CHANGES:
        assert text.count(old) == n, old
        text = text.replace(old, new)
    (folder / "gripper.xml").write_text(text)
    (folder / "scene.xml").write_text(model_file(PLANAR_SCENE).read_text())  # includes gripper.xml
    return folder / "scene.xml"


@functools.cache
def pinch_model() -> ContactModel:
    return ContactModel.from_demo("pinch")


@pytest.fixture(scope="module")
def both(tmp_path_factory: pytest.TempPathFactory) -> tuple[mja.Scene, mja.Scene]:
    """(shipped, changed) scenes of one object set: a 10 cm box, 4 cm tall, wider than the shipped
    hand opens around (object_0), and a 4 cm box, 6 cm tall (object_1)."""
    base = write_changed_gripper(Path(tmp_path_factory.mktemp("hand")))
    props, at = [box(0.05, 0.02), box(0.02, 0.03)], [(0.0, 0.0), (0.2, 0.0)]
    return mja.Scene.from_props(props, at), mja.Scene.from_props(props, at, base_scene=base)


def mjcf_numbers(text: str) -> list[float]:
    return [float(v) for v in text.split()]


def test_shipped_hand_is_the_mjcf_numbers_exactly() -> None:
    """MuJoCo parses the MJCF's decimals as Python does, so the Hand's values equal them (==), and
    so do the constants the stages used to copy by hand."""
    root = ET.parse(model_file(PLANAR_GRIPPER)).getroot()
    hand = shipped_hand()
    tip_class = root.find(".//default[@class='fingertip']/geom")
    palm = root.find(".//geom[@name='palm']")
    rod = root.find(".//geom[@name='finger_left_rod']")
    assert tip_class is not None and palm is not None and rod is not None
    assert hand.fingertip_radius_m == float(tip_class.get("size", "")) == 0.008
    assert list(hand.palm_half_extents_m) == mjcf_numbers(palm.get("size", "")) == [0.06, 0.015, 0.01]
    assert hand.palm_offset_m == mjcf_numbers(palm.get("pos", ""))[2] == 0.075
    assert hand.finger_rod_radius_m == float(rod.get("size", "")) == 0.004
    assert hand.finger_rod_length_m == mjcf_numbers(rod.get("fromto", ""))[5] == 0.065
    actuators = {a.get("name"): a for a in root.iterfind("actuator/*")}
    assert hand.actuator_names == tuple(actuators) == ("vx", "vz", "theta", "aperture")
    assert hand.actuator_ids == (0, 1, 2, 3) and hand.nu == 4
    for name, rng in zip(hand.actuator_names, hand.ctrl_ranges, strict=True):
        assert list(rng) == mjcf_numbers(actuators[name].get("ctrlrange", ""))
    assert hand.aperture_range_m == (0.018, 0.12) and hand.velocity_range_mps == (-0.5, 0.5)
    assert hand.theta_range_rad == (-3.1416, 3.1416)
    assert hand.aperture_kp_n_per_m == float(actuators["aperture"].get("kp", "")) == 200.0
    assert hand.aperture_force_limit_n == mjcf_numbers(actuators["aperture"].get("forcerange", ""))[1] == 10.0
    # What the stages hard-coded before the Hand, bit for bit.
    assert hand.palm_bottom_m == 0.065 and hand.palm_top_m == 0.085  # render, closing, trajectory
    np.testing.assert_array_equal(
        hand.palm_corners_m, [[-0.06, 0.065], [0.06, 0.065], [-0.06, 0.085], [0.06, 0.085]]
    )
    assert math.ceil(hand.reach_m / 0.005) * 0.005 == 0.105  # trajectory's GRIPPER_REACH_M
    assert hand.full_grip_offset_m == 0.05 and hand.max_speed_mps == 0.5  # verify
    assert hand.fingertip_radius_m == 0.008 and hand.aperture_range_m == (0.018, 0.12)  # grasps


def test_every_scene_reads_its_hand_from_its_model(scene0: mja.Scene) -> None:
    hand = scene0.hand
    assert hand == shipped_hand() and hash(hand) == hash(shipped_hand())
    model = scene0.model
    assert [model.actuator(i).name for i in hand.actuator_ids] == list(hand.actuator_names)
    assert [model.geom(i).name for i in hand.fingertip_geom_ids] == ["fingertip_left", "fingertip_right"]
    assert hand.actuator_ids == tuple(int(i) for i in scene0.gripper.actuator_ids)
    np.testing.assert_array_equal(hand.ctrl(0.1, -0.2, 0.3, 0.05), [0.1, -0.2, 0.3, 0.05])
    assert hand.clip_aperture(1.0) == 0.12 and hand.clip_aperture(0.0) == 0.018


def test_from_model_names_what_is_missing_or_wrong() -> None:
    with pytest.raises(SceneError, match="no gripper geom named 'fingertip_left'"):
        Hand.from_model(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"))
    spec = mujoco.MjSpec.from_file(str(model_file(PLANAR_SCENE)))
    spec.delete(spec.key("home"))  # its ctrl would no longer match
    spec.delete(spec.actuator("theta"))
    with pytest.raises(SceneError, match="no gripper actuator named 'theta'"):
        Hand.from_model(spec.compile())
    spec = mujoco.MjSpec.from_file(str(model_file(PLANAR_SCENE)))
    spec.geom("fingertip_right").size = [0.009, 0.0, 0.0]
    with pytest.raises(SceneError, match="one radius"):
        Hand.from_model(spec.compile())
    spec = mujoco.MjSpec.from_file(str(model_file(PLANAR_SCENE)))
    spec.geom("palm").type = mujoco.mjtGeom.mjGEOM_SPHERE
    with pytest.raises(SceneError, match="'palm' must be a box"):
        Hand.from_model(spec.compile())


def test_hand_checks_its_values() -> None:
    hand = shipped_hand()
    for change, match in [
        ({"fingertip_radius_m": -0.01}, "fingertip_radius_m must be"),
        ({"aperture_range_m": (0.12, 0.018)}, "aperture_range_m must be"),
        ({"velocity_range_mps": (0.1, 0.5)}, "velocity_range_mps must be"),
        ({"palm_offset_m": 0.01}, "palm's underside"),
        ({"actuator_ids": (0, 1, 2, 9)}, "actuator_ids must be distinct ids"),
        ({"finger_rod_length_m": None}, "both given or both None"),
    ]:
        with pytest.raises(InvalidArgumentError, match=match):
            dataclasses.replace(hand, **change)
    with pytest.raises(InvalidArgumentError, match=r"aperture_m must be in \[0.018, 0.12\] m"):
        GraspCandidate(np.zeros(3), 0.13, np.zeros((2, 2)), 0.0, Method.KDE)


def test_a_changed_mjcf_reaches_the_scene(both: tuple[mja.Scene, mja.Scene]) -> None:
    shipped, changed = both
    hand = changed.hand
    assert hand != shipped.hand
    assert hand.fingertip_radius_m == RADIUS_M and hand.aperture_range_m == APERTURE_RANGE_M
    assert hand.palm_half_extents_m == PALM_HALF_M and hand.velocity_range_mps == (-SPEED_MPS, SPEED_MPS)
    # A hand-made candidate wider than the shipped range is a valid grasp of the changed hand only.
    wide = GraspCandidate(np.array([0.0, 0.02, 0.0]), 0.13, np.zeros((2, 2)), 0.0, Method.KDE, hand=hand)
    assert wide.open_aperture_m == 0.13 + 2 * grasps.OPENING_MARGIN_M
    assert dataclasses.replace(wide, aperture_m=0.137).open_aperture_m == 0.14  # the new widest
    with pytest.raises(InvalidArgumentError, match=r"in \[0.026, 0.14\] m"):
        GraspCandidate(np.zeros(3), 0.02, np.zeros((2, 2)), 0.0, Method.KDE, hand=hand)


def test_closing_contacts_stand_off_by_the_new_radius(both: tuple[mja.Scene, mja.Scene]) -> None:
    _, changed = both
    features = outline_features(changed, spacing_m=0.0005)
    small = changed.objects[1]
    origin = np.array([[small.pose[0] - 0.02 - RADIUS_M, small.pose[1]]])
    hits = closing_contacts(features, origin, np.array([[1.0, 0.0]]), hand=changed.hand)
    assert hits.found.all()
    np.testing.assert_allclose(hits.near_s, RADIUS_M, atol=6e-4)
    np.testing.assert_allclose(hits.far_s, RADIUS_M + 0.04, atol=6e-4)


@pytest.mark.parametrize("method", ["kde", "antipodal"])
def test_candidates_follow_the_new_fingertips_and_range(
    both: tuple[mja.Scene, mja.Scene], method: str
) -> None:
    """Fingertips a new radius off the contacts, apertures in the new range, and the 10 cm box
    (aperture 0.124 m, beyond the shipped 0.12) grasped by the changed hand alone."""
    on_wide = {}
    for scene in both:
        features = mja.scan(scene)
        if method == "kde":
            cands = generate_grasps(scene, features, pinch_model(), seed=0)
        else:
            cands = antipodal_grasps(scene, features, seed=0)
        lo, hi = scene.hand.aperture_range_m
        r = scene.hand.fingertip_radius_m
        checker = CollisionChecker(scene)
        for c in cands:
            assert c.hand == scene.hand and lo <= c.aperture_m <= hi and c.open_aperture_m <= hi
            tips, axis = fingertip_centres(c.pose, c.aperture_m), closing_axis(c.pose[2])
            np.testing.assert_allclose(tips[0] + r * axis, c.contacts[0], atol=1e-9)
            np.testing.assert_allclose(tips[1] - r * axis, c.contacts[1], atol=1e-9)
            assert checker.penetration_m(c.pose, c.open_aperture_m) <= checker.tolerance_m
        on_wide[scene is both[1]] = [c.aperture_m for c in cands if c.object_id == 0]
    assert on_wide[False] == [] and on_wide[True] and min(on_wide[True]) > 0.12


def test_trajectories_use_the_new_palm_tips_and_range(both: tuple[mja.Scene, mja.Scene]) -> None:
    shipped, changed = both
    hand = changed.hand
    # The lowest point of the hand turned by 90 degrees is a palm corner: the new palm's half width.
    assert _depth_below_tcp(hand, np.array([np.pi / 2]), 0.05) == pytest.approx(PALM_HALF_M[0])
    # From beside the 10 cm box (the straight line cuts through it) to a top pinch of the small
    # one: the dogleg's lowest point, the new fingertip, passes SKYLINE_CLEARANCE_M over the skyline.
    x, z, _ = changed.objects[1].pose
    c = GraspCandidate(
        np.array([x, z, 0.0]), 0.04 + 2 * RADIUS_M, np.zeros((2, 2)), 0.0, Method.KDE, hand=hand
    )
    start = np.array([-0.15, 0.03, 0.0])
    bank, rejections = plan_trajectories(changed, [c], start_pose=start, start_aperture_m=0.13)
    assert rejections == () and bank.schedules == (Schedule.DOGLEG,) and bank.hand == hand
    skyline = max(o.outline_world()[:, 1].max() for o in changed.objects)
    assert bank.states[0, :, 1].max() == pytest.approx(skyline + SKYLINE_CLEARANCE_M + RADIUS_M, abs=1e-9)
    assert bank.apertures[0, 0] == 0.13  # a start the shipped hand's range refuses
    checker = CollisionChecker(changed)
    n = bank.lengths[0]
    assert not checker.collides(bank.states[0, :n], bank.apertures[0, :n]).any()
    with pytest.raises(InvalidArgumentError, match="start_aperture_m"):
        plan_trajectories(shipped, [], start_aperture_m=0.13)
    with pytest.raises(InvalidArgumentError, match="another hand"):
        plan_trajectories(changed, [GraspCandidate(c.pose, 0.064, c.contacts, 0.0, Method.KDE)])


def test_the_render_outline_uses_the_new_hand(both: tuple[mja.Scene, mja.Scene]) -> None:
    _, changed = both
    hand = changed.hand
    pose, aperture = np.array([0.1, 0.2, 0.0]), 0.1
    palm, left_finger, _, left_tip, _ = gripper_outline(pose, aperture, hand=hand)
    np.testing.assert_allclose(np.hypot(*(left_tip - [0.05, 0.2]).T), RADIUS_M, atol=1e-12)
    np.testing.assert_allclose(palm[:, 0].max() - pose[0], PALM_HALF_M[0], atol=1e-12)
    assert left_finger[0, 1] == pytest.approx(0.2 + RADIUS_M)
    # A drawn candidate is outlined with its own hand (here the changed one).
    c = GraspCandidate(pose, aperture, np.zeros((2, 2)), 0.0, Method.KDE, hand=hand)
    scn = mujoco.MjvScene(changed.model, maxgeom=1000)
    SceneDrawer(scn).draw_grasps([c])
    drawn = np.array([[scn.geoms[i].pos[0], scn.geoms[i].pos[2]] for i in range(scn.ngeom)])
    want = np.vstack([p[:-1] for p in gripper_outline(pose, c.open_aperture_m, hand=hand)])
    np.testing.assert_allclose(drawn, want, atol=1e-6)  # mjvGeom positions are float32


def test_verification_uses_the_new_actuator_ranges(both: tuple[mja.Scene, mja.Scene]) -> None:
    _, changed = both
    hand = changed.hand
    small = changed.objects[1]
    x, z, theta = small.pose
    c = GraspCandidate(
        np.array([x, z, theta]), 0.04 + 2 * RADIUS_M, np.zeros((2, 2)), 0.0, Method.KDE, 1, hand=hand
    )
    assert verify.verify_grasp(changed, c).ok
    with pytest.raises(InvalidArgumentError, match=rf"speed_mps must be in \(0.0, {SPEED_MPS}\]"):
        verify.verify_grasp(changed, c, speed_mps=0.45)
    run = verify._Run(changed, 1e-3, SPEED_MPS)
    run.advance(np.array([x + 1.0, z - 1.0]), np.zeros(2))  # far off: the servo command saturates
    np.testing.assert_array_equal(run.data.ctrl[list(hand.actuator_ids[:2])], [SPEED_MPS, -SPEED_MPS])
    narrow = dataclasses.replace(c, aperture_m=0.03)
    run.close(narrow)  # full grip below the new smallest aperture: the servo's new minimum
    assert run.data.ctrl[hand.actuator_ids[3]] == APERTURE_RANGE_M[0]
