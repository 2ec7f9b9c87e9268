"""Behaviour of the spatial gripper (models/spatial_gripper/gripper.xml inside its scene.xml) and of
its Python side (mjassist.hands.spatial): pose tracking, finger symmetry, a pinch carried along a
curved path without slip, noslip on an incline, and the description read from the model."""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import pytest
from numpy.typing import ArrayLike

from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.geometry import se3
from mjassist.hands.spatial import SpatialGripperIndex
from mjassist.hands.spatial_hand import SpatialHand, shipped_spatial_hand
from mjassist.resources import SPATIAL_GRIPPER, SPATIAL_SCENE, model_file

CONTROL_DT_S = 0.01  # the Python side's control step: 5 physics steps of 2 ms
SPEED_MPS = 0.1  # the keypad's speed
IDENTITY_Q = np.array([1.0, 0.0, 0.0, 0.0])
BOX_HALF_M = np.array([0.02, 0.02, 0.025])  # 4 x 4 x 5 cm
BOX_MASS_KG = 0.06
WARNINGS = [w for name, w in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"]


# --- helpers -------------------------------------------------------------------------------------


def scene_spec() -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(model_file(SPATIAL_SCENE)))


def add_box(spec: mujoco.MjSpec, xy: tuple[float, float], *, condim: int = 3) -> None:
    """A 60 g free box standing on the table (z = 0) at ``xy``."""
    body = spec.worldbody.add_body(name="box", pos=[xy[0], xy[1], BOX_HALF_M[2]])
    body.add_freejoint(name="box_free")
    body.add_geom(
        name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=BOX_HALF_M, mass=BOX_MASS_KG, condim=condim
    )


class Rig:
    """A compiled scene at its home keyframe, stepped through the gripper's command law."""

    def __init__(self, spec: mujoco.MjSpec | None = None) -> None:
        self.model = (spec or scene_spec()).compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        mujoco.mj_forward(self.model, self.data)
        self.g = SpatialGripperIndex.from_model(self.model)
        self.n_sub = round(CONTROL_DT_S / self.model.opt.timestep)

    def place(self, pose: ArrayLike, aperture_m: float) -> None:
        self.g.set_pose(self.data, pose, aperture_m)
        mujoco.mj_forward(self.model, self.data)

    def run(
        self,
        seconds: float,
        velocity: Callable[[float], ArrayLike] | ArrayLike = (0.0, 0.0, 0.0),
        quat: np.ndarray = IDENTITY_Q,
        aperture_m: float = 0.095,
        each: Callable[[], None] | None = None,
    ) -> None:
        """Command for ``seconds``; ``velocity`` may be a function of the time since the call."""
        for k in range(round(seconds / CONTROL_DT_S)):
            v = velocity(k * CONTROL_DT_S) if callable(velocity) else velocity
            self.g.command(
                self.model,
                self.data,
                velocity_world_mps=v,
                quat_target=quat,
                aperture_m=aperture_m,
                dt_s=CONTROL_DT_S,
            )
            for _ in range(self.n_sub):
                mujoco.mj_step(self.model, self.data)
            if each is not None:
                each()

    def asymmetry_m(self) -> float:
        q = self.data.qpos[self.g.finger_qpos_adr]
        return float(abs(q[0] - q[1]))

    def warnings(self) -> dict[str, int]:
        return {
            w.name: self.data.warning[int(w)].number for w in WARNINGS if self.data.warning[int(w)].number
        }


def quat_about(axis: list[float], angle_rad: float) -> np.ndarray:
    return se3.quat_exp(np.asarray(axis, float) / np.linalg.norm(axis) * angle_rad)


# --- kinematics and the home keyframe ------------------------------------------------------------


def test_home_keyframe_is_consistent_and_the_frame_follows_the_convention() -> None:
    rig = Rig()
    m, d, g = rig.model, rig.data, rig.g
    np.testing.assert_allclose(g.tcp_pose(d), [0.0, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(d.site("tcp").xpos, [0.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(g.target_pose(d), g.tcp_pose(d), atol=1e-12)
    assert g.aperture(d) == pytest.approx(0.095) and d.ctrl[g.aperture_actuator] == pytest.approx(0.095)
    assert d.ten_length[m.tendon("aperture").id] == pytest.approx(0.095)
    # Fingers point down (the palm is above the TCP), pads close along x, right pad at +x.
    assert d.geom("palm").xpos[2] > d.site("tcp").xpos[2] + 0.05
    assert d.geom("pad_right").xpos[0] > 0.0 > d.geom("pad_left").xpos[0]
    # The home state is at rest: a second of doing nothing moves nothing.
    rig.run(1.0)
    np.testing.assert_allclose(g.tcp_pose(d), [0.0, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0], atol=1e-6)
    assert g.aperture(d) == pytest.approx(0.095, abs=1e-5)
    assert rig.warnings() == {}


def test_aperture_is_the_pads_inner_face_distance_at_any_pose() -> None:
    rig = Rig()
    hand = shipped_spatial_hand()
    rng = np.random.default_rng(0)
    for _ in range(10):
        position = rng.uniform(-0.2, 0.2, 3) + np.array([0.0, 0.0, 0.3])
        pose = np.concatenate([position, se3.quat_normalize(rng.normal(size=4))])
        aperture = rng.uniform(0.0, 0.095)
        rig.place(pose, aperture)
        np.testing.assert_allclose(rig.g.tcp_pose(rig.data), pose, atol=1e-12)
        R = se3.matrix_from_quat(pose[3:])
        centre = {n: rig.data.geom(n).xpos for n in ("pad_left", "pad_right")}
        inner = {
            "pad_left": centre["pad_left"] + hand.pad_half_size_m[0] * R[:, 0],
            "pad_right": centre["pad_right"] - hand.pad_half_size_m[0] * R[:, 0],
        }
        np.testing.assert_allclose(inner["pad_right"] - inner["pad_left"], aperture * R[:, 0], atol=1e-12)
        np.testing.assert_allclose((inner["pad_right"] + inner["pad_left"]) / 2, pose[:3], atol=1e-12)
        assert rig.g.aperture(rig.data) == pytest.approx(aperture, abs=1e-12)


# --- pose tracking -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "direction",
    [(1, 0, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1), (1, 1, 0), (-1, 1, -1), (0.3, -0.5, 0.8)],
)
def test_commanded_velocity_is_tracked_in_steady_state(direction: tuple[float, ...]) -> None:
    rig = Rig()
    v = SPEED_MPS * np.asarray(direction, float) / np.linalg.norm(direction)
    rig.run(0.4, v)  # the weld settles in a few time constants (0.02 s)
    start = rig.g.tcp_pose(rig.data)[:3]
    rig.run(0.2, v)
    measured = (rig.g.tcp_pose(rig.data)[:3] - start) / 0.2
    assert np.linalg.norm(measured - v) < 0.05 * SPEED_MPS  # measured: < 0.001 %
    # Not turning: measured < 0.01 degree (the weld's torquescale keeps the position rows, at the
    # TCP below the centre of mass, from tilting the hand).
    assert math.degrees(float(se3.quat_angle(rig.g.tcp_pose(rig.data)[3:], IDENTITY_Q))) < 0.1


@pytest.mark.parametrize(
    ("angle_deg", "axis"),
    [(30, (1, 1, 0)), (60, (0.3, -0.5, 0.8)), (90, (1, 0, 1)), (90, (0, 0, 1)), (150, (-1, 2, 0.5))],
)
def test_commanded_orientation_is_reached_about_the_tcp(angle_deg: float, axis: tuple[float, ...]) -> None:
    rig = Rig()
    target = quat_about(list(axis), math.radians(angle_deg))
    rig.run(math.radians(angle_deg) / 2.0 + 0.5, quat=target)  # 2 rad/s, then settling
    pose = rig.g.tcp_pose(rig.data)
    assert math.degrees(float(se3.quat_angle(pose[3:], target))) < 1.0  # measured: < 0.001 deg
    np.testing.assert_allclose(pose[:3], [0.0, 0.0, 0.3], atol=1e-3)  # it turned about the TCP


def test_lead_limit_bounds_the_push_on_the_table_and_does_not_wind_up() -> None:
    rig = Rig()
    m, d, g = rig.model, rig.data, rig.g
    rig.place([0.0, 0.0, 0.03, 1.0, 0.0, 0.0, 0.0], 0.04)  # pads' lower edges 2 cm above the table
    force = np.zeros(6)
    table, gripper_geoms = m.geom("table").id, set(g.geom_ids.tolist())
    worst = {"lead": 0.0, "push": 0.0}

    def watch() -> None:
        worst["lead"] = max(worst["lead"], float(np.linalg.norm(d.mocap_pos[g.mocap_id] - d.qpos[:3])))
        push = 0.0
        for i, c in enumerate(d.contact[: d.ncon]):
            if table in c.geom and gripper_geoms & set(c.geom.tolist()):
                mujoco.mj_contactForce(m, d, i, force)
                push += force[0]
        worst["push"] = max(worst["push"], push)

    rig.run(1.5, [0.0, 0.0, -SPEED_MPS], aperture_m=0.04, each=watch)  # 15 cm down, 2 cm possible
    assert d.qpos[2] == pytest.approx(0.01, abs=1e-3)  # pads on the table
    assert worst["lead"] <= g.max_lead_m(SPEED_MPS) + 1e-9
    assert 5.0 < worst["push"] < 15.0  # measured: 12 N, the weld's spring times the 7 mm lead
    # Idle on the table, the lead shrinks to its 3 mm margin and so does the push (measured: 5.3 N).
    rig.run(0.3, aperture_m=0.04)
    worst["push"] = 0.0
    watch()
    assert worst["push"] < 7.0
    # No windup: as soon as the command turns upward, the hand rises.
    z0 = d.qpos[2]
    rig.run(0.15, [0.0, 0.0, SPEED_MPS], aperture_m=0.04)
    assert d.qpos[2] > z0 + 0.005
    assert rig.warnings() == {}


# --- the fingers ---------------------------------------------------------------------------------


def test_fingers_stay_symmetric_closing_on_nothing_while_the_hand_moves() -> None:
    rig = Rig()
    worst = [0.0]

    def watch() -> None:
        worst[0] = max(worst[0], rig.asymmetry_m())

    def zigzag(t: float) -> np.ndarray:  # full-speed reversals along the closing axis
        return np.array([0.25 if (t // 0.1) % 2 == 0 else -0.25, 0.0, 0.1])

    turn = quat_about([0, 1, 1], math.radians(60))
    rig.run(0.6, zigzag, quat=turn, aperture_m=0.0, each=watch)
    assert rig.g.aperture(rig.data) < 1e-3
    rig.run(0.4, zigzag, quat=IDENTITY_Q, aperture_m=0.095, each=watch)
    assert rig.g.aperture(rig.data) == pytest.approx(0.095, abs=1e-3)
    assert worst[0] < 0.5e-3  # measured: 0.007 mm
    assert rig.warnings() == {}


def test_fingers_stay_symmetric_closing_on_an_off_centre_box() -> None:
    spec = scene_spec()
    add_box(spec, (0.015, 0.0))  # 1.5 cm toward the right pad: it touches first
    rig = Rig(spec)
    rig.place([0.0, 0.0, BOX_HALF_M[2], 1.0, 0.0, 0.0, 0.0], 0.095)
    worst = [0.0]

    def watch() -> None:
        worst[0] = max(worst[0], rig.asymmetry_m())

    rig.run(0.6, aperture_m=2 * BOX_HALF_M[0] - 0.01, each=watch)
    assert worst[0] < 0.5e-3  # measured: 0.07 mm
    assert rig.g.aperture(rig.data) == pytest.approx(2 * BOX_HALF_M[0], abs=0.5e-3)
    # The pads pushed the box to the middle: it is centred between them.
    assert rig.data.body("box").xpos[0] == pytest.approx(rig.g.tcp_pose(rig.data)[0], abs=0.2e-3)


# --- the pinch carried along a curved path -------------------------------------------------------


def test_pinched_box_is_lifted_and_carried_along_a_curve_without_slip() -> None:
    spec = scene_spec()
    start = (0.1, -0.1)
    add_box(spec, start)
    rig = Rig(spec)
    m, d, g = rig.model, rig.data, rig.g
    assert m.body("box").mass[0] == pytest.approx(BOX_MASS_KG)
    rig.place([start[0], start[1], 0.12, 1.0, 0.0, 0.0, 0.0], 0.095)
    rig.run(0.3)  # the box settles on the table

    # Down to the box's mid-height (the pads' centre) and close: full grip, 10 N a pad.
    rig.run(0.95, [0.0, 0.0, -SPEED_MPS])
    rig.run(0.2)  # the TCP catches up with its target (the weld's 4 mm lag)
    assert g.tcp_pose(d)[2] == pytest.approx(BOX_HALF_M[2], abs=1e-3)
    grip = 2 * BOX_HALF_M[0] - shipped_spatial_hand().full_grip_offset_m
    rig.run(0.5, aperture_m=grip)
    assert g.aperture(d) == pytest.approx(2 * BOX_HALF_M[0], abs=0.5e-3)

    def box_in_tcp() -> np.ndarray:
        return se3.between(g.tcp_pose(d), np.concatenate([d.body("box").xpos, d.body("box").xquat]))

    ref = box_in_tcp()
    worst = {"slip": 0.0, "turn": 0.0}

    def watch() -> None:
        rel = box_in_tcp()
        worst["slip"] = max(worst["slip"], float(np.linalg.norm(rel[:3] - ref[:3])))
        worst["turn"] = max(worst["turn"], float(se3.quat_angle(rel[3:], ref[3:])))

    # Lift 5 cm, then 20 cm along a quarter circle of radius 12 cm rising 6.7 cm (a helix), at
    # 0.1 m/s, turning 30 degrees about z on the way.
    rig.run(0.5, [0.0, 0.0, SPEED_MPS], aperture_m=grip, each=watch)
    length, radius = 0.2, 0.12
    arc = math.pi * radius / 2
    rise = math.sqrt(length**2 - arc**2)
    duration = length / SPEED_MPS
    yaw_end = math.radians(30)
    for k in range(round(duration / CONTROL_DT_S)):
        s = (k + 0.5) * CONTROL_DT_S * SPEED_MPS  # arc length at mid-step
        phi = s / length * math.pi / 2
        v = SPEED_MPS * np.array([-math.sin(phi) * arc / length, math.cos(phi) * arc / length, rise / length])
        q = quat_about([0, 0, 1], yaw_end * (k + 1) / round(duration / CONTROL_DT_S))
        rig.run(CONTROL_DT_S, v, quat=q, aperture_m=grip, each=watch)
    rig.run(0.3, quat=q, aperture_m=grip, each=watch)

    end = g.tcp_pose(d)
    np.testing.assert_allclose(
        end[:3], [start[0] - radius, start[1] + radius, BOX_HALF_M[2] + 0.05 + rise], atol=2e-3
    )
    assert math.degrees(float(se3.quat_angle(end[3:], quat_about([0, 0, 1], yaw_end)))) < 1.0
    assert d.body("box").xpos[2] > 0.1  # carried, not dropped
    assert worst["slip"] < 2e-3  # measured: 0.2 mm
    assert math.degrees(worst["turn"]) < 2.0  # measured: 0.03 deg
    assert rig.warnings() == {}


# --- noslip on an incline ------------------------------------------------------------------------


def creep_on_incline_mps(condim: int, noslip_iterations: int | None) -> float:
    """Speed (m/s) of a 60 g box (friction 0.8 > tan 20 deg) on a 20 degree incline in the shipped
    scene, over 1 s after 0.5 s of settling; ``None`` keeps the scene's noslip setting."""
    spec = scene_spec()
    if noslip_iterations is not None:
        spec.option.noslip_iterations = noslip_iterations
    tilt = math.radians(20)
    q = [math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0]  # about y
    normal = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    # condim 1 on the incline: a contact takes the larger condim, so the box's decides.
    spec.worldbody.add_geom(
        name="incline",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.1, 0.1, 0.005],
        pos=[0.2, 0, 0.05],
        quat=q,
        condim=1,
    )
    body = spec.worldbody.add_body(name="box", pos=[0.2, 0.0, 0.05] + normal * 0.025, quat=q)
    body.add_freejoint()
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.02] * 3,
        mass=BOX_MASS_KG,
        condim=condim,
        friction=[0.8, 0.005, 1e-4],
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for _ in range(round(0.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert data.ncon > 0 and all(c.dim == condim for c in data.contact[: data.ncon])
    p0 = data.body("box").xpos.copy()
    for _ in range(round(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)
    return float(np.linalg.norm(data.body("box").xpos - p0))


@pytest.mark.parametrize("condim", [3, 4, 6])
def test_noslip_stops_creep_on_a_20_degree_incline(condim: int) -> None:
    """On the installed mujoco (4.1.0: noslip acts on condim 3, 4 and 6 alike)."""
    assert scene_spec().option.noslip_iterations > 0
    assert creep_on_incline_mps(condim, None) < 1e-6  # measured: 1e-4 mm/s (condim 3), 1e-8 (4, 6)
    assert creep_on_incline_mps(condim, 0) > 2e-5  # without noslip: 0.09 mm/s


# --- stepping cleanly ----------------------------------------------------------------------------


def test_random_commands_near_clutter_raise_no_warnings() -> None:
    spec = scene_spec()
    add_box(spec, (0.05, 0.05))
    rig = Rig(spec)
    rng = np.random.default_rng(1)
    for _ in range(15):  # 0.2 s each: 3 s of random speed, orientation and aperture, low down
        v = rng.uniform(-0.25, 0.25, 3) - [0.0, 0.0, 0.1]
        rig.run(0.2, list(v), quat=se3.quat_normalize(rng.normal(size=4)), aperture_m=rng.uniform(0.0, 0.095))
    assert rig.warnings() == {}
    assert np.all(np.isfinite(rig.data.qpos)) and np.all(np.isfinite(rig.data.qvel))


# --- the description read from the model ---------------------------------------------------------


def test_spatial_hand_is_the_mjcf_numbers() -> None:
    root = ET.parse(model_file(SPATIAL_GRIPPER)).getroot()
    hand = shipped_spatial_hand()
    assert hand is shipped_spatial_hand()  # cached

    def numbers(text: str | None) -> list[float]:
        assert text is not None
        return [float(v) for v in text.split()]

    pad = root.find(".//default[@class='pad']/geom")
    palm = root.find(".//geom[@name='palm']")
    act = root.find(".//position[@name='aperture']")
    assert pad is not None and palm is not None and act is not None
    assert list(hand.pad_half_size_m) == numbers(pad.get("size"))
    assert list(hand.palm_half_extents_m) == numbers(palm.get("size"))
    assert hand.palm_offset_m == numbers(palm.get("pos"))[2]
    assert list(hand.aperture_range_m) == numbers(act.get("ctrlrange"))
    assert hand.aperture_kp_n_per_m == float(act.get("kp", "nan"))
    assert hand.aperture_force_limit_n == numbers(act.get("forcerange"))[1]
    custom = {n.get("name"): float(n.get("data", "nan")) for n in root.iter("numeric")}
    assert hand.max_speed_mps == custom["spatial_gripper/max_speed_mps"]
    assert hand.max_angular_speed_radps == custom["spatial_gripper/max_angular_speed_radps"]
    # What the brief fixes: aperture about 0.095 m, fingers 5.5 cm, 2 x 2 cm pads, 1 cm full-grip.
    assert hand.max_aperture_m == 0.095 and hand.min_aperture_m == 0.0
    assert hand.finger_length_m == pytest.approx(0.055)
    assert 2 * hand.pad_half_size_m[1] == pytest.approx(0.02) and 2 * hand.pad_half_size_m[
        2
    ] == pytest.approx(0.02)
    assert hand.full_grip_offset_m == pytest.approx(0.01)
    assert hand.reach_m == pytest.approx(math.hypot(0.06, 0.025, 0.075))  # the palm's far corner
    assert hand.clip_aperture(0.2) == 0.095 and hand.clip_aperture(-1.0) == 0.0
    # The gripper alone describes the same hand.
    assert SpatialHand.from_model(mujoco.MjModel.from_xml_path(str(model_file(SPATIAL_GRIPPER)))) == hand


def _delete(kind: str, name: str) -> Callable[[mujoco.MjSpec], None]:
    def change(spec: mujoco.MjSpec) -> None:
        spec.delete(getattr(spec, kind)(name))

    return change


def _set(kind: str, name: str, attr: str, value: object) -> Callable[[mujoco.MjSpec], None]:
    def change(spec: mujoco.MjSpec) -> None:
        setattr(getattr(spec, kind)(name), attr, value)

    return change


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_delete("actuator", "aperture"), "actuator named 'aperture'"),
        (_delete("site", "tcp"), "site named 'tcp'"),
        (_delete("equality", "gripper_weld"), "equality named 'gripper_weld'"),
        (
            _delete("numeric", "spatial_gripper/max_speed_mps"),
            "numeric named 'spatial_gripper/max_speed_mps'",
        ),
        (_set("body", "gripper_target", "mocap", False), "must be a mocap body"),
        (_set("site", "tcp", "pos", [0.0, 0.0, 0.01]), "site 'tcp' must sit"),
        (_set("geom", "pad_left", "type", mujoco.mjtGeom.mjGEOM_SPHERE), "'pad_left' must be a box"),
        (_set("geom", "pad_right", "pos", [0.0, 0.0, 0.0]), "inner face"),
        (_set("geom", "palm", "pos", [0.01, 0.0, 0.06]), "'palm' must be an unrotated box"),
        (_set("geom", "palm", "pos", [0.0, 0.0, 0.02]), "palm's underside"),
        (_set("actuator", "aperture", "forcelimited", mujoco.mjtLimited.mjLIMITED_FALSE), "forcerange"),
        (_set("actuator", "aperture", "ctrlrange", [-0.01, 0.095]), "0 <= low < high"),
    ],
)
def test_bad_models_raise_scene_error_naming_the_problem(
    change: Callable[[mujoco.MjSpec], None], message: str
) -> None:
    spec = scene_spec()
    spec.delete(spec.key("home"))  # it would no longer fit the changed model
    change(spec)
    with pytest.raises(SceneError, match=message.replace("(", r"\(")):
        SpatialHand.from_model(spec.compile())


def test_spatial_hand_validates_its_fields() -> None:
    hand = shipped_spatial_hand()
    for changes in (
        {"pad_half_size_m": (0.0, 0.01, 0.01)},
        {"palm_half_extents_m": (0.06, 0.025)},
        {"aperture_range_m": (0.05, 0.02)},
        {"aperture_kp_n_per_m": math.nan},
        {"max_speed_mps": -0.1},
        {"reach_m": 0.01},
        {"aperture_actuator_id": 3},
    ):
        with pytest.raises(InvalidArgumentError):
            dataclasses.replace(hand, **changes)


def test_command_and_set_pose_reject_bad_input() -> None:
    rig = Rig()
    g, m, d = rig.g, rig.model, rig.data
    good: dict[str, Any] = {
        "velocity_world_mps": [0.0, 0.0, 0.0],
        "quat_target": IDENTITY_Q,
        "aperture_m": 0.05,
        "dt_s": 0.01,
    }
    for bad in (
        {"velocity_world_mps": [0.0, 0.0]},
        {"velocity_world_mps": [0.0, math.nan, 0.0]},
        {"quat_target": [0.0, 0.0, 0.0, 0.0]},
        {"dt_s": 0.0},
        {"aperture_m": math.inf},
    ):
        with pytest.raises(InvalidArgumentError):
            g.command(m, d, **{**good, **bad})
    with pytest.raises(InvalidArgumentError):
        g.set_pose(d, [0.0, 0.0, 0.3], 0.05)
    # Over-fast commands are capped at the hand's top speed; out-of-range apertures are clipped.
    before = d.mocap_pos[g.mocap_id].copy()
    g.command(m, d, **{**good, "velocity_world_mps": [10.0, 0.0, 0.0], "aperture_m": 1.0})
    assert d.mocap_pos[g.mocap_id][0] - before[0] == pytest.approx(g.max_speed_mps * 0.01)
    assert d.ctrl[g.aperture_actuator] == 0.095
