"""Behaviour of the planar gripper model (models/planar_gripper/gripper.xml inside its scene.xml)."""

from __future__ import annotations

import math
from importlib.resources import as_file, files

import mujoco
import numpy as np
import pytest

FINGERTIP_RADIUS = 0.008  # m
BOX_HALF_SIZE = np.array([0.025, 0.02, 0.03])  # m: 5 cm wide, 4 cm deep, 6 cm tall
BOX_DENSITY = 500.0  # kg/m^3


# --- helpers -------------------------------------------------------------------------------------


def scene_spec() -> mujoco.MjSpec:
    with as_file(files("mjassist.models") / "planar_gripper" / "scene.xml") as path:
        return mujoco.MjSpec.from_file(str(path))


def scene_at_home() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = scene_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return model, data


def scene_with_box() -> mujoco.MjModel:
    """The scene plus a planar box (slide x, slide z, hinge about -y) on the floor at x = 0."""
    spec = scene_spec()
    spec.delete(spec.key("home"))  # its qpos no longer matches; the tests set the state directly
    body = spec.worldbody.add_body(name="box", pos=[0.0, 0.0, BOX_HALF_SIZE[2]])
    body.add_joint(name="box_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    body.add_joint(name="box_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    body.add_joint(name="box_theta", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0])
    body.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=BOX_HALF_SIZE, density=BOX_DENSITY)
    return spec.compile()


def qadr(model: mujoco.MjModel, joint: str) -> int:
    return int(model.joint(joint).qposadr[0])


def vadr(model: mujoco.MjModel, joint: str) -> int:
    return int(model.joint(joint).dofadr[0])


def rot_about_minus_y(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def run_random_commands(seconds: float, seed: int, hold: float = 0.1):
    """Piecewise-constant random commands, uniform in ctrlrange; yields (model, data) each step."""
    model, data = scene_at_home()
    rng = np.random.default_rng(seed)
    low, high = model.actuator_ctrlrange.T
    steps_per_command = round(hold / model.opt.timestep)
    for i in range(round(seconds / model.opt.timestep)):
        if i % steps_per_command == 0:
            data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data)
        yield model, data


def box_in_tcp_frame(data: mujoco.MjData) -> np.ndarray:
    R_world_tcp = data.site("tcp").xmat.reshape(3, 3)
    return R_world_tcp.T @ (data.body("box").xpos - data.site("tcp").xpos)


def touching(model: mujoco.MjModel, data: mujoco.MjData, geom_a: str, geom_b: str) -> bool:
    pair = {model.geom(geom_a).id, model.geom(geom_b).id}
    return any({int(c.geom[0]), int(c.geom[1])} == pair for c in data.contact[: data.ncon])


# --- kinematics: the interface other code relies on ----------------------------------------------


def test_tcp_pose_is_qpos_and_fingertips_sit_at_plus_minus_q() -> None:
    model, data = scene_at_home()
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, z, theta = rng.uniform([-0.5, 0.0, -3.1], [0.5, 0.6, 3.1])
        q = rng.uniform(0.009, 0.06)
        data.qpos[[qadr(model, j) for j in ("gripper_x", "gripper_z", "gripper_theta")]] = [
            x,
            z,
            theta,
        ]
        data.qpos[[qadr(model, "finger_left"), qadr(model, "finger_right")]] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_tendon(model, data)
        R = rot_about_minus_y(theta)
        np.testing.assert_allclose(data.site("tcp").xpos, [x, 0.0, z], atol=1e-12)
        np.testing.assert_allclose(data.site("tcp").xmat.reshape(3, 3), R, atol=1e-12)
        np.testing.assert_allclose(data.body("gripper").xpos, [x, 0.0, z], atol=1e-12)
        closing_axis = R[:, 0]  # the TCP frame's x axis in the world
        tcp = data.site("tcp").xpos
        np.testing.assert_allclose(data.geom("fingertip_right").xpos, tcp + q * closing_axis, atol=1e-12)
        np.testing.assert_allclose(data.geom("fingertip_left").xpos, tcp - q * closing_axis, atol=1e-12)
        assert data.ten_length[model.tendon("aperture").id] == pytest.approx(2 * q, abs=1e-12)
        assert model.geom("fingertip_left").size[0] == FINGERTIP_RADIUS


def test_positive_theta_turns_counter_clockwise_seen_from_minus_y() -> None:
    model, data = scene_at_home()
    data.qpos[qadr(model, "gripper_theta")] = math.pi / 2
    mujoco.mj_kinematics(model, data)
    # At theta = 0 the fingers point down (-z); a quarter turn CCW (x right, z up) points them +x.
    palm_to_tcp = data.site("tcp").xpos - data.geom("palm").xpos
    np.testing.assert_allclose(palm_to_tcp / np.linalg.norm(palm_to_tcp), [1.0, 0.0, 0.0], atol=1e-12)


# --- dynamics ------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1])
def test_random_commands_keep_gripper_planar_and_fingers_symmetric(seed: int) -> None:
    worst_y, worst_axis, worst_asymmetry = 0.0, 0.0, 0.0
    for model, data in run_random_commands(2.0, seed):
        worst_y = max(worst_y, abs(data.site("tcp").xpos[1]))
        y_axis = data.site("tcp").xmat.reshape(3, 3)[:, 1]
        worst_axis = max(worst_axis, float(np.max(np.abs(y_axis - [0.0, 1.0, 0.0]))))
        q_left = data.qpos[qadr(model, "finger_left")]
        q_right = data.qpos[qadr(model, "finger_right")]
        worst_asymmetry = max(worst_asymmetry, abs(q_left - q_right))
    assert worst_y < 1e-6
    assert worst_axis < 1e-6
    assert worst_asymmetry < 0.5e-3
    assert np.all(np.isfinite(data.qpos))


def test_velocity_actuators_track_commanded_velocity() -> None:
    model, data = scene_at_home()
    data.ctrl[model.actuator("vx").id] = 0.1
    data.ctrl[model.actuator("vz").id] = -0.05
    for _ in range(round(0.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert data.qvel[vadr(model, "gripper_x")] == pytest.approx(0.1, rel=0.05)
    assert data.qvel[vadr(model, "gripper_z")] == pytest.approx(-0.05, rel=0.05)


def test_theta_and_aperture_settle_at_targets_without_overshoot() -> None:
    model, data = scene_at_home()
    theta_target, aperture_target = 0.6, 0.05
    data.ctrl[model.actuator("theta").id] = theta_target
    data.ctrl[model.actuator("aperture").id] = aperture_target
    theta_max, aperture_min = -math.inf, math.inf
    for _ in range(round(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        theta_max = max(theta_max, data.qpos[qadr(model, "gripper_theta")])
        aperture_min = min(aperture_min, data.ten_length[model.tendon("aperture").id])
    theta = data.qpos[qadr(model, "gripper_theta")]
    aperture = data.ten_length[model.tendon("aperture").id]
    assert abs(theta - theta_target) < math.radians(1.0)
    assert abs(aperture - aperture_target) < 1e-3
    # Overdamped servos: the step response does not overshoot (beyond a hair).
    assert theta_max - theta_target < math.radians(0.5)
    assert aperture_target - aperture_min < 0.2e-3
    # The hand did not drift while turning.
    np.testing.assert_allclose(data.site("tcp").xpos, [0.0, 0.0, 0.3], atol=1e-3)


def test_closed_gripper_lifts_box_without_slip() -> None:
    model = scene_with_box()
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    vz, aperture = model.actuator("vz").id, model.actuator("aperture").id
    z = qadr(model, "gripper_z")
    box_mass = model.body("box").mass[0]
    assert box_mass == pytest.approx(BOX_DENSITY * np.prod(2 * BOX_HALF_SIZE))

    def run(seconds: float, z_target: float | None = None) -> None:
        for _ in range(round(seconds / dt)):
            if z_target is not None:  # a P loop on height through the velocity actuator
                data.ctrl[vz] = np.clip(10.0 * (z_target - data.qpos[z]), -0.2, 0.2)
            mujoco.mj_step(model, data)

    # The open gripper starts 15 cm up, above the box; the box settles on the floor.
    data.qpos[z] = 0.15
    data.ctrl[aperture] = 0.10
    run(0.3)
    box_z_resting = data.body("box").xpos[2]
    assert box_z_resting == pytest.approx(BOX_HALF_SIZE[2], abs=0.5e-3)

    # Lower the TCP to the box's mid-height, around the box, and close past its width.
    z_grasp = BOX_HALF_SIZE[2]
    run(1.2, z_target=z_grasp)
    assert data.qpos[z] == pytest.approx(z_grasp, abs=1e-3)
    box_width = 2 * BOX_HALF_SIZE[0]
    data.ctrl[aperture] = box_width + 2 * FINGERTIP_RADIUS - 0.035  # 7 N of grip per finger
    run(0.5, z_target=z_grasp)
    assert data.ten_length[model.tendon("aperture").id] == pytest.approx(
        box_width + 2 * FINGERTIP_RADIUS, abs=1e-3
    )
    box_before = box_in_tcp_frame(data)
    tcp_z_before = data.qpos[z]

    # Lift 10 cm at 5 cm/s.
    data.ctrl[vz] = 0.05
    for _ in range(round(4.0 / dt)):
        mujoco.mj_step(model, data)
        if data.qpos[z] >= tcp_z_before + 0.10:
            break
    assert data.qpos[z] - tcp_z_before == pytest.approx(0.10, abs=1e-3)

    assert data.body("box").xpos[2] - box_z_resting == pytest.approx(0.10, abs=2e-3)
    slip = np.linalg.norm(box_in_tcp_frame(data) - box_before)
    assert slip < 2e-3
    assert touching(model, data, "fingertip_left", "box")
    assert touching(model, data, "fingertip_right", "box")
    assert not touching(model, data, "floor", "box")
