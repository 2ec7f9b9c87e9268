"""Physics verification of spatial grasp candidates (mjassist.grasping.spatial_verify) against
known truth: hand-built candidates on small free-joint scenes whose outcome is clear from the
geometry and the materials alone."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from numpy.typing import ArrayLike

import mjassist as mja
from mjassist.geometry import se3
from mjassist.grasping.grasps import Method, Outcome
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.grasping.spatial_verify import verify_spatial_grasp, verify_spatial_grasps
from mjassist.hands.spatial import SpatialGripperIndex
from mjassist.scene.spatial_scene import SpatialScene

LIFT_M = 0.05
TOP_DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # fingers down, closing along world x


def box(name: str, xy: tuple[float, float], half: tuple[float, float, float], extra: str = "") -> str:
    """A free box standing on the table (z = 0) at ``xy``; ``extra`` adds geom attributes."""
    return (
        f'<body name="{name}" pos="{xy[0]} {xy[1]} {half[2]}"><freejoint/>'
        f'<geom type="box" size="{half[0]} {half[1]} {half[2]}" {extra}/></body>'
    )


def make_scene(tmp_path_factory: pytest.TempPathFactory, *bodies: str) -> SpatialScene:
    path = Path(tmp_path_factory.mktemp("spatial_verify")) / "objects.xml"
    path.write_text(f"<mujoco><worldbody>{''.join(bodies)}</worldbody></mujoco>")
    return SpatialScene.from_mjcf(path)


def grasp(position: ArrayLike, quat: ArrayLike, width_m: float, object_id: int = 0) -> SpatialGraspCandidate:
    """A candidate whose pads touch faces ``width_m`` apart (aperture = width: pads are flat)."""
    pose = np.concatenate([np.asarray(position, float), np.asarray(quat, float)])
    return SpatialGraspCandidate(pose, width_m, np.zeros((2, 3)), 0.0, Method.KDE, object_id)


def about_x(deg: float) -> np.ndarray:
    """Rotation about world x (the closing axis): the approach tilts in the y-z plane."""
    return se3.quat_exp(np.array([math.radians(deg), 0.0, 0.0]))


@pytest.fixture(scope="module")
def one_box(tmp_path_factory: pytest.TempPathFactory) -> SpatialScene:
    """A 4 x 4 x 5 cm, 60 g box alone at the origin."""
    return make_scene(tmp_path_factory, box("box", (0.0, 0.0), (0.02, 0.02, 0.025), 'mass="0.06"'))


@pytest.fixture(scope="module")
def tall_box(tmp_path_factory: pytest.TempPathFactory) -> SpatialScene:
    """A 4 x 4 x 10 cm, 100 g box alone at the origin."""
    return make_scene(tmp_path_factory, box("tall", (0.0, 0.0), (0.02, 0.02, 0.05), 'mass="0.1"'))


@pytest.fixture(scope="module")
def neighbours(tmp_path_factory: pytest.TempPathFactory) -> SpatialScene:
    """The 60 g box with a 5.6 cm high block 9.5 cm away on its -y side: a 60-degree approach from
    -y clears it at the pre-grasp and the grasp poses, but its palm cuts the block's top edge."""
    return make_scene(
        tmp_path_factory,
        box("box", (0.0, 0.0), (0.02, 0.02, 0.025), 'mass="0.06"'),
        box("block", (0.0, -0.095), (0.04, 0.01, 0.028), 'mass="0.1"'),
    )


@pytest.fixture(scope="module")
def hard_boxes(tmp_path_factory: pytest.TempPathFactory) -> SpatialScene:
    """Two 4 x 4 x 5 cm boxes: a 3 kg one (the hand's weld-bounded lift is about 0.5 kg) and a
    60 g one with friction 0.02 that wins over the pads' (priority 2): 2 pads x 10 N x 0.02 =
    0.4 N < its 0.59 N weight."""
    return make_scene(
        tmp_path_factory,
        box("heavy", (-0.1, 0.0), (0.02, 0.02, 0.025), 'mass="3"'),
        box("soap", (0.1, 0.0), (0.02, 0.02, 0.025), 'mass="0.06" priority="2" friction="0.02 0.005 0.0001"'),
    )


def top_pinch(scene: SpatialScene, i: int, height_m: float = 0.03) -> SpatialGraspCandidate:
    """Top-down pinch across object ``i``'s x faces, pads centred ``height_m`` above the table."""
    obj = scene.objects[i]
    return grasp([obj.pose[0], obj.pose[1], height_m], TOP_DOWN, 2 * float(obj.size[0]), i)


# --- outcomes -------------------------------------------------------------------------------------


def test_top_down_pinch_lifts_and_holds_the_box(one_box: SpatialScene) -> None:
    v = verify_spatial_grasp(one_box, top_pinch(one_box, 0))
    assert v.outcome is Outcome.VERIFIED and v.ok, v.detail
    assert v.object_id == 0
    assert v.lift_m == pytest.approx(LIFT_M, abs=2e-3)  # measured: 49.7 mm after the 1 s hold


def test_tilted_side_pinch_on_a_tall_box_is_verified(tall_box: SpatialScene) -> None:
    # Tilted 40 degrees from vertical about the closing axis: the hand comes in from -y and above,
    # the pads 3 cm below the top, the palm's underside clear of the top edge by ~9 mm.
    cand = grasp([0.0, 0.0, 0.07], about_x(40.0), 0.04)
    assert math.degrees(math.acos(-cand.approach_axis[2])) == pytest.approx(40.0)
    v = verify_spatial_grasp(tall_box, cand)
    assert v.outcome is Outcome.VERIFIED, v.detail
    assert v.lift_m == pytest.approx(LIFT_M, abs=2e-3)


def test_pads_closing_on_air_beside_the_box_is_no_contact(one_box: SpatialScene) -> None:
    cand = grasp([0.0, 0.035, 0.03], TOP_DOWN, 0.04, -1)  # pads at y in [25, 45] mm, the box ends at 20
    v = verify_spatial_grasp(one_box, cand)
    assert v.outcome is Outcome.NO_CONTACT and v.object_id == -1 and v.lift_m == 0.0, v.detail
    assert "left pad on objects [], right pad on []" in v.detail


def test_approach_through_a_neighbour_is_a_collision(neighbours: SpatialScene) -> None:
    cand = grasp([0.0, 0.0, 0.03], about_x(60.0), 0.04)
    v = verify_spatial_grasp(neighbours, cand)
    assert v.outcome is Outcome.COLLISION_ON_APPROACH and v.object_id == -1 and v.lift_m == 0.0
    assert "mm along the approach (not simulated)" in v.detail  # neither end of the path is hit
    # With the penetration criterion relaxed, the simulated approach catches the block's push.
    v = verify_spatial_grasp(neighbours, cand, penetration_tolerance_m=0.05)
    assert v.outcome is Outcome.COLLISION_ON_APPROACH, v.detail
    assert "object 1 moved" in v.detail
    # Top-down, the same box is clear of the block.
    assert verify_spatial_grasp(neighbours, top_pinch(neighbours, 0)).ok


def test_hand_blocked_by_the_table_is_a_collision(one_box: SpatialScene) -> None:
    cand = grasp([0.2, -0.15, 0.0], TOP_DOWN, 0.04, -1)  # pads' centres on the table top
    v = verify_spatial_grasp(one_box, cand)
    assert v.outcome is Outcome.COLLISION_ON_APPROACH and "not simulated" in v.detail
    v = verify_spatial_grasp(one_box, cand, penetration_tolerance_m=0.05)
    assert v.outcome is Outcome.COLLISION_ON_APPROACH and "held back" in v.detail, v.detail


def test_heavy_and_slippery_boxes_slip(hard_boxes: SpatialScene) -> None:
    heavy = verify_spatial_grasp(hard_boxes, top_pinch(hard_boxes, 0))
    assert heavy.outcome is Outcome.SLIPPED and heavy.object_id == 0, heavy.detail
    assert heavy.lift_m < 0.005 and "stalled" in heavy.detail
    soap = verify_spatial_grasp(hard_boxes, top_pinch(hard_boxes, 1))
    assert soap.outcome is Outcome.SLIPPED and soap.object_id == 1, soap.detail
    assert soap.lift_m < 0.005 and "pads now on [], []" in soap.detail


def test_fingers_opening_during_the_hold_is_dropped(
    one_box: SpatialScene, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A fault injected into the command law: from t = 1.8 s (in the hold, which starts at about
    # 1.35 s) the fingers are commanded wide open, and the box falls out of the hand.
    real = SpatialGripperIndex.command

    def faulty(self: SpatialGripperIndex, model: mujoco.MjModel, data: mujoco.MjData, **kw: Any) -> None:
        if data.time > 1.8:
            kw["aperture_m"] = 0.095
        real(self, model, data, **kw)

    monkeypatch.setattr(SpatialGripperIndex, "command", faulty)
    v = verify_spatial_grasp(one_box, top_pinch(one_box, 0))
    assert v.outcome is Outcome.DROPPED and v.object_id == 0, v.detail
    assert "rose 49" in v.detail and v.lift_m < 0.01  # lifted, then back on the table
    assert Outcome.DROPPED.value == "dropped"


def test_divergence_is_unstable(
    one_box: SpatialScene, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to ./MUJOCO_LOG.TXT
    real_step = mujoco.mj_step

    def poisoned_step(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        real_step(model, data, nstep=nstep)
        if data.time > 0.1:  # mid-approach
            data.qvel[0] = np.nan

    monkeypatch.setattr(mujoco, "mj_step", poisoned_step)
    v = verify_spatial_grasp(one_box, top_pinch(one_box, 0))
    # Caught by the periodic health check, or by MuJoCo itself (BADQVEL, and it resets the data).
    assert v.outcome is Outcome.UNSTABLE, v.detail
    assert "non-finite" in v.detail or "BADQVEL" in v.detail


# --- contract -------------------------------------------------------------------------------------


def test_results_are_deterministic_in_any_batch_and_the_scene_is_untouched(one_box: SpatialScene) -> None:
    state = ("qpos", "qvel", "ctrl", "mocap_pos", "mocap_quat")
    before = {k: getattr(one_box, k).copy() for k in state}
    cands = [top_pinch(one_box, 0), grasp([0.0, 0.035, 0.03], TOP_DOWN, 0.04, -1)]
    singles = [verify_spatial_grasp(one_box, c) for c in cands]
    assert singles == [verify_spatial_grasp(one_box, c) for c in cands]  # bit-identical floats, text
    batch = verify_spatial_grasps(one_box, cands[::-1])
    assert isinstance(batch, list) and [c.verification for c in batch] == singles[::-1]
    assert [c.pose.tolist() for c in batch] == [c.pose.tolist() for c in cands[::-1]]
    assert all(c.verification is None for c in cands)  # the inputs are left alone
    assert [v.outcome for v in singles] == [Outcome.VERIFIED, Outcome.NO_CONTACT]
    assert verify_spatial_grasps(one_box, []) == []
    for k in state:
        np.testing.assert_array_equal(getattr(one_box, k), before[k])
    np.testing.assert_array_equal(one_box.new_data().qpos, before["qpos"])


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"pregrasp_m": -0.01}, mja.InvalidArgumentError),
        ({"pregrasp_m": float("nan")}, mja.InvalidArgumentError),
        ({"lift_m": 0.0}, mja.InvalidArgumentError),
        ({"lift_m": True}, mja.InvalidTypeError),
        ({"hold_s": -1.0}, mja.InvalidArgumentError),
        ({"speed_mps": 0.3}, mja.InvalidArgumentError),
        ({"min_rise_fraction": 1.5}, mja.InvalidArgumentError),
        ({"penetration_tolerance_m": 0.0}, mja.InvalidArgumentError),
    ],
)
def test_bad_options_raise(one_box: SpatialScene, kwargs: dict[str, object], error: type[Exception]) -> None:
    name = next(iter(kwargs))
    with pytest.raises(error, match=name):
        verify_spatial_grasp(one_box, top_pinch(one_box, 0), **kwargs)  # type: ignore[arg-type]
    with pytest.raises(error, match=name):
        verify_spatial_grasps(one_box, [top_pinch(one_box, 0)], **kwargs)  # type: ignore[arg-type]


def test_bad_scene_or_candidates_raise(one_box: SpatialScene) -> None:
    cand = top_pinch(one_box, 0)
    with pytest.raises(mja.InvalidTypeError, match="SpatialScene"):
        verify_spatial_grasp(one_box.model, cand)  # type: ignore[arg-type]
    with pytest.raises(mja.InvalidTypeError, match="candidate"):
        verify_spatial_grasp(one_box, cand.pose)  # type: ignore[arg-type]
    with pytest.raises(mja.InvalidTypeError, match="sequence"):
        verify_spatial_grasps(one_box, cand)  # type: ignore[arg-type]
    with pytest.raises(mja.InvalidTypeError, match=r"candidates\[1\]"):
        verify_spatial_grasps(one_box, [cand, "grasp"])  # type: ignore[list-item]
    other = dataclasses.replace(one_box.hand, max_speed_mps=0.2)
    with pytest.raises(mja.InvalidArgumentError, match="another gripper"):
        verify_spatial_grasp(one_box, dataclasses.replace(cand, hand=other))
