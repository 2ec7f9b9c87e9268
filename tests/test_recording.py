"""Rerun recordings of a trial: written without a viewer, read back with ``rerun.chunk.RrdReader``."""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import signal
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pyarrow as pa
import pytest
import rerun.chunk as rc
from synthetic_log import synthetic_log

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.metrics import metrics
from mjassist.experiment.strict import strict_metrics
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.viz.recording import (
    ARROW_S,
    TIMELINE,
    TrialRecording,
    planar_key_label,
    record_trial,
    replay_object_poses,
)
from mjassist.viz.render import gripper_outline
from mjassist.viz.video import render_trial

EVERY = 4  # the test video shows every 4th step, at 160x120, to keep it fast


class Readback:
    """A ``.rrd`` file's chunks by entity path, static and temporal apart, and its blueprint's views."""

    def __init__(self, path: Path) -> None:
        reader = rc.RrdReader(path)
        self.recordings, self.blueprints = reader.recordings(), reader.blueprints()
        self.static: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.temporal: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        for chunk in reader.stream().to_chunks():
            (self.static if chunk.is_static else self.temporal)[chunk.entity_path].append(
                chunk.to_record_batch()
            )
        self.views: dict[str, str] = {}  # space origin -> view class
        for chunk in reader.stream(store=self.blueprints[0]).to_chunks():
            batch = chunk.to_record_batch()
            if "ViewBlueprint:space_origin" in batch.schema.names:
                origin = batch.column("ViewBlueprint:space_origin")[0].as_py()[0]
                self.views[origin] = batch.column("ViewBlueprint:class_identifier")[0].as_py()[0]

    def rows(self, entity: str, component: str) -> tuple[np.ndarray, list]:
        """(times s, values per row) of a temporal component, in time order."""
        ns, values = self.rows_ns(entity, component)
        return ns * 1e-9, values

    def rows_ns(self, entity: str, component: str) -> tuple[np.ndarray, list]:
        batches = [b for b in self.temporal[entity] if component in b.schema.names]
        assert batches, f"no {component} at {entity}"
        ns = np.concatenate([b.column(TIMELINE).cast(pa.int64()).to_numpy() for b in batches])
        values = [v for b in batches for v in b.column(component).to_pylist()]
        order = np.argsort(ns, kind="stable")
        return ns[order], [values[i] for i in order]

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        t, values = self.rows(entity, "Scalars:scalars")
        assert all(len(v) == 1 for v in values)
        return t, np.array([v[0] for v in values])

    def static_value(self, entity: str, component: str) -> list:
        batch = next(b for b in self.static[entity] if component in b.schema.names)
        return batch.column(component)[0].as_py()

    def name(self) -> str:
        return self.static_value("/__properties", "RecordingInfo:name")[0]


@pytest.fixture(scope="module")
def log() -> TrialLog:
    return synthetic_log()


@pytest.fixture(scope="module")
def recorded(log: TrialLog, tmp_path_factory: pytest.TempPathFactory) -> Readback:
    path = record_trial(log, tmp_path_factory.mktemp("rec") / "nested" / "trial.rrd")
    assert path.is_file() and path.stat().st_size > 0
    return Readback(path)


@pytest.fixture(scope="module")
def video(log: TrialLog, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic trial's MP4, every 4th step in real time (render_trial's default fps)."""
    path = tmp_path_factory.mktemp("video") / "trial.mp4"
    return render_trial(log, path, width=160, height=120, every=EVERY, shadows=False)


def toggled(log: TrialLog) -> TrialLog:
    """``log`` with phases, a mid-trial toggle to manual and back, varied keys and the viewer's events."""
    n = len(log)
    phases = np.array(["reach"] * 60 + ["grip"] * 20 + ["lift"] * 20 + ["hold"] * (n - 100), "<U5")
    modes = np.array(["greedy"] * 30 + ["manual"] * 20 + ["greedy"] * (n - 50), "<U9")
    keys = np.array([5, 8, 9, 6, 3, 2, 1, 4, 7, 5] * (n // 10 + 1))[:n]
    dt = log.dt_s
    events = (
        Event(5 * dt, "engage"),
        Event(10 * dt, "switch", "-1 -> 0"),
        Event(20 * dt, "switch", "0 -> 3"),
        Event(30 * dt, "assist_off"),
        Event(50 * dt, "assist_on", "greedy"),
        Event(90 * dt, "abandoned", "restart"),
    )
    return dataclasses.replace(log, step_phase=phases, step_mode=modes, key=keys, events=events)


def test_entity_paths(log: TrialLog, recorded: Readback) -> None:
    m = len(log.plan.bank)
    assert m == log.costs.shape[1] > 1
    static = {"/trial", "/world/floor", "/world/features/points", "/world/features/normals"}
    static |= {f"/world/{kind}/{k}" for kind in ("candidates", "trajectories") for k in range(m)}
    temporal = {"/world/gripper/tcp", "/world/gripper/outline", "/world/input/user", "/world/input/command"}
    temporal |= {f"/intent/{kind}/{k}" for kind in ("cost", "belief") for k in range(m)}
    temporal |= {"/intent/selected", "/assist/weight", "/events", "/step"}
    temporal |= {f"/world/objects/{o.name}" for o in log.scene.objects}
    assert static <= set(recorded.static)
    assert temporal <= set(recorded.temporal)
    assert not any(p.startswith(("/video", "/camera")) for p in [*recorded.static, *recorded.temporal])
    assert [r.application_id for r in recorded.recordings] == ["mjassist"]
    assert len(recorded.blueprints) == 1
    assert recorded.views["/world"] == "2D" and "/video" not in recorded.views
    assert recorded.views["/step"] == "Dataframe" and recorded.views["/trial"] == "TextDocument"
    target = log.scene.objects[log.target_object].name
    assert recorded.name() == f"greedy / scripted / target {target}: success"


def test_scalar_series_one_value_per_step(log: TrialLog, recorded: Readback) -> None:
    t, weight = recorded.scalars("/assist/weight")
    np.testing.assert_allclose(t, log.time_s, atol=1e-9)
    np.testing.assert_array_equal(weight, log.weight)
    t, selected = recorded.scalars("/intent/selected")
    np.testing.assert_allclose(t, log.time_s, atol=1e-9)
    np.testing.assert_array_equal(selected, log.selected)
    for k in range(log.costs.shape[1]):
        np.testing.assert_array_equal(recorded.scalars(f"/intent/cost/{k}")[1], log.costs[:, k])
        np.testing.assert_array_equal(recorded.scalars(f"/intent/belief/{k}")[1], log.belief[:, k])


def test_gripper_and_inputs_per_step(log: TrialLog, recorded: Readback) -> None:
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


def test_events_text_log(log: TrialLog, recorded: Readback) -> None:
    t, text = recorded.rows("/events", "TextLog:text")
    assert len(text) == len(log.events)
    np.testing.assert_allclose(t, [e.time_s for e in log.events], atol=1e-9)
    assert text[-1] == ["success: synthetic"]
    assert "/events/phase" not in recorded.temporal  # the synthetic log has no phases


def test_static_geometry_and_numbered_candidates(log: TrialLog, recorded: Readback) -> None:
    bank = log.plan.bank
    assert len(recorded.static_value("/world/features/points", "Points2D:positions")) == len(log.features)
    for k in range(len(bank)):
        strip = np.array(recorded.static_value(f"/world/trajectories/{k}", "LineStrips2D:strips")[0])
        np.testing.assert_allclose(strip, bank.states[k, : bank.lengths[k], :2] * [1, -1], atol=1e-6)
        label = recorded.static_value(f"/world/candidates/{k}", "LineStrips2D:labels")
        assert label == ([f"{k} intended"] if k == log.intended else [str(k)])
        assert recorded.static_value(f"/world/candidates/{k}", "LineStrips2D:show_labels") == [True]
    radius = [
        recorded.static_value(f"/world/candidates/{k}", "LineStrips2D:radii")[0] for k in range(len(bank))
    ]
    assert radius[log.intended] == min(radius)  # ui points are negative: the intended one is thickest
    assert sorted(radius).count(radius[log.intended]) == 1
    target = log.scene.objects[log.target_object].name
    assert recorded.static_value(f"/world/objects/{target}", "LineStrips2D:labels") == ["target"]


def test_objects_logged_when_they_move(log: TrialLog, tmp_path: Path) -> None:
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


def test_video_asset_and_one_frame_reference_per_frame(log: TrialLog, video: Path, tmp_path: Path) -> None:
    back = Readback(record_trial(log, tmp_path / "video.rrd", video=video))
    assert back.static_value("/video", "AssetVideo:blob") == [list(video.read_bytes())]
    assert back.static_value("/video", "AssetVideo:media_type") == ["video/mp4"]
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert n_frames == math.ceil(len(log) / EVERY) == 28
    ns, stamps = back.rows_ns("/video", "VideoFrameReference:timestamp")
    frame_ns = np.arange(n_frames) * round(EVERY * log.dt_s * 1e9)  # real time: frame j at step 4 j
    np.testing.assert_array_equal([s[0] for s in stamps], frame_ns)
    np.testing.assert_allclose(ns * 1e-9, log.time_s[::EVERY], atol=1e-9)  # on the steps' sim_time
    step_ns, _ = back.rows_ns("/assist/weight", "Scalars:scalars")
    assert set(ns) <= set(step_ns)  # the same timestamps as the steps they show, to the ns
    assert back.views["/video"] == "2D" and back.views["/world"] == "2D"
    assert not any(p.startswith("/camera") for p in [*back.static, *back.temporal])
    plain = record_trial(log, tmp_path / "plain.rrd")
    added = (tmp_path / "video.rrd").stat().st_size - plain.stat().st_size
    # The MP4 itself and a few bytes a frame reference, not decoded frames (1.6 MB here); the
    # references' share is fixed, so the bound is not a multiple of an MP4 that may be small.
    assert added < video.stat().st_size + 32 * 1024


def test_rewriting_with_the_video_replaces_the_file(log: TrialLog, video: Path, tmp_path: Path) -> None:
    path = record_trial(log, tmp_path / "trial.rrd")
    first = Readback(path)
    assert "/video" not in first.static
    record_trial(log, path, video=video)
    second = Readback(path)
    assert len(second.recordings) == 1 and "/video" in second.static
    assert len(second.scalars("/assist/weight")[1]) == len(log)  # not appended to the first file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial.rrd"]  # no temporary file left


def test_metrics_document_and_outcome(log: TrialLog, recorded: Readback, tmp_path: Path) -> None:
    m = metrics(log)
    document = recorded.static_value("/trial", "TextDocument:text")[0]
    assert document.startswith("# Outcome: success\n")
    assert f"| `position_error_mm` | {m.position_error_mm:.4g} |" in document
    assert f"| `key_presses` | {m.key_presses} |" in document
    assert "Strict metrics" in document and "Not available: the trial log has object poses" in document
    assert recorded.static_value("/trial", "TextDocument:media_type") == ["text/markdown"]
    assert recorded.static_value("/trial", "outcome") == ["success"]
    assert recorded.static_value("/trial", "position_error_mm") == [m.position_error_mm]
    # with every object's pose the strict metrics are there too; and an abandoned trial says why
    poses = replay_object_poses(log)
    judged = dataclasses.replace(toggled(log), object_pose=poses)
    strict = strict_metrics(judged)
    back = Readback(record_trial(judged, tmp_path / "judged.rrd"))
    document = back.static_value("/trial", "TextDocument:text")[0]
    assert document.startswith("# Outcome: abandoned (restart)\n")
    assert f"| `max_displacement_mm` | {strict.max_displacement_mm:.4g} |" in document
    assert back.static_value("/trial", "outcome") == ["abandoned"]
    assert back.static_value("/trial", "strict_grasp_success") == [strict.grasp_success]
    assert back.static_value("/trial", "strict_held_s") == [strict.held_s]
    assert back.name().endswith(": abandoned")


def test_per_step_phase_mode_and_key(log: TrialLog, tmp_path: Path) -> None:
    trial = toggled(log)
    back = Readback(record_trial(trial, tmp_path / "steps.rrd"))
    for component, want in (
        ("phase", trial.phases),
        ("mode", trial.modes),
        ("key", [planar_key_label(k) for k in trial.key]),
        ("key_code", trial.key),
    ):
        t, values = back.rows("/step", component)
        np.testing.assert_allclose(t, trial.time_s, atol=1e-9)
        assert [v[0] for v in values] == list(want), component
    _, keys = back.rows("/step", "key")
    assert [k[0] for k in keys[:10]] == [
        "none", "8 up", "9 up-right", "6 right", "3 down-right",
        "2 down", "1 down-left", "4 left", "7 up-left", "none",
    ]  # fmt: skip
    t, text = back.rows("/events/phase", "TextLog:text")
    np.testing.assert_allclose(t, trial.time_s[[0, 60, 80, 100]], atol=1e-9)
    assert [s[0] for s in text] == [
        "phase: reach",
        "phase: reach -> grip",
        "phase: grip -> lift",
        "phase: lift -> hold",
    ]
    assert back.rows("/events/phase", "TextLog:level")[1] == [["DEBUG"]] * 4


def test_events_carry_details_and_levels(log: TrialLog, tmp_path: Path) -> None:
    trial = toggled(log)
    back = Readback(record_trial(trial, tmp_path / "events.rrd"))
    t, text = back.rows("/events", "TextLog:text")
    _, level = back.rows("/events", "TextLog:level")
    np.testing.assert_allclose(t, [e.time_s for e in trial.events], atol=1e-9)
    assert [(s[0], v[0]) for s, v in zip(text, level, strict=True)] == [
        ("engage", "DEBUG"),
        ("switch: from none to 0", "INFO"),
        ("switch: from 0 to 3", "INFO"),
        ("assist_off", "INFO"),
        ("assist_on: greedy", "INFO"),
        ("abandoned: restart", "WARN"),
    ]


@pytest.mark.parametrize("error", [RuntimeError("disk on fire"), KeyboardInterrupt()])
def test_a_write_that_fails_midway_leaves_the_old_file_whole(
    log: TrialLog, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: BaseException
) -> None:
    path = record_trial(log, tmp_path / "trial.rrd")
    before = path.read_bytes()

    def fail(
        self: TrialRecording, log: TrialLog
    ) -> None:  # after the document, the scene and the objects were logged
        raise error

    monkeypatch.setattr(TrialRecording, "_log_steps", fail)
    with pytest.raises(type(error)):
        record_trial(toggled(log), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial.rrd"]
    with pytest.raises(type(error)), TrialRecording(tmp_path / "new.rrd") as rec:
        rec.log_trial(log)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial.rrd"]  # nothing half-written


def test_a_killed_write_leaves_the_old_file_whole(log: TrialLog, tmp_path: Path) -> None:
    path = record_trial(log, tmp_path / "trial.rrd")
    before = path.read_bytes()
    script = (
        "import os, signal, sys\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from synthetic_log import synthetic_log\n"
        "from mjassist.viz.recording import TrialRecording, record_trial\n"
        "def die(self, log):\n"
        "    self.stream.flush()  # what was logged so far is in the temporary file\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
        "TrialRecording._log_steps = die\n"
        f"record_trial(synthetic_log(), {str(path)!r})\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == -signal.SIGKILL, done.stderr
    assert path.read_bytes() == before
    (partial,) = (p for p in tmp_path.iterdir() if p != path)  # the killed write's temporary file
    assert partial.name.startswith(".trial-") and partial.stat().st_size > 0


def test_context_manager(log: TrialLog, tmp_path: Path) -> None:
    with TrialRecording(tmp_path / "cm.rrd", application_id="study") as rec:
        assert not rec.path.exists()  # written beside it until closed
        rec.log_trial(log)
    rec.close()  # idempotent
    back = Readback(tmp_path / "cm.rrd")
    assert [r.application_id for r in back.recordings] == ["study"]
    assert len(back.scalars("/assist/weight")[1]) == len(log)
    rec = TrialRecording(tmp_path / "aborted.rrd")
    rec.log_trial(log)
    rec.abort()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cm.rrd"]


@pytest.mark.parametrize("path", ["trial.mp4", "trial", "trial.rrd.tmp"])
def test_bad_path_raises(log: TrialLog, tmp_path: Path, path: str) -> None:
    with pytest.raises(InvalidArgumentError, match=r"\.rrd"):
        record_trial(log, tmp_path / path)
    assert not list(tmp_path.iterdir())


def test_bad_arguments_raise(log: TrialLog, tmp_path: Path) -> None:
    with pytest.raises(InvalidTypeError, match="path"):
        record_trial(log, 3)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="TrialLog"):
        record_trial("log", tmp_path / "x.rrd")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="application_id"):
        record_trial(log, tmp_path / "x.rrd", application_id="")
    (tmp_path / "a_file").write_text("")
    with pytest.raises(InvalidArgumentError, match="is not a folder"):
        record_trial(log, tmp_path / "a_file" / "sub" / "x.rrd")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_bad_video_raises_before_writing(log: TrialLog, video: Path, tmp_path: Path) -> None:
    (tmp_path / "junk.mp4").write_bytes(b"not a video" * 10)
    wrong_speed = render_trial(log, tmp_path / "fast.mp4", width=160, height=120, every=EVERY, fps=100)
    shorter = dataclasses.replace(
        log, **{f: getattr(log, f)[:50] for f in ("time_s", "qpos", "tcp_pose", "aperture_m", "key")}
    )
    other = render_trial(shorter, tmp_path / "short.mp4", width=160, height=120, every=EVERY)
    cases = [
        (3, InvalidTypeError, "video must be None or the path"),
        (video.with_suffix(".avi"), InvalidArgumentError, r"must be an \.mp4 file"),
        (tmp_path / "missing.mp4", InvalidArgumentError, "does not exist"),
        (tmp_path / "junk.mp4", InvalidArgumentError, "is not a readable MP4"),
        (wrong_speed, InvalidArgumentError, r"does not show this trial's 110 steps of 0.04 s in real time"),
        (other, InvalidArgumentError, "does not show this trial's"),
    ]
    before = set(tmp_path.iterdir())
    for bad, error, match in cases:
        with pytest.raises(error, match=match) as e:
            record_trial(log, tmp_path / "x.rrd", video=bad)  # type: ignore[arg-type]
        assert "\n" not in str(e.value)
    assert set(tmp_path.iterdir()) == before


def test_rerun_cli_verifies_the_file(log: TrialLog, video: Path, tmp_path: Path) -> None:
    cli = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if cli is None:
        pytest.skip("the rerun CLI is not installed")
    path = record_trial(toggled(log), tmp_path / "v.rrd", video=video)
    done = subprocess.run([cli, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert oct(path.stat().st_mode & 0o777) == oct(0o666 & ~_umask())  # as any new file, not mkstemp's 0600


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
