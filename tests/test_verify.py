"""Physics verification of grasp candidates (mjassist.grasping.verify) against known truth.

Candidates are built by hand from the objects' ground truth (pose and size), in small dedicated
scenes whose outcome is clear from the geometry alone.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import generated

import mjassist as mja
from mjassist.grasping.grasps import GraspCandidate, Method, Outcome
from mjassist.grasping.verify import verify_grasp, verify_grasps
from mjassist.hands.hand import shipped_hand

LIFT_M = 0.05


def box_body(name: str, x: float, half_width: float, half_height: float, extra: str = 'density="400"') -> str:
    """A planar box resting on the floor at ``x`` (slide x, slide z, hinge about -y)."""
    return f"""
    <body name="{name}" pos="{x} 0 {half_height}">
      <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/>
      <joint type="hinge" axis="0 -1 0"/>
      <geom type="box" size="{half_width} 0.02 {half_height}" {extra}/>
    </body>"""


def make_scene(tmp_path_factory: pytest.TempPathFactory, *bodies: str) -> mja.Scene:
    path = Path(tmp_path_factory.mktemp("verify")) / "objects.xml"
    path.write_text(f"<mujoco><worldbody>{''.join(bodies)}</worldbody></mujoco>")
    return mja.Scene.from_mjcf(path)


def pinch(x: float, z: float, theta: float, width: float, object_id: int = 0) -> GraspCandidate:
    """A candidate whose fingertips touch faces ``width`` apart (aperture = width + 2 r) for the
    shipped gripper, the one of every scene here."""
    r = shipped_hand().fingertip_radius_m
    return GraspCandidate(
        np.array([x, z, theta]), width + 2 * r, np.zeros((2, 2)), 0.0, Method.KDE, object_id
    )


def side_pinch(obj: mja.ObjectInfo, height_m: float | None = None) -> GraspCandidate:
    """Pinch an upright box on its side faces, at its centre or ``height_m`` above the floor."""
    x, z, theta = obj.pose
    return pinch(x, z if height_m is None else height_m, theta, 2 * obj.size[0], obj.id)


@pytest.fixture(scope="module")
def one_box(tmp_path_factory: pytest.TempPathFactory) -> mja.Scene:
    """One 5 cm wide, 6 cm tall, 60 g box alone at x = 0."""
    return make_scene(tmp_path_factory, box_body("box", 0.0, 0.025, 0.03))


@pytest.fixture(scope="module")
def neighbours(tmp_path_factory: pytest.TempPathFactory) -> mja.Scene:
    """A tall box (8 cm) with a low box (3 cm) touching its right side."""
    return make_scene(
        tmp_path_factory, box_body("tall", -0.02, 0.02, 0.04), box_body("low", 0.02, 0.02, 0.015)
    )


@pytest.fixture(scope="module")
def slippery_box(tmp_path_factory: pytest.TempPathFactory) -> mja.Scene:
    """The box of ``one_box`` with a friction of 0.02 that wins over the fingertips' (priority 2)."""
    extra = 'density="400" priority="2" friction="0.02 0.005 0.0001"'
    return make_scene(tmp_path_factory, box_body("soap", 0.0, 0.025, 0.03, extra))


# --- outcomes -------------------------------------------------------------------------------------


def test_good_pinch_on_isolated_box_is_verified(one_box: mja.Scene) -> None:
    box = one_box.objects[0]
    for height in (None, 2 * box.size[1] - 0.012):  # at mid-height and near the top
        v = verify_grasp(one_box, side_pinch(box, height))
        assert v.outcome is Outcome.VERIFIED, v.detail
        assert v.ok and v.object_id == 0
        assert v.lift_m == pytest.approx(LIFT_M, abs=2e-3)


def test_lift_and_pregrasp_distance_are_configurable(one_box: mja.Scene) -> None:
    cand = side_pinch(one_box.objects[0])
    v = verify_grasp(one_box, cand, lift_m=0.02, pregrasp_distance_m=0.0, speed_mps=0.2)
    assert v.outcome is Outcome.VERIFIED, v.detail
    assert v.lift_m == pytest.approx(0.02, abs=1e-3)


def test_finger_landing_in_the_neighbour_is_a_collision(neighbours: mja.Scene) -> None:
    tall, low = neighbours.objects
    assert 2 * low.size[1] < 0.03 + 1e-3  # the low box's top, m
    # High on the tall box the right fingertip passes above the low box: fine.
    high = verify_grasp(neighbours, side_pinch(tall, 0.065))
    assert high.outcome is Outcome.VERIFIED and high.object_id == 0, high.detail
    # Low down the right fingertip would land inside the low box: rejected by the kinematic sweep.
    low_grasp = side_pinch(tall, 0.02)
    v = verify_grasp(neighbours, low_grasp)
    assert v.outcome is Outcome.COLLISION_ON_APPROACH and v.object_id == -1 and v.lift_m == 0.0
    assert "not simulated" in v.detail
    # With the penetration criterion relaxed, the simulated approach still catches the hit.
    v = verify_grasp(neighbours, low_grasp, penetration_tolerance_m=0.05)
    assert v.outcome is Outcome.COLLISION_ON_APPROACH, v.detail
    assert "not simulated" not in v.detail


def test_tcp_at_floor_level_is_a_collision(one_box: mja.Scene) -> None:
    cand = pinch(-0.2, 0.0, 0.0, 0.04, -1)  # fingertip centres on the floor: half in it
    v = verify_grasp(one_box, cand)
    assert v.outcome is Outcome.COLLISION_ON_APPROACH and "not simulated" in v.detail
    v = verify_grasp(one_box, cand, penetration_tolerance_m=0.05)
    assert v.outcome is Outcome.COLLISION_ON_APPROACH and "off its path" in v.detail


def test_free_air_is_no_contact(one_box: mja.Scene) -> None:
    v = verify_grasp(one_box, pinch(0.2, 0.05, 0.0, 0.05, -1))
    assert v.outcome is Outcome.NO_CONTACT and v.object_id == -1 and v.lift_m == 0.0
    assert "left tip on objects []" in v.detail


def test_fingertips_on_two_different_objects_is_no_contact(neighbours: mja.Scene) -> None:
    # One pinch around both boxes, low enough for both (and for the palm, 6.5 cm up, to clear the
    # tall box): each tip ends on a different object, so no object is held.
    tall, low = neighbours.objects
    left, right = tall.pose[0] - tall.size[0], low.pose[0] + low.size[0]
    v = verify_grasp(neighbours, pinch(0.5 * (left + right), 0.018, 0.0, right - left))
    assert v.outcome is Outcome.NO_CONTACT, v.detail
    assert "objects [0], right tip on [1]" in v.detail


def test_fingertips_above_the_top_edge_close_on_nothing(one_box: mja.Scene) -> None:
    # The tips' centres 9 mm above the top face: they clear it (r = 8 mm) and close over the box.
    box = one_box.objects[0]
    v = verify_grasp(one_box, side_pinch(box, 2 * box.size[1] + 0.009))
    assert v.outcome is Outcome.NO_CONTACT, v.detail


def test_slippery_box_slips(slippery_box: mja.Scene) -> None:
    # 10 N per tip x friction 0.02 x 2 tips = 0.4 N < the 0.59 N weight: held, not lifted.
    v = verify_grasp(slippery_box, side_pinch(slippery_box.objects[0]))
    assert v.outcome is Outcome.SLIPPED, v.detail
    assert v.object_id == 0
    assert v.lift_m < 0.005


def test_divergence_is_unstable(one_box: mja.Scene, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to ./MUJOCO_LOG.TXT
    real_step = mujoco.mj_step

    def poisoned_step(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        real_step(model, data, nstep=nstep)
        if data.time > 0.05:  # mid-approach
            data.qvel[0] = np.nan

    monkeypatch.setattr(mujoco, "mj_step", poisoned_step)
    v = verify_grasp(one_box, side_pinch(one_box.objects[0]))
    # MuJoCo itself flags the NaN (and resets the data); either way the run is UNSTABLE.
    assert v.outcome is Outcome.UNSTABLE and "BADQVEL" in v.detail


def test_generated_scene_box_grasps_are_verified_or_blocked() -> None:
    # In clutter a hand-made pinch on a box either holds that very box or is stopped on approach.
    scene = generated(2)
    cands = []
    for obj in scene.objects:
        if obj.shape is not mja.ShapeKind.BOX:
            continue
        k = round(obj.pose[2] / (np.pi / 2))  # grip the pair of faces closest to vertical
        half = obj.size[0] if k % 2 == 0 else obj.size[1]
        if 2 * half + 2 * scene.hand.fingertip_radius_m <= scene.hand.max_aperture_m:
            cands.append(pinch(obj.pose[0], obj.pose[1], obj.pose[2] - k * np.pi / 2, 2 * half, obj.id))
    results = verify_grasps(scene, cands)
    outcomes = [c.verification.outcome for c in results if c.verification is not None]
    assert set(outcomes) <= {Outcome.VERIFIED, Outcome.COLLISION_ON_APPROACH}
    assert Outcome.VERIFIED in outcomes
    for c in results:
        assert c.verification is not None
        if c.verification.ok:
            assert c.verification.object_id == c.object_id


# --- contract ------------------------------------------------------------------------------------


def test_scene_is_not_mutated(one_box: mja.Scene) -> None:
    before = (one_box.qpos.copy(), one_box.qvel.copy(), one_box.ctrl.copy())
    verify_grasp(one_box, side_pinch(one_box.objects[0]))
    for saved, now in zip(before, (one_box.qpos, one_box.qvel, one_box.ctrl), strict=True):
        np.testing.assert_array_equal(saved, now)
    np.testing.assert_array_equal(one_box.new_data().qpos, before[0])


def test_same_inputs_give_identical_results_in_any_batch(one_box: mja.Scene) -> None:
    box = one_box.objects[0]
    cands = [side_pinch(box), pinch(0.2, 0.05, 0.0, 0.05, -1), pinch(-0.2, 0.0, 0.0, 0.04, -1)]
    singles = [verify_grasp(one_box, c) for c in cands]
    assert singles == [verify_grasp(one_box, c) for c in cands]  # bit-identical floats and text
    batch = verify_grasps(one_box, cands[::-1])
    assert [c.verification for c in batch] == singles[::-1]
    assert [c.pose.tolist() for c in batch] == [c.pose.tolist() for c in cands[::-1]]
    assert all(c.verification is None for c in cands)  # the inputs are left alone
    assert [o.outcome for o in singles] == [
        Outcome.VERIFIED,
        Outcome.NO_CONTACT,
        Outcome.COLLISION_ON_APPROACH,
    ]
    assert verify_grasps(one_box, []) == ()


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"pregrasp_distance_m": -0.01}, mja.InvalidArgumentError),
        ({"pregrasp_distance_m": float("nan")}, mja.InvalidArgumentError),
        ({"pregrasp_distance_m": 1.0}, mja.InvalidArgumentError),
        ({"pregrasp_distance_m": "0.03"}, mja.InvalidTypeError),
        ({"lift_m": 0.0}, mja.InvalidArgumentError),
        ({"lift_m": float("inf")}, mja.InvalidArgumentError),
        ({"lift_m": True}, mja.InvalidTypeError),
        ({"speed_mps": 0.6}, mja.InvalidArgumentError),
        ({"speed_mps": 0.0}, mja.InvalidArgumentError),
        ({"min_rise_fraction": 1.5}, mja.InvalidArgumentError),
        ({"penetration_tolerance_m": 0.0}, mja.InvalidArgumentError),
    ],
)
def test_bad_options_raise(one_box: mja.Scene, kwargs: dict[str, object], error: type[Exception]) -> None:
    name = next(iter(kwargs))
    with pytest.raises(error, match=name):
        verify_grasp(one_box, side_pinch(one_box.objects[0]), **kwargs)  # type: ignore[arg-type]
    with pytest.raises(error, match=name):
        verify_grasps(one_box, [side_pinch(one_box.objects[0])], **kwargs)  # type: ignore[arg-type]


def test_bad_scene_or_candidates_raise(one_box: mja.Scene) -> None:
    cand = side_pinch(one_box.objects[0])
    with pytest.raises(mja.InvalidTypeError, match="scene"):
        verify_grasp(one_box.model, cand)  # type: ignore[arg-type]
    with pytest.raises(mja.InvalidTypeError, match="candidate"):
        verify_grasp(one_box, cand.pose)  # type: ignore[arg-type]
    with pytest.raises(mja.InvalidTypeError, match="sequence"):
        verify_grasps(one_box, cand)  # type: ignore[arg-type]
    with pytest.raises(mja.InvalidTypeError, match=r"candidates\[1\]"):
        verify_grasps(one_box, [cand, "grasp"])  # type: ignore[list-item]
    # Both are TypeError / ValueError too, for callers that catch the builtins.
    with pytest.raises(ValueError):
        verify_grasp(one_box, cand, lift_m=-1.0)
