"""Procedural clutter and users' scenes: settling, planarity, penetration, determinism, errors."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import USER_SCENE, generated, hexagon_vertices

import mjassist as mja

SEEDS = range(50)


def planar_errors(scene: mja.Scene, data: mujoco.MjData) -> float:
    """Largest off-plane position or rotation of any object body."""
    worst = 0.0
    for o in scene.objects:
        R = data.xmat[o.body_id].reshape(3, 3)
        worst = max(worst, abs(data.xpos[o.body_id][1]), float(np.abs(R[:, 1] - [0, 1, 0]).max()))
    return worst


@pytest.mark.parametrize("seed", SEEDS)
def test_every_seed_settles_planar_without_penetration(seed: int) -> None:
    scene = generated(seed)
    assert len(scene.objects) == 8
    data = scene.new_data()
    # At rest: another half second of physics leaves every object dof still.
    mujoco.mj_step(scene.model, data, nstep=int(0.5 / scene.model.opt.timestep))
    obj_dofs = np.flatnonzero(np.isin(scene.model.dof_bodyid, [o.body_id for o in scene.objects]))
    assert np.abs(data.qvel[obj_dofs]).max() < 1e-3
    moved = np.abs(scene.object_poses(data) - np.array([o.pose for o in scene.objects]))
    assert moved[:, :2].max() < 1e-3  # m
    assert planar_errors(scene, data) < 1e-6
    depths = [-c.dist for c in data.contact[: data.ncon]]
    assert max(depths, default=0.0) < 1e-3
    for i in range(int(mujoco.mjtWarning.mjNWARNING)):
        assert data.warning[i].number == 0


def test_same_seed_gives_identical_scene_and_different_seeds_differ() -> None:
    a = mja.Scene.generate(7, 6)
    b = mja.Scene.generate(7, 6)
    assert np.array_equal(a.qpos, b.qpos)
    assert [o.shape for o in a.objects] == [o.shape for o in b.objects]
    c = mja.Scene.generate(8, 6)
    assert a.qpos.shape != c.qpos.shape or not np.array_equal(a.qpos, c.qpos)


def test_clutter_has_all_shapes_and_contact_between_objects() -> None:
    shapes, touching = set(), 0
    for seed in range(10):
        scene = generated(seed)
        shapes |= {o.shape for o in scene.objects}
        data = scene.new_data()
        pairs = {
            tuple(sorted((int(scene.geom_object[c.geom1]), int(scene.geom_object[c.geom2]))))
            for c in data.contact[: data.ncon]
        }
        touching += sum(1 for p in pairs if min(p) >= 0)  # object-object contacts: touching or stacked
        heights = [o.pose[1] - (o.outline_body[:, 1].min()) for o in scene.objects]
        assert min(heights) >= -1e-3  # nothing sunk into the floor
    assert shapes == {mja.ShapeKind.BOX, mja.ShapeKind.DISC, mja.ShapeKind.POLYGON}
    assert touching >= 10


def test_stacks_exist_somewhere() -> None:
    stacked = 0
    for seed in range(10):
        scene = generated(seed)
        for o in scene.objects:
            bottom = (o.outline_world()[:, 1]).min()
            stacked += bottom > 5e-3  # resting on another object, not the floor
    assert stacked >= 5


def test_metadata_matches_geometry() -> None:
    scene = generated(0)
    for o in scene.objects:
        assert o.outline_body.shape[1] == 2
        if o.shape is mja.ShapeKind.BOX:
            np.testing.assert_allclose(np.abs(o.outline_body).max(0), o.size, atol=1e-9)
        elif o.shape is mja.ShapeKind.DISC:
            np.testing.assert_allclose(np.linalg.norm(o.outline_body, axis=1), o.size[0], atol=1e-9)
    np.testing.assert_allclose(
        scene.object_poses(scene.new_data()), [o.pose for o in scene.objects], atol=1e-9
    )


@pytest.mark.parametrize(
    ("seed", "n", "error", "match"),
    [
        (0, 0, mja.InvalidArgumentError, "between 1 and 12"),
        (0, -3, mja.InvalidArgumentError, "between 1 and 12"),
        (0, 13, mja.InvalidArgumentError, "between 1 and 12"),
        (0, 2.5, mja.InvalidTypeError, "integer"),
        (1.5, 4, mja.InvalidTypeError, "seed must be an integer"),
        ("3", 4, mja.InvalidTypeError, "seed must be an integer"),
        (True, 4, mja.InvalidTypeError, "seed must be an integer"),
        (-1, 4, mja.InvalidArgumentError, "seed must be >= 0"),
    ],
)
def test_bad_arguments_raise_clear_errors(seed, n, error, match) -> None:
    with pytest.raises(error, match=match):
        mja.Scene.generate(seed, n)


def test_numpy_integers_are_accepted() -> None:
    scene = mja.Scene.generate(np.int64(2), np.int32(3))
    assert len(scene.objects) == 3 and scene.seed == 2


def test_user_scene_loads_settles_and_classifies(user_scene_file) -> None:
    scene = mja.Scene.from_mjcf(user_scene_file)
    kinds = [o.shape for o in scene.objects]
    assert kinds == [mja.ShapeKind.BOX, mja.ShapeKind.DISC, mja.ShapeKind.POLYGON]
    assert [o.name for o in scene.objects] == ["user/block", "user/wheel", "user/nut"]
    block, wheel, nut = scene.objects
    np.testing.assert_allclose(block.size, [0.03, 0.04])
    np.testing.assert_allclose(wheel.size, [0.03])
    # Resting on the floor: the block's centre at its half height, the wheel's at its radius.
    assert block.pose[1] == pytest.approx(0.04, abs=1e-3)
    assert wheel.pose[1] == pytest.approx(0.03, abs=1e-3)
    assert nut.outline_world()[:, 1].min() == pytest.approx(0.0, abs=1e-3)
    assert scene.gripper.tcp_pose(scene.new_data())[1] == pytest.approx(0.3, abs=1e-3)


def _write(tmp_path, text: str):
    path = tmp_path / "bad.xml"
    path.write_text(text)
    return path


def test_user_scene_errors_name_the_problem(tmp_path) -> None:
    with pytest.raises(mja.SceneFileError, match="does not exist"):
        mja.Scene.from_mjcf(tmp_path / "missing.xml")
    with pytest.raises(mja.SceneFileError, match="does not parse"):
        mja.Scene.from_mjcf(_write(tmp_path, "<mujoco><worldbody><body>"))
    free = (
        "<mujoco><worldbody><body name='f' pos='0 0 .1'><freejoint/><geom size='.02'/>"
        "</body></worldbody></mujoco>"
    )
    with pytest.raises(mja.SceneFileError, match=r"'f' is not planar-constrained.*slide-x"):
        mja.Scene.from_mjcf(_write(tmp_path, free))
    two = USER_SCENE.format(hexagon=hexagon_vertices()).replace('<joint type="hinge" axis="0 -1 0"/>', "", 1)
    with pytest.raises(mja.SceneFileError, match="'block' is not planar"):
        mja.Scene.from_mjcf(_write(tmp_path, two))
    off = USER_SCENE.format(hexagon=hexagon_vertices()).replace('pos="-0.15 0 0.04"', 'pos="-0.15 0.1 0.04"')
    with pytest.raises(mja.SceneFileError, match="plane y = 0"):
        mja.Scene.from_mjcf(_write(tmp_path, off))
    with pytest.raises(mja.SceneFileError, match="no bodies"):
        mja.Scene.from_mjcf(_write(tmp_path, "<mujoco><worldbody/></mujoco>"))
    assert issubclass(mja.SceneFileError, ValueError) and issubclass(mja.SceneFileError, mja.MjassistError)
