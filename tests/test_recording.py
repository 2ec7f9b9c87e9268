"""Rerun recordings of a trial: written without a viewer, read back with ``rerun.chunk.RrdReader``."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun.chunk as rc
from synthetic_log import synthetic_log

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.viz.recording import ARROW_S, TIMELINE, TrialRecording, record_trial, replay_object_poses
from mjassist.viz.render import gripper_outline

H, W = 6, 8  # tiny synthetic frames


def frames_for(n: int) -> np.ndarray:
    """(n, H, W, 3) uint8, frame i filled with i."""
    return np.broadcast_to((np.arange(n) % 256).astype(np.uint8)[:, None, None, None], (n, H, W, 3)).copy()


class Readback:
    """A ``.rrd`` file's chunks by entity path, static and temporal apart."""

    def __init__(self, path: Path) -> None:
        reader = rc.RrdReader(path)
        self.recordings, self.blueprints = reader.recordings(), reader.blueprints()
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

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        t, values = self.rows(entity, "Scalars:scalars")
        assert all(len(v) == 1 for v in values)
        return t, np.array([v[0] for v in values])

    def static_value(self, entity: str, component: str) -> list:
        batch = next(b for b in self.static[entity] if component in b.schema.names)
        return batch.column(component)[0].as_py()


@pytest.fixture(scope="module")
def log():
    return synthetic_log()


@pytest.fixture(scope="module")
def recorded(log, tmp_path_factory) -> Readback:
    path = record_trial(log, tmp_path_factory.mktemp("rec") / "nested" / "trial.rrd")
    assert path.is_file() and path.stat().st_size > 0
    return Readback(path)


def test_entity_paths(log, recorded):
    m = len(log.plan.bank)
    assert m == log.costs.shape[1] > 1
    static = {"/trial", "/world/floor", "/world/features/points", "/world/features/normals"}
    static |= {f"/world/{kind}/{k}" for kind in ("candidates", "trajectories") for k in range(m)}
    temporal = {"/world/gripper/tcp", "/world/gripper/outline", "/world/input/user", "/world/input/command"}
    temporal |= {f"/intent/{kind}/{k}" for kind in ("cost", "belief") for k in range(m)}
    temporal |= {"/intent/selected", "/assist/weight", "/events"}
    temporal |= {f"/world/objects/{o.name}" for o in log.scene.objects}
    assert static <= set(recorded.static)
    assert temporal <= set(recorded.temporal)
    assert not any(p.startswith("/camera") for p in [*recorded.static, *recorded.temporal])
    assert [r.application_id for r in recorded.recordings] == ["mjassist"]
    assert len(recorded.blueprints) == 1


def test_scalar_series_one_value_per_step(log, recorded):
    t, weight = recorded.scalars("/assist/weight")
    np.testing.assert_allclose(t, log.time_s, atol=1e-9)
    np.testing.assert_array_equal(weight, log.weight)
    t, selected = recorded.scalars("/intent/selected")
    np.testing.assert_allclose(t, log.time_s, atol=1e-9)
    np.testing.assert_array_equal(selected, log.selected)
    for k in range(log.costs.shape[1]):
        np.testing.assert_array_equal(recorded.scalars(f"/intent/cost/{k}")[1], log.costs[:, k])
        np.testing.assert_array_equal(recorded.scalars(f"/intent/belief/{k}")[1], log.belief[:, k])


def test_gripper_and_inputs_per_step(log, recorded):
    t, positions = recorded.rows("/world/gripper/tcp", "Points2D:positions")
    np.testing.assert_allclose(t, log.time_s, atol=1e-9)
    xy = np.array([p[0] for p in positions])
    np.testing.assert_allclose(xy, log.tcp_pose[:, :2] * [1.0, -1.0], atol=1e-6)  # z up: logged as -z
    _, outlines = recorded.rows("/world/gripper/outline", "LineStrips2D:strips")
    i = len(log) // 2
    want = gripper_outline(log.tcp_pose[i], log.aperture_m[i])
    assert len(outlines) == len(log) and len(outlines[i]) == len(want)
    for got, strip in zip(outlines[i], want, strict=True):
        np.testing.assert_allclose(np.array(got), strip * [1.0, -1.0], atol=1e-6)
    _, vectors = recorded.rows("/world/input/command", "Arrows2D:vectors")
    np.testing.assert_allclose(
        np.array([v[0] for v in vectors]), ARROW_S * log.command[:, :2] * [1.0, -1.0], atol=1e-6
    )
    _, origins = recorded.rows("/world/input/user", "Arrows2D:origins")
    np.testing.assert_allclose(np.array([o[0] for o in origins]), xy, atol=1e-6)


def test_events_text_log(log, recorded):
    t, text = recorded.rows("/events", "TextLog:text")
    assert len(text) == len(log.events)
    np.testing.assert_allclose(t, [e.time_s for e in log.events], atol=1e-9)
    joined = " ".join(s for row in text for s in row)
    for kind in {e.kind for e in log.events}:
        assert kind in joined


def test_static_geometry(log, recorded):
    bank = log.plan.bank
    assert len(recorded.static_value("/world/features/points", "Points2D:positions")) == len(log.features)
    for k in range(len(bank)):
        strip = np.array(recorded.static_value(f"/world/trajectories/{k}", "LineStrips2D:strips")[0])
        np.testing.assert_allclose(strip, bank.states[k, : bank.lengths[k], :2] * [1, -1], atol=1e-6)
    label = recorded.static_value(f"/world/candidates/{log.intended}", "LineStrips2D:labels")
    assert "intended" in label[0]
    target = log.scene.objects[log.target_object].name
    assert recorded.static_value(f"/world/objects/{target}", "LineStrips2D:labels") == ["target"]


def test_objects_logged_when_they_move(log, tmp_path):
    obj = log.scene.objects[1]
    z_adr = log.scene.model.jnt_qposadr[log.scene.model.body_jntadr[obj.body_id] + 1]  # slide z
    qpos = log.qpos.copy()
    lift = np.clip(np.arange(len(log)) - 60, 0, 20) * 1e-3  # lifted 1 mm a step over steps 61..80
    qpos[:, z_adr] += lift
    moved = dataclasses.replace(log, qpos=qpos)
    poses = replay_object_poses(moved)
    np.testing.assert_allclose(poses[:, 1, 1] - poses[0, 1, 1], lift, atol=1e-9)
    back = Readback(record_trial(moved, tmp_path / "moved.rrd"))
    t, strips = back.rows(f"/world/objects/{obj.name}", "LineStrips2D:strips")
    np.testing.assert_allclose(t, log.time_s[[0, *range(61, 81)]], atol=1e-9)
    closed = np.array(strips[-1][0])
    want = obj.outline_world(poses[-1, 1])
    np.testing.assert_allclose(closed, np.vstack([want, want[:1]]) * [1, -1], atol=1e-6)
    assert len(back.rows(f"/world/objects/{log.scene.objects[0].name}", "LineStrips2D:strips")[1]) == 1


def test_frames_logged_as_images(log, tmp_path):
    n = len(log)
    back = Readback(record_trial(log, tmp_path / "frames.rrd", frames=iter(frames_for(n))))
    t, buffers = back.rows("/camera/frame", "Image:buffer")
    np.testing.assert_allclose(t, log.time_s, atol=1e-9)
    assert len(buffers) == n
    assert [len(b[0]) for b in buffers] == [H * W * 3] * n
    assert buffers[7][0][:3] == [7, 7, 7]
    _, formats = back.rows("/camera/frame", "Image:format")
    assert (formats[0][0]["width"], formats[0][0]["height"]) == (W, H)


def test_context_manager(log, tmp_path):
    with TrialRecording(tmp_path / "cm.rrd", application_id="study") as rec:
        rec.log_trial(log)
    rec.close()  # idempotent
    back = Readback(tmp_path / "cm.rrd")
    assert [r.application_id for r in back.recordings] == ["study"]
    assert len(back.scalars("/assist/weight")[1]) == len(log)


@pytest.mark.parametrize("path", ["trial.mp4", "trial", "trial.rrd.tmp"])
def test_bad_path_raises(log, tmp_path, path):
    with pytest.raises(InvalidArgumentError, match=r"\.rrd"):
        record_trial(log, tmp_path / path)
    assert not list(tmp_path.iterdir())


def test_bad_arguments_raise(log, tmp_path):
    with pytest.raises(InvalidTypeError, match="path"):
        record_trial(log, 3)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="TrialLog"):
        record_trial("log", tmp_path / "x.rrd")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="application_id"):
        record_trial(log, tmp_path / "x.rrd", application_id="")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda n: frames_for(n - 1), r"one image per step \(110\); got 109"),
        (lambda n: list(frames_for(n + 1)), "got 111"),
        (lambda n: frames_for(n)[..., :2], r"\(110, H, W, 3\) uint8"),
        (lambda n: frames_for(n).astype(np.float32), "uint8"),
        (lambda n: 7, "iterable"),
    ],
)
def test_bad_frames_raise_before_writing(log, tmp_path, make, match):
    with pytest.raises((InvalidArgumentError, InvalidTypeError), match=match):
        record_trial(log, tmp_path / "x.rrd", frames=make(len(log)))
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "frames, match",
    [
        (lambda n: (f for f in frames_for(n - 3)), "got 107"),
        (lambda n: (f for f in frames_for(n + 1)), "got more"),
        (lambda n: (f if i != 5 else f[:3] for i, f in enumerate(frames_for(n))), r"frames\[5\] must be"),
        (lambda n: (f[..., 0] for f in frames_for(n)), r"frames\[0\] must be \(H, W, 3\) uint8"),
    ],
)
def test_bad_streamed_frames_remove_the_file(log, tmp_path, frames, match):
    with pytest.raises(InvalidArgumentError, match=match):
        record_trial(log, tmp_path / "x.rrd", frames=frames(len(log)))
    assert not (tmp_path / "x.rrd").exists()


def test_rerun_cli_verifies_the_file(log, tmp_path):
    cli = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if cli is None:
        pytest.skip("the rerun CLI is not installed")
    path = record_trial(log, tmp_path / "v.rrd", frames=frames_for(len(log)))
    done = subprocess.run([cli, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
