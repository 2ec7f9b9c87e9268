"""Spatial scenes: procedural clutter on a table and users' free-joint files, settled in physics.

Physics outcomes over 100 seeds (settled, no deep penetration, no warnings, reproducible), the
rejection of bad arguments and bad files, and the settled scene written as MJCF and read back.
"""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjassist.errors import InvalidArgumentError, InvalidTypeError, SceneFileError
from mjassist.scene.checks import deepest_contact
from mjassist.scene.export import SETTLED_KEY, write_scene_mjcf
from mjassist.scene.physics import body_dofs, check_health
from mjassist.scene.spatial_objects import MAX_GRASP_WIDTH_M, SpatialShape
from mjassist.scene.spatial_scene import SpatialScene
from mjassist.scene.worlds import generate_scene, load_scene

N_SEEDS = 100
N_OBJECTS = 8


def _scene_facts(seed: int) -> dict[str, object]:
    """What the 100-seed test checks of one generated scene (run in a worker process)."""
    scene = SpatialScene.generate(seed, N_OBJECTS)
    data = scene.new_data()
    depth, _ = deepest_contact(scene.model, data, [o.body_id for o in scene.objects])
    dofs = body_dofs(scene.model, [o.body_id for o in scene.objects])
    mujoco.mj_step(scene.model, data, nstep=250)  # 0.5 s on from the settled state
    check_health(scene.model, data)  # raises on any MuJoCo warning
    return {
        "qpos": scene.qpos,
        "depth": depth,
        "speed": float(np.abs(data.qvel[dofs]).max()),
        "shapes": [o.shape.value for o in scene.objects],
        "widths": [_min_width(o.mesh_vertices) for o in scene.objects],
        "z": [float(o.pose[2]) for o in scene.objects],
    }


def _min_width(vertices: np.ndarray) -> float:
    """The narrowest width (m) of a mesh between two parallel planes, over 2000 directions
    (a Fibonacci sphere): the widest a pinch must open to hold it."""
    i = np.arange(2000) + 0.5
    z = 1.0 - 2.0 * i / 2000
    phi = np.pi * (1.0 + 5**0.5) * i
    r = np.sqrt(1.0 - z * z)
    directions = np.stack([r * np.cos(phi), r * np.sin(phi), z])
    proj = vertices @ directions
    return float((proj.max(0) - proj.min(0)).min())


@pytest.fixture(scope="module")
def hundred() -> list[dict[str, object]]:
    # Two forked workers: the 100 scenes take about 2 min serially on this 2-core machine.
    with multiprocessing.get_context("fork").Pool(2) as pool:
        return pool.map(_scene_facts, range(N_SEEDS))


def test_hundred_seeds_settle_without_penetration_or_warnings(hundred):
    speeds = np.array([f["speed"] for f in hundred])
    depths = np.array([f["depth"] for f in hundred])
    assert speeds.max() < 1e-3, f"seed {int(speeds.argmax())} moves at {speeds.max():.2e} m/s or rad/s"
    assert depths.max() <= 1e-3, f"seed {int(depths.argmax())} penetrates {depths.max() * 1e3:.2f} mm"
    assert min(min(f["z"]) for f in hundred) > 0.0  # every object still on the table


def test_hundred_seeds_draw_every_shape_in_a_graspable_size(hundred):
    shapes = {s for f in hundred for s in f["shapes"]}
    assert shapes == {k.value for k in SpatialShape if k is not SpatialShape.CUSTOM}
    widths = np.array([w for f in hundred for w in f["widths"]])
    assert widths.max() <= MAX_GRASP_WIDTH_M + 1e-9 and widths.min() > 0.01


def test_same_seed_same_scene_bit_for_bit_in_any_process(hundred):
    for seed in (0, 37, 99):
        again = SpatialScene.generate(seed, N_OBJECTS)  # this process; the fixture's were workers
        np.testing.assert_array_equal(again.qpos, hundred[seed]["qpos"])
    assert not np.array_equal(hundred[0]["qpos"], hundred[1]["qpos"])


def test_scene_layout_and_metadata():
    scene = generate_scene(5, 6, world="spatial")
    assert isinstance(scene, SpatialScene) and scene.world == "spatial"
    assert len(scene.objects) == 6 and scene.table_top_z_m == 0.0
    data = scene.new_data()
    np.testing.assert_allclose(scene.object_poses(data), [o.pose for o in scene.objects], atol=1e-12)
    # geom_object maps exactly each object's geoms; the table and gripper map to -1.
    for o in scene.objects:
        assert set(np.flatnonzero(scene.geom_object == o.id)) == set(o.geom_ids)
    assert scene.geom_object[scene.model.geom("table").id] == -1
    assert (scene.geom_object[scene.gripper.geom_ids] == -1).all()
    # The gripper waits at its home pose above everything.
    tcp = scene.gripper.tcp_pose(data)
    np.testing.assert_allclose(tcp[:3], [0.0, 0.0, 0.3], atol=1e-3)
    top = max(float((o.mesh_vertices @ _rot(o.pose[3:]).T + o.pose[:3])[:, 2].max()) for o in scene.objects)
    assert top < 0.2


def _rot(quat: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    return R.reshape(3, 3)


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"seed": -1}, InvalidArgumentError, "seed must be >= 0"),
        ({"seed": 1.5}, InvalidTypeError, "seed must be an integer"),
        ({"seed": True}, InvalidTypeError, "seed must be an integer"),
        ({"seed": 0, "n_objects": 0}, InvalidArgumentError, "between 1 and 12"),
        ({"seed": 0, "n_objects": 13}, InvalidArgumentError, "between 1 and 12"),
        ({"seed": 0, "world": "moon"}, InvalidArgumentError, "['planar', 'spatial']"),
    ],
)
def test_bad_arguments_name_the_limit(kwargs, error, words):
    with pytest.raises(error, match=None) as info:
        generate_scene(**{"world": "spatial", **kwargs})
    assert words in str(info.value)


USER_SCENE = """<mujoco>
  <worldbody>
    <body name="block" pos="0.05 0.02 0.03"><freejoint/><geom type="box" size="0.02 0.02 0.03"/></body>
    <body name="ball" pos="-0.08 0.0 0.025"><freejoint/><geom type="sphere" size="0.025"/></body>
    <body name="mug" pos="0.0 -0.1 0.04"><freejoint/>
      <geom type="cylinder" size="0.03 0.04"/>
      <body pos="0.04 0 0"><geom type="box" size="0.01 0.005 0.02"/></body>
    </body>
  </worldbody>
</mujoco>
"""


def test_user_scene_settles_and_keeps_its_objects(tmp_path: Path):
    path = tmp_path / "objects.xml"
    path.write_text(USER_SCENE)
    scene = load_scene(path, world="spatial")
    assert [o.name for o in scene.objects] == ["user/block", "user/ball", "user/mug"]
    shapes = [o.shape for o in scene.objects]
    assert shapes == [SpatialShape.BOX, SpatialShape.SPHERE, SpatialShape.CUSTOM]
    np.testing.assert_allclose(scene.objects[0].pose[:3], [0.05, 0.02, 0.03], atol=2e-3)
    np.testing.assert_allclose(scene.objects[1].pose[2], 0.025, atol=2e-3)
    assert len(scene.objects[2].geom_ids) == 2  # the handle on its child body belongs to the mug


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("<mujoco><worldbody><body><geom", "does not parse"),
        ("<mujoco><worldbody/></mujoco>", "no bodies"),
        (
            '<mujoco><worldbody><body name="a" pos="0 0 0.02"><joint type="slide" axis="1 0 0"/>'
            '<geom type="sphere" size="0.02"/></body></worldbody></mujoco>',
            "exactly one free joint",
        ),
        (
            '<mujoco><worldbody><body name="a" pos="0 0 nan"><freejoint/>'
            '<geom type="sphere" size="0.02"/></body></worldbody></mujoco>',
            "nan",
        ),
        (
            '<mujoco><worldbody><body name="a" pos="0 0 0.02"><freejoint/><geom type="sphere" size="0.02"/>'
            '</body><body name="b" pos="0.01 0 0.02"><freejoint/><geom type="sphere" size="0.02"/>'
            "</body></worldbody></mujoco>",
            "overlap by",
        ),
        (
            '<mujoco><worldbody><body name="a" pos="0 0 0.02"><freejoint/><geom type="sphere" size="0.02"/>'
            '<body><joint type="hinge"/><geom type="box" size="0.01 0.01 0.01"/></body>'
            "</body></worldbody></mujoco>",
            "has joints",
        ),
    ],
)
def test_bad_user_files_raise_one_line(tmp_path: Path, text: str, words: str):
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(SceneFileError) as info:
        SpatialScene.from_mjcf(path)
    message = str(info.value)
    assert words in message.lower() and "\n" not in message and str(path) in message


def test_missing_user_file(tmp_path: Path):
    with pytest.raises(SceneFileError, match="does not exist"):
        SpatialScene.from_mjcf(tmp_path / "none.xml")


@pytest.mark.parametrize("world", ["planar", "spatial"])
def test_settled_scene_round_trips_as_mjcf(tmp_path: Path, world: str):
    scene = generate_scene(4, 5, world=world)
    path = write_scene_mjcf(scene, tmp_path / "scene.xml")
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(SETTLED_KEY).id)
    np.testing.assert_array_equal(data.qpos, scene.qpos)  # written in full precision
    np.testing.assert_array_equal(data.ctrl, scene.ctrl)
    assert model.ngeom == scene.model.ngeom and model.nmesh == scene.model.nmesh
    # Settled in the file too: half a second on, nothing has moved more than a few micrometres.
    mujoco.mj_step(model, data, nstep=250)
    check_health(model, data)
    ids = [model.body(o.name).id for o in scene.objects]
    assert np.abs(data.qvel[body_dofs(model, ids)]).max() < 1e-3
    np.testing.assert_allclose(data.qpos, scene.qpos, atol=1e-4)


def test_ground_truth_features_lie_on_the_objects_with_outward_normals():
    from mjassist.scene.spatial_truth import mesh_features

    scene = generate_scene(3, 8, world="spatial")
    f = mesh_features(scene, spacing_m=0.004)
    assert set(f.object_id.tolist()) == set(range(len(scene.objects)))
    for obj in scene.objects:
        mine = f.object_id == obj.id
        centre = obj.pose[:3]
        # convex objects: every outward normal points away from the centre of mass
        assert np.all(((f.points[mine] - centre) * f.normals[mine]).sum(1) > 0.0)
        if obj.shape is SpatialShape.SPHERE:
            radius = np.linalg.norm(f.points[mine] - centre, axis=1)
            np.testing.assert_allclose(radius, obj.size[0], rtol=0.02)
            np.testing.assert_allclose(f.curvatures[mine], 1.0 / obj.size[0])
        if obj.shape is SpatialShape.BOX:
            np.testing.assert_array_equal(f.curvatures[mine], 0.0)
    np.testing.assert_allclose(np.linalg.norm(f.normals, axis=1), 1.0, atol=1e-9)
