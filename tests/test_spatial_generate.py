"""Spatial grasps from the demonstrated pinch (KDE) beside the antipodal baseline: candidates on
the demonstration's own box and on clutter, checked in physics, and the grasps command's files."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from mjassist.cli import main
from mjassist.geometry import se3
from mjassist.grasping.grasps import Method
from mjassist.grasping.spatial_contact_model import SpatialContactModel
from mjassist.grasping.spatial_demo import box_scene, load_spatial_demo
from mjassist.grasping.spatial_filters import (
    SpatialCollisionChecker,
    approach_tilt,
    symmetric_rotation_distance,
)
from mjassist.grasping.spatial_generate import generate_spatial_grasps, verify_set
from mjassist.perception.sense import spatial_point_cloud
from mjassist.perception.surface3d import estimate_spatial_features
from mjassist.scene.spatial_scene import SpatialScene


@pytest.fixture(scope="module")
def model() -> SpatialContactModel:
    return SpatialContactModel.from_demo("pinch")


@pytest.fixture(scope="module")
def clutter():
    scene = SpatialScene.generate(1, 10)
    cloud = spatial_point_cloud(scene)
    return scene, cloud, estimate_spatial_features(cloud)


def test_on_a_box_like_the_demonstrated_one_the_grasps_pinch_it_and_hold(model):
    demo = load_spatial_demo("pinch")
    half = np.asarray(demo.box_half_size_m)
    yaw = se3.quat_exp(np.array([0.0, 0.0, 0.6]))
    scene = box_scene(half, np.array([0.05, -0.03, half[2], *yaw]), source="test box")
    cloud = spatial_point_cloud(scene)
    grasps = generate_spatial_grasps(scene, estimate_spatial_features(cloud), model, cloud, seed=0)
    assert len(grasps) >= 5 and grasps.method is Method.KDE
    widths = 2.0 * half[:2]  # a pinch closes across the box's x or y faces (the demonstrated pinch)
    for c in grasps:
        assert np.min(np.abs(c.aperture_m - widths)) < 0.003 or c.aperture_m < 2.0 * half[2] + 0.003
        assert approach_tilt(c.approach_axis[None])[0] <= np.deg2rad(60.0) + 1e-9
    checked = verify_set(scene, dataclasses.replace(grasps, candidates=grasps.candidates[:3]))
    assert checked.candidates[0].verification.ok  # the first choice holds
    assert checked.verification_time_s > 0.0


def test_clutter_candidates_are_distinct_collision_free_and_reproducible(model, clutter):
    scene, cloud, features = clutter
    a = generate_spatial_grasps(scene, features, model, cloud, seed=3)
    b = generate_spatial_grasps(scene, features, model, cloud, seed=3)
    assert len(a) >= 20
    np.testing.assert_array_equal(a.poses, b.poses)
    checker = SpatialCollisionChecker(scene)
    assert not checker.collides(a.poses, np.array([c.open_aperture_m for c in a])).any()
    p = a.poses
    for i in range(len(p)):
        others = np.delete(np.arange(len(p)), i)
        close = np.linalg.norm(p[others, :3] - p[i, :3], axis=1) < 0.01
        assert not np.any(close & (symmetric_rotation_distance(p[others], p[i][None]) < np.deg2rad(15.0)))
    assert a.counts["kept"] == len(a) and a.counts["sampled"] > 0
    scores = [c.score for c in a]
    assert scores == sorted(scores, reverse=True) or len({round(s, 9) for s in scores}) < len(scores)


def test_grasps_command_writes_the_planar_schema_with_the_world(tmp_path: Path, capsys):
    out = tmp_path / "g"
    argv = ["grasps", "--world", "spatial", "--seed", "1", "--objects", "6", "--max-candidates", "5"]
    assert main([*argv, "--width", "320", "--height", "240", "--out", str(out)]) == 0
    assert "kde candidates" in capsys.readouterr().out
    report = json.loads((out / "candidates.json").read_text())
    assert report["world"] == "spatial" and report["method"] == "kde" and report["demo"] == "pinch"
    assert report["n_candidates"] == len(report["candidates"]) <= 5
    first = report["candidates"][0]
    assert set(first) >= {
        "rank",
        "position_m",
        "quaternion_wxyz",
        "aperture_m",
        "contacts",
        "score",
        "verification",
    }
    assert np.linalg.norm(first["quaternion_wxyz"]) == pytest.approx(1.0)
    assert first["verification"]["outcome"] in {
        "verified",
        "collision_on_approach",
        "no_contact",
        "slipped",
        "dropped",
        "unstable",
    }
    assert (out / "candidates.png").stat().st_size > 0


def test_grasps_command_refuses_an_unknown_spatial_demo(capsys, tmp_path: Path):
    assert main(["grasps", "--world", "spatial", "--demo", "wave", "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err.strip()
    assert "unknown spatial demonstration 'wave'" in err and "['pinch']" in err and "\n" not in err
