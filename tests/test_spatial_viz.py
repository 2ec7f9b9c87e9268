"""Videos and rerun recordings of one real spatial trial (development seed 1, bayes, the scripted
operator): the MP4 read back with imageio-ffmpeg, the .rrd with ``rerun.chunk.RrdReader``."""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import imageio_ffmpeg
import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun.chunk as rc

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.spatial_operators import SpatialScriptedOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.spatial_trial import run_spatial_trial
from mjassist.experiment.trial_log import TrialLog
from mjassist.viz.recording import TIMELINE
from mjassist.viz.spatial_recording import record_spatial_trial
from mjassist.viz.spatial_video import (
    SpatialTrialRenderer,
    TextPanel,
    camera_eye,
    key_label,
    render_spatial_trial,
    trial_camera,
    trial_extent_points,
)

W, H = 320, 240  # small frames keep the file's run time down (the defaults are 640x480)


@pytest.fixture(scope="module")
def log() -> TrialLog:
    setup = SpatialTrialSetup.prepare(1)  # a development seed
    return run_spatial_trial(setup, "bayes", SpatialScriptedOperator())


@pytest.fixture(scope="module")
def video(log: TrialLog, tmp_path_factory: pytest.TempPathFactory) -> list[np.ndarray]:
    path = render_spatial_trial(
        log, tmp_path_factory.mktemp("video") / "new" / "trial.mp4", width=W, height=H, shadows=False
    )
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert tuple(meta["size"]) == (W, H)
    assert meta["fps"] == pytest.approx(1.0 / log.dt_s, rel=1e-3)
    return [np.frombuffer(f, np.uint8).reshape(H, W, 3) for f in reader]


def close_step(log: TrialLog) -> int:
    return int(np.searchsorted(log.time_s, log.events_of("close")[0].time_s))


def project(cam: mujoco.MjvCamera, points: np.ndarray, fovy_deg: float, aspect: float) -> np.ndarray:
    """(k, 2) normalised image coordinates (x right, y up, both in [-1, 1] inside the frame)."""
    az, el = math.radians(cam.azimuth), math.radians(cam.elevation)
    f = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    v = np.asarray(points) - camera_eye(cam)
    t = math.tan(math.radians(fovy_deg) / 2)
    depth = v @ f
    assert np.all(depth > 0)
    return np.stack([(v @ np.cross(f, up)) / depth / (t * aspect), (v @ up) / depth / t], -1)


def pixel(xy: np.ndarray) -> np.ndarray:
    """Normalised image coordinates to (row, column) px of a W x H frame."""
    return np.array([(1 - xy[1]) * H / 2, (1 + xy[0]) * W / 2])


def test_video_has_one_frame_per_step_that_change_as_the_hand_moves(
    log: TrialLog, video: list[np.ndarray]
) -> None:
    assert len(log) > 50 and len(video) == len(log)
    assert len(log.events_of("success")) == 1  # the scripted operator reaches its grasp
    first, grasp = video[0].astype(int), video[close_step(log)].astype(int)
    assert first.std() > 20  # not a blank frame
    assert (np.abs(first - grasp).max(-1) > 40).mean() > 0.01


def test_hand_moves_in_the_image_where_the_camera_projects_it(log: TrialLog) -> None:
    """Bare replays (no overlays) of the start and the close differ where the hand was and went."""
    k = close_step(log)
    cam = trial_camera(log, width=W, height=H)
    fovy = float(log.scene.model.vis.global_.fovy)
    with SpatialTrialRenderer(log, width=W, height=H, camera=cam, overlays=False, shadows=False) as r:
        a, b = r.frame(0).astype(int), r.frame(k).astype(int)
    changed = np.argwhere(np.abs(a - b).max(-1) > 40)
    for step in (0, k):
        hand = log.tcp_pose[step, :3] + np.array([0.0, 0.0, 0.05])  # the palm, 5 cm above the TCP
        row_col = pixel(project(cam, hand[None], fovy, W / H)[0])
        assert np.min(np.linalg.norm(changed - row_col, axis=1)) < 0.05 * W, step


def test_camera_frames_clutter_hand_and_trajectories_below_the_panel(log: TrialLog) -> None:
    for width, height in ((W, H), (640, 480)):
        cam = trial_camera(log, width=width, height=height)
        xy = project(cam, trial_extent_points(log), float(log.scene.model.vis.global_.fovy), width / height)
        assert np.all(np.abs(xy) <= 1.0 + 1e-9)
        assert xy[:, 1].max() <= 1.0 - 2.0 * TextPanel.reserved(height) + 1e-9
        assert np.abs(xy).max() > 0.8  # and fills the frame
    with pytest.raises(InvalidArgumentError, match="no camera 'nope'"):
        SpatialTrialRenderer(log, width=W, height=H, camera="nope")
    with SpatialTrialRenderer(log, width=W, height=H, camera="overview", shadows=False) as r:
        assert r.frame(0).shape == (H, W, 3)  # the model's cameras can be named


def test_text_panel_follows_the_log(log: TrialLog) -> None:
    with SpatialTrialRenderer(log, width=W, height=H, shadows=False) as r:
        i = int(np.flatnonzero(log.selected >= 0)[0])
        k = int(log.selected[i])
        lines = r.text(i)
        assert lines[0].startswith(f"{log.mode}  t {log.time_s[i]:5.2f} s  keys {key_label(log.key[i])}")
        assert (
            f"selected {k}/{len(log.plan.bank)}  belief {log.belief[i, k]:.2f}  w {log.weight[i]:.2f}"
            in lines[1]
        )
        assert "close" in r.text(close_step(log))[-1]
        assert r.text(len(log) - 1)[-1].endswith("success")  # an outcome stays to the end
        bare = r.frame(0)
    with SpatialTrialRenderer(log, width=W, height=H, shadows=False, overlays=False) as r:
        assert np.abs(bare.astype(int) - r.frame(0)).max(-1).mean() > 1.0  # the overlays are drawn


@pytest.mark.parametrize(
    ("code", "text"), [(5, "none"), (25, "- down"), (16, "6+ right up"), (3, "3 toward-right"), (99, "?99")]
)
def test_key_label(code: int, text: str) -> None:
    assert key_label(code) == text


class Readback:
    """A ``.rrd`` file's chunks by entity path, static and temporal apart."""

    def __init__(self, path: Path) -> None:
        reader = rc.RrdReader(path)
        self.blueprints = reader.blueprints()
        self.static: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.temporal: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        for chunk in reader.stream().to_chunks():
            (self.static if chunk.is_static else self.temporal)[chunk.entity_path].append(
                chunk.to_record_batch()
            )

    def rows(self, entity: str, component: str) -> tuple[np.ndarray, list]:
        """(times s, values per row) of a temporal component, in time order."""
        batches = [b for b in self.temporal[entity] if component in b.schema.names]
        assert batches, f"no {component} at {entity}"
        ns = np.concatenate([b.column(TIMELINE).cast(pa.int64()).to_numpy() for b in batches])
        values = [v for b in batches for v in b.column(component).to_pylist()]
        order = np.argsort(ns, kind="stable")
        return ns[order] * 1e-9, [values[i] for i in order]


@pytest.fixture(scope="module")
def recording(log: TrialLog, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record_spatial_trial(log, tmp_path_factory.mktemp("rec") / "nested" / "trial.rrd")


def test_recording_holds_the_tcp_belief_and_scene_for_every_step(log: TrialLog, recording: Path) -> None:
    rec = Readback(recording)
    assert len(rec.blueprints) == 1
    m, names = len(log.plan.bank), [o.name for o in log.scene.objects]
    static = {"/trial", "/world/table", "/world/features/points", "/world/tcp_path"}
    static |= {f"/world/{kind}/{k}" for kind in ("candidates", "trajectories") for k in range(m)}
    static |= {f"/world/candidates/{k}/hand" for k in range(m)} | {f"/world/objects/{n}/mesh" for n in names}
    assert static <= set(rec.static)
    t, translation = rec.rows("/world/gripper", "Transform3D:translation")
    np.testing.assert_allclose(t, log.time_s, atol=1e-6)
    np.testing.assert_allclose(np.array(translation)[:, 0], log.tcp_pose[:, :3], atol=1e-6)
    _, quaternion = rec.rows("/world/gripper", "Transform3D:quaternion")
    np.testing.assert_allclose(np.array(quaternion)[:, 0][:, [3, 0, 1, 2]], log.tcp_pose[:, 3:], atol=1e-6)
    for k in range(m):
        t, belief = rec.rows(f"/intent/belief/{k}", "Scalars:scalars")
        np.testing.assert_allclose(t, log.time_s, atol=1e-6)
        np.testing.assert_allclose(np.ravel(belief), log.belief[:, k])
        assert len(rec.rows(f"/intent/cost/{k}", "Scalars:scalars")[1]) == len(log)
    for entity in ("/intent/selected", "/assist/weight", "/input/keys/direction", "/input/keys/vertical"):
        assert len(rec.rows(entity, "Scalars:scalars")[1]) == len(log), entity
    assert len(rec.rows("/world/gripper/hand", "Boxes3D:centers")[1]) == len(log)
    _, poses = rec.rows(f"/world/objects/{names[log.target_object]}", "Transform3D:translation")
    np.testing.assert_allclose(
        np.array(poses)[-len(log) :, 0], log.object_pose[:, log.target_object, :3], atol=1e-6
    )
    _, text = rec.rows("/events", "TextLog:text")
    assert [s.split(":")[0] for s in np.ravel(text)] == [e.kind for e in log.events]


def test_recording_verifies_with_the_rerun_cli(recording: Path) -> None:
    cli = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    done = subprocess.run([cli, "rrd", "verify", str(recording)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def one_line(excinfo: pytest.ExceptionInfo[BaseException]) -> str:
    text = str(excinfo.value)
    assert "\n" not in text and text
    return text


def test_bad_input_raises_one_line_errors(log: TrialLog, tmp_path: Path) -> None:
    planar = dataclasses.replace(log, tcp_pose=log.tcp_pose[:, :3])  # a planar-shaped log
    for call, suffix in ((render_spatial_trial, ".mp4"), (record_spatial_trial, ".rrd")):
        e: pytest.ExceptionInfo[Exception]
        with pytest.raises(InvalidArgumentError) as e:
            call(planar, tmp_path / f"t{suffix}")
        assert "spatial trial (tcp_pose (n, 7))" in one_line(e)
        with pytest.raises(InvalidTypeError) as e:
            call("log", tmp_path / f"t{suffix}")  # type: ignore[arg-type]
        one_line(e)
        blocker = tmp_path / "a_file"
        blocker.write_text("")
        with pytest.raises(InvalidArgumentError) as e:
            call(log, blocker / "sub" / f"t{suffix}")  # its folder cannot be made
        assert "is not a folder" in one_line(e)
    for kwargs, match in (
        ({"width": 321}, "width must be even"),
        ({"height": 241}, "height must be even"),
        ({"camera": 3}, "camera must be None"),
        ({"fps": 0}, "fps must be in"),
    ):
        with pytest.raises((InvalidArgumentError, InvalidTypeError)) as e:
            render_spatial_trial(log, tmp_path / "bad.mp4", **kwargs)  # type: ignore[arg-type]
        assert match in one_line(e)
    with pytest.raises(InvalidArgumentError) as e:
        render_spatial_trial(log, tmp_path / "t.avi")
    one_line(e)
    assert not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob("*.rrd"))  # nothing half-written
