"""What ``mjassist scene`` writes in both worlds (PNG, scene.xml, features.npz, .rrd), read back,
and the one-line refusal of commands the spatial world does not support yet."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import matplotlib.image
import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun.chunk as rc

from mjassist.cli import main
from mjassist.errors import DataFileError
from mjassist.perception.features import SurfaceFeatures
from mjassist.perception.features_file import load_features, save_features
from mjassist.perception.sense import sense
from mjassist.perception.surface3d import SpatialFeatures
from mjassist.scene.export import SETTLED_KEY
from mjassist.scene.worlds import generate_scene
from mjassist.viz.scene_recording import record_scene


@pytest.fixture(scope="module")
def spatial_scene():
    return generate_scene(2, 5, world="spatial")


@pytest.fixture(scope="module")
def spatial_features(spatial_scene):
    return sense(spatial_scene)


def test_spatial_sensing_sees_every_object_and_never_the_table(spatial_scene, spatial_features):
    f = spatial_features
    assert isinstance(f, SpatialFeatures) and len(f) > 500
    assert set(f.object_id.tolist()) == set(range(len(spatial_scene.objects)))
    assert f.points[:, 2].min() > spatial_scene.table_top_z_m  # the support is segmented out


@pytest.mark.parametrize("world", ["planar", "spatial"])
def test_features_file_round_trips(tmp_path: Path, world: str, spatial_scene, spatial_features):
    features = spatial_features if world == "spatial" else sense(generate_scene(2, 5))
    path = save_features(tmp_path / "features.npz", features)
    back = load_features(path)
    assert type(back) is type(features)
    fields = (
        ("points", "normals", "curvatures", "frames", "k1_directions", "umbilic", "camera_id", "object_id")
        if isinstance(features, SpatialFeatures)
        else ("points", "theta", "curvature", "viewpoint", "object_id")
    )
    for name in fields:
        np.testing.assert_array_equal(getattr(back, name), getattr(features, name), err_msg=name)


def test_corrupt_or_foreign_features_file_is_refused(tmp_path: Path, spatial_features):
    bad = tmp_path / "features.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(DataFileError, match=r"features\.npz"):
        load_features(bad)
    path = save_features(tmp_path / "ok.npz", spatial_features)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["frames"] = arrays["frames"][:, :3]  # a planar-shaped frame in a spatial file
    np.savez(tmp_path / "mixed.npz", **arrays)
    with pytest.raises(DataFileError, match="'frames' has shape"):
        load_features(tmp_path / "mixed.npz")


class Readback:
    """A ``.rrd`` file's chunks by entity path, static and temporal apart."""

    def __init__(self, path: Path) -> None:
        self.static: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.temporal: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        for chunk in rc.RrdReader(path).stream().to_chunks():
            (self.static if chunk.is_static else self.temporal)[chunk.entity_path].append(
                chunk.to_record_batch()
            )

    def column(self, entity: str, component: str, *, static: bool) -> list:
        """A static component's value, or a temporal one's values row by row."""
        batches = (self.static if static else self.temporal)[entity]
        rows = [v for b in batches if component in b.schema.names for v in b.column(component).to_pylist()]
        assert rows, f"no {component} at {entity}"
        return rows[-1] if static else rows


def test_spatial_scene_recording_holds_meshes_poses_and_features(tmp_path, spatial_scene, spatial_features):
    path = record_scene(spatial_scene, tmp_path / "scene.rrd", features=spatial_features)
    rec = Readback(path)
    assert {"/world/table", "/world/features/points", "/world/features/normals"} <= set(rec.static)
    points = rec.column("/world/features/points", "Points3D:positions", static=True)
    np.testing.assert_allclose(np.array(points), spatial_features.points, atol=1e-6)  # float32
    for obj in spatial_scene.objects:
        vertices = rec.column(f"/world/objects/{obj.name}/mesh", "Mesh3D:vertex_positions", static=True)
        np.testing.assert_allclose(np.array(vertices), obj.mesh_vertices, atol=1e-6)
        t = rec.column(f"/world/objects/{obj.name}", "Transform3D:translation", static=False)
        q = rec.column(f"/world/objects/{obj.name}", "Transform3D:quaternion", static=False)
        np.testing.assert_allclose(t[0][0], obj.pose[:3], atol=1e-6)
        np.testing.assert_allclose(np.array(q[0][0])[[3, 0, 1, 2]], obj.pose[3:], atol=1e-6)  # xyzw


def test_planar_scene_recording_uses_the_same_hierarchy(tmp_path: Path):
    scene = generate_scene(2, 4)
    rec = Readback(record_scene(scene, tmp_path / "scene.rrd", features=sense(scene)))
    want = {"/world/floor", "/world/features/points", "/world/features/normals"}
    want |= {f"/world/objects/{o.name}" for o in scene.objects}
    assert want <= set(rec.static)


@pytest.mark.parametrize("world", ["planar", "spatial"])
def test_scene_command_writes_image_mjcf_features_and_recording(tmp_path: Path, capsys, world: str):
    out = tmp_path / world / "scene.png"
    argv = ["scene", "--world", world, "--seed", "3", "--objects", "4", "--width", "160", "--height", "120"]
    assert main([*argv, "--out", str(out), "--rerun", str(tmp_path / world / "scene.rrd")]) == 0
    assert "features.npz" in capsys.readouterr().out
    rgb = matplotlib.image.imread(out)
    assert rgb.shape[:2] == (120, 160) and rgb[..., :3].std() > 0.05  # a picture, not a blank
    model = mujoco.MjModel.from_xml_path(str(out.with_name("scene.xml")))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(SETTLED_KEY).id)
    scene = generate_scene(3, 4, world=world)
    np.testing.assert_array_equal(data.qpos, scene.qpos)
    features = load_features(out.with_name("features.npz"))
    assert isinstance(features, SpatialFeatures if world == "spatial" else SurfaceFeatures)
    assert (tmp_path / world / "scene.rrd").stat().st_size > 0


def test_sweep_is_not_spatial_yet_and_refuses_in_one_line(capsys, tmp_path: Path):
    argv = ["sweep", "--world", "spatial", "--out", str(tmp_path / "x"), "--param", "pull=0,1"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "not supported yet" in err and "--world planar" in err
    assert not (tmp_path / "x").exists()  # refused before anything was written


def test_spatial_trial_command_writes_its_report_video_and_recording(capsys, tmp_path: Path):
    out = tmp_path / "trial"
    argv = ["trial", "--world", "spatial", "--seed", "1", "--operator", "scripted", "--out", str(out)]
    assert main([*argv, "--video", "--rerun", "--width", "160", "--height", "120"]) == 0
    line = capsys.readouterr().out.strip()
    assert "bayes trial by scripted" in line and "succeeded" in line
    report = json.loads((out / "trial.json").read_text())
    assert len(report["intended_pose"]) == 7 and report["metrics"]["success"]
    assert (out / "trial.mp4").stat().st_size > 0 and (out / "trial.rrd").stat().st_size > 0
