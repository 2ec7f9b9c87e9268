"""Every shipped MJCF model compiles and steps cleanly (after mujoco_menagerie's model_test).

A file under models/ counts as a complete model when its <mujoco> root has a <worldbody>; files
without one are include fragments (assets, defaults) and are only checked through the models that
include them.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from importlib.resources import as_file, files
from pathlib import Path

import mujoco
import numpy as np
import pytest

SIM_SECONDS = 1.0
# Every MuJoCo warning kind (the enum's last member, mjNWARNING, is the count, not a warning).
WARNINGS = [w for name, w in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"]


@contextmanager
def model_file(name: str) -> Iterator[Path]:
    """A real filesystem path to a file shipped in mjassist.models (includes resolve beside it)."""
    with as_file(files("mjassist.models") / name) as path:
        yield Path(path)


def model_names() -> list[str]:
    """Complete models as paths under mjassist.models: one folder per model, as in menagerie."""
    names = []
    for folder in files("mjassist.models").iterdir():
        if not folder.is_dir() or folder.name in ("demos", "__pycache__"):
            continue
        for resource in folder.iterdir():
            if not resource.name.endswith(".xml"):
                continue
            root = ET.fromstring(resource.read_text())
            if root.tag == "mujoco" and root.find("worldbody") is not None:
                names.append(f"{folder.name}/{resource.name}")
    return sorted(names)


def load_model(name: str) -> mujoco.MjModel:
    with model_file(name) as path:
        return mujoco.MjModel.from_xml_path(str(path))


def warnings_raised(data: mujoco.MjData) -> dict[str, int]:
    return {w.name: data.warning[int(w)].number for w in WARNINGS if data.warning[int(w)].number}


def test_the_shipped_models_are_found() -> None:
    assert {"planar_gripper/gripper.xml", "planar_gripper/scene.xml"} <= set(model_names())


@pytest.mark.parametrize("name", model_names())
def test_model_steps_under_random_controls_without_warnings(name: str) -> None:
    model = load_model(name)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    low, high = model.actuator_ctrlrange.T
    assert np.all(model.actuator_ctrllimited), "every actuator needs a ctrlrange"
    # From the default configuration and from every keyframe.
    for key in [None, *range(model.nkey)]:
        if key is None:
            mujoco.mj_resetData(model, data)
        else:
            mujoco.mj_resetDataKeyframe(model, data, key)
        for _ in range(math.ceil(SIM_SECONDS / model.opt.timestep)):
            data.ctrl[:] = rng.uniform(low, high)
            mujoco.mj_step(model, data)
        assert warnings_raised(data) == {}, f"{name}, keyframe {key}"
        assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


def test_gripper_interface_names_and_order() -> None:
    model = load_model("planar_gripper/gripper.xml")
    assert model.nq == 5 and model.nu == 4
    joints = [model.joint(i).name for i in range(model.njnt)]
    assert joints == ["gripper_x", "gripper_z", "gripper_theta", "finger_left", "finger_right"]
    actuators = [model.actuator(i).name for i in range(model.nu)]
    assert actuators == ["vx", "vz", "theta", "aperture"]
    assert model.tendon("aperture").id == 0
    assert model.site("tcp").bodyid[0] == model.body("gripper").id
    np.testing.assert_allclose(model.jnt_range[model.joint("gripper_x").id], [-0.5, 0.5])
    np.testing.assert_allclose(model.jnt_range[model.joint("gripper_z").id], [0.0, 0.6])
    np.testing.assert_allclose(model.jnt_range[model.joint("finger_left").id], [0.009, 0.06])
    np.testing.assert_allclose(model.actuator("aperture").ctrlrange, [0.018, 0.12])
    np.testing.assert_allclose(model.opt.gravity, [0.0, 0.0, -9.81])
    assert np.all(model.body_gravcomp[1:] == 1.0)


def test_scene_has_floor_camera_scanners_and_home_key() -> None:
    model = load_model("planar_gripper/scene.xml")
    data = mujoco.MjData(model)
    floor = model.geom("floor")
    assert floor.type[0] == mujoco.mjtGeom.mjGEOM_PLANE and floor.group[0] == 1
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    assert data.geom("floor").xpos[2] == 0.0
    np.testing.assert_allclose(data.site("tcp").xpos, [0.0, 0.0, 0.3])
    np.testing.assert_allclose(data.ten_length[model.tendon("aperture").id], 0.10)
    np.testing.assert_allclose(data.ctrl, [0.0, 0.0, 0.0, 0.10])
    expected = {
        "scanner_top": [0.0, 0.0, 0.6],
        "scanner_left": [-0.45, 0.0, 0.3],
        "scanner_right": [0.45, 0.0, 0.3],
        "scanner_low_left": [-0.5, 0.0, 0.12],
        "scanner_low_right": [0.5, 0.0, 0.12],
        "scanner_high_left": [-0.25, 0.0, 0.5],
        "scanner_high_right": [0.25, 0.0, 0.5],
    }
    for name, pos in expected.items():
        np.testing.assert_allclose(data.site(name).xpos, pos)
        assert model.site(name).group[0] == 4
    assert model.vis.global_.offwidth == 1280 and model.vis.global_.offheight == 960


def test_front_camera_sees_the_working_region() -> None:
    """Corners of x in [-0.35, 0.35], z in [0, 0.45] project inside a 4:3 frame (pinhole model)."""
    model = load_model("planar_gripper/scene.xml")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = model.camera("front")
    pos = data.cam("front").xpos
    R = data.cam("front").xmat.reshape(3, 3)  # columns: camera x (right), y (up), z (backwards)
    tan_half_v = math.tan(math.radians(cam.fovy[0]) / 2)
    tan_half_h = tan_half_v * 4 / 3
    for x in (-0.35, 0.35):
        for z in (0.0, 0.45):
            p_cam = R.T @ (np.array([x, 0.0, z]) - pos)
            depth = -p_cam[2]
            assert depth > 0
            assert abs(p_cam[0] / depth) < tan_half_h and abs(p_cam[1] / depth) < tan_half_v


def test_scene_spec_accepts_added_planar_objects() -> None:
    """Scene code adds bodies to the loaded spec; MuJoCo 4 pads the short `home` key with qpos0."""
    with model_file("planar_gripper/scene.xml") as path:
        spec = mujoco.MjSpec.from_file(str(path))
    for i in range(3):
        body = spec.worldbody.add_body(name=f"box{i}", pos=[-0.2 + 0.2 * i, 0.0, 0.03])
        body.add_joint(name=f"box{i}_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        body.add_joint(name=f"box{i}_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        body.add_joint(name=f"box{i}_theta", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0], ref=0.1)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025, 0.02, 0.03], density=500)
    model = spec.compile()
    assert model.nq == 5 + 9
    key = model.key("home").id
    np.testing.assert_allclose(model.key_qpos[key, :5], [0.0, 0.3, 0.0, 0.05, 0.05])
    np.testing.assert_allclose(model.key_qpos[key, 5:], model.qpos0[5:])
    assert model.qpos0[7] == pytest.approx(0.1)  # a padded entry is the joint's ref, not zero

    # A key longer than the model is still an error: scene code must rebuild it on removal.
    spec.keys[0].qpos = np.zeros(model.nq + 1)
    with pytest.raises(ValueError, match="invalid qpos size"):
        spec.compile()
