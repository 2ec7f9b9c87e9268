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
from mjassist.experiment.metrics import metrics
from mjassist.experiment.spatial_operators import SpatialScriptedOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.spatial_trial import run_spatial_trial
from mjassist.experiment.strict import strict_metrics
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.viz.recording import TIMELINE, event_level, event_text
from mjassist.viz.spatial_recording import record_spatial_trial
from mjassist.viz.spatial_video import (
    MARKER_BACK_M,
    SpatialTrialRenderer,
    TextPanel,
    camera_eye,
    drop_shadow,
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
        assert lines[0].startswith(f"{log.modes[i]}  t {log.time_s[i]:5.2f} s  keys {key_label(log.key[i])}")
        assert (
            f"selected {k}/{len(log.plan.bank)}  belief {log.belief[i, k]:.2f}  w {log.weight[i]:.2f}"
            in lines[1]
        )
        assert "close" in r.text(close_step(log))[-1]
        assert r.text(len(log) - 1)[-1].endswith("success")  # an outcome stays to the end
        bare = r.frame(0)
    with SpatialTrialRenderer(log, width=W, height=H, shadows=False, overlays=False) as r:
        assert np.abs(bare.astype(int) - r.frame(0)).max(-1).mean() > 1.0  # the overlays are drawn


def test_text_panel_shows_the_mode_of_each_step_and_the_events_with_their_details(log: TrialLog) -> None:
    n, t = len(log), log.time_s
    toggled = np.where(np.arange(n) < n // 2, "manual", log.mode).astype("<U9")
    added = (Event(t[n // 2], "assist_on", log.mode), Event(t[10], "switch", "3 -> 5"))
    events = tuple(sorted((*log.events, *added), key=lambda e: e.time_s))
    abandoned = (*[e for e in log.events if e.kind != "success"], Event(t[-1], "abandoned", "quit"))
    changed = dataclasses.replace(log, step_mode=toggled, events=events)
    with SpatialTrialRenderer(changed, width=W, height=H) as r:
        assert r.text(n // 2 - 1)[0].startswith("manual  t")
        assert r.text(n // 2)[0].startswith(f"{log.mode}  t")
        assert f"assist_on ({log.mode})" in r.text(n // 2)[-1] and "switch 3 -> 5" in r.text(11)[-1]
    with SpatialTrialRenderer(dataclasses.replace(log, events=abandoned), width=W, height=H) as r:
        assert r.text(n - 1)[-1].endswith("abandoned (quit)")


def marker_pixels(log: TrialLog, r: SpatialTrialRenderer) -> np.ndarray:
    """(m, 2) pixel (column, row) of the candidates' markers in ``r``'s last frame."""
    return r.renderer.project(np.array([g.pregrasp_pose(MARKER_BACK_M)[:3] for g in log.plan.bank.grasps]))


def test_candidates_carry_their_numbers_and_fade_once_the_hand_closed(log: TrialLog) -> None:
    m, k = len(log.plan.bank), close_step(log)
    never = dataclasses.replace(log, events=tuple(e for e in log.events if e.kind != "close"))
    with SpatialTrialRenderer(log, width=W, height=H) as r:
        before = r.frame(k - 1).astype(int)
        labels, xy = {label.text: label.box for label in r.renderer.labels}, marker_pixels(log, r)
        after = r.frame(k + 5).astype(int)
        kept = {label.text for label in r.renderer.labels}
    inside = [j for j in range(m) if 0 <= xy[j, 0] < W and 0 <= xy[j, 1] < H]
    assert len(inside) >= 3 and set(labels) == {str(j) for j in inside}
    for j in inside:  # beside its marker (moved up or down to clear the others)
        left, top, right, bottom = labels[str(j)]
        assert xy[j, 0] < left <= xy[j, 0] + 10 or right == W, j
        assert abs(0.5 * (top + bottom) - xy[j, 1]) <= 4.5 * (bottom - top), j
        assert np.abs(before[top:bottom, left:right] - 128).max() > 100, j  # something is drawn there
    assert kept == {str(log.selected[k + 5]), str(log.intended)} - {"-1"}
    with SpatialTrialRenderer(never, width=W, height=H) as r:
        unfaded = r.frame(k + 5).astype(int)
        assert len(r.renderer.labels) == len(inside)
    with SpatialTrialRenderer(log, width=W, height=H, overlays=False) as r:
        bare = r.frame(k + 5).astype(int)
    faded = np.abs(after - unfaded).max(-1) > 40
    faded[: math.ceil(TextPanel.reserved(H) * H)] = False  # the panel's events differ too
    assert faded.sum() > 200
    # where they differ, the frame after the close is nearer the bare scene: the other
    # trajectories, markers and labels are gone or faint
    assert np.abs(after - bare)[faded].mean() < 0.5 * np.abs(unfaded - bare)[faded].mean()


def test_the_drop_shadow_falls_straight_under_the_hand(log: TrialLog) -> None:
    with SpatialTrialRenderer(log, width=W, height=H) as r:
        bare = r.frame(0)
        shadow = drop_shadow(r.scene, r._data, log.tcp_pose[0], log.aperture_m[0])
    assert shadow is not None
    centre, half, _ = shadow
    np.testing.assert_allclose(centre[:2], log.tcp_pose[0, :2], atol=1e-9)
    assert r.scene.table_top_z_m <= centre[2] < log.tcp_pose[0, 2] - 0.05 and half[2] < 1e-3
    with SpatialTrialRenderer(log, width=W, height=H, shadows=True) as r:
        assert np.abs(bare.astype(int) - r.frame(0)).max(-1).mean() > 0.5  # real shadows instead


@pytest.mark.parametrize(
    ("code", "text"), [(5, "none"), (25, "- down"), (16, "6+ right up"), (3, "3 toward-right"), (99, "?99")]
)
def test_key_label(code: int, text: str) -> None:
    assert key_label(code) == text


class Readback:
    """A ``.rrd`` file's chunks by entity path, static and temporal apart, and its blueprint's views."""

    def __init__(self, path: Path) -> None:
        reader = rc.RrdReader(path)
        self.blueprints = reader.blueprints()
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
        batches = [b for b in self.temporal[entity] if component in b.schema.names]
        assert batches, f"no {component} at {entity}"
        ns = np.concatenate([b.column(TIMELINE).cast(pa.int64()).to_numpy() for b in batches])
        values = [v for b in batches for v in b.column(component).to_pylist()]
        order = np.argsort(ns, kind="stable")
        return ns[order] * 1e-9, [values[i] for i in order]

    def static_value(self, entity: str, component: str) -> list:
        batch = next(b for b in self.static[entity] if component in b.schema.names)
        return batch.column(component)[0].as_py()


REC_EVERY = 4  # the recording's video: every 4th step at 160x120, to keep it fast


@pytest.fixture(scope="module")
def recording_video(log: TrialLog, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec_video") / "trial.mp4"
    return render_spatial_trial(log, path, width=160, height=120, every=REC_EVERY, shadows=False)


@pytest.fixture(scope="module")
def recording(log: TrialLog, recording_video: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "nested" / "trial.rrd"
    return record_spatial_trial(log, path, video=recording_video)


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


def test_recording_holds_the_video_metrics_steps_labels_and_events(
    log: TrialLog, recording: Path, recording_video: Path, tmp_path: Path
) -> None:
    rec = Readback(recording)
    assert rec.views["/world"] == "3D" and rec.views["/video"] == "2D" and rec.views["/step"] == "Dataframe"
    # the video: the MP4 itself and one frame reference per frame, on the steps it shows
    assert rec.static_value("/video", "AssetVideo:blob") == [list(recording_video.read_bytes())]
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(recording_video))
    assert n_frames == math.ceil(len(log) / REC_EVERY)
    t, stamps = rec.rows("/video", "VideoFrameReference:timestamp")
    np.testing.assert_allclose(t, log.time_s[::REC_EVERY], atol=1e-9)
    np.testing.assert_allclose(np.ravel(stamps) * 1e-9, np.arange(n_frames) * REC_EVERY * log.dt_s, atol=1e-6)
    # the outcome and both metrics
    m, strict = metrics(log), strict_metrics(log)
    document = rec.static_value("/trial", "TextDocument:text")[0]
    assert document.startswith(f"# Outcome: {m.outcome}\n") and m.outcome == "success"
    assert f"| `grasp_success` | {'yes' if strict.grasp_success else 'no'} |" in document
    assert f"| `max_displacement_mm` | {strict.max_displacement_mm:.4g} |" in document
    assert rec.static_value("/trial", "strict_position_error_mm") == [strict.position_error_mm]
    # per step: phase, mode and the held key as text
    assert len(set(log.phases)) > 1 and "" not in set(log.phases)  # the trial runner records phases
    for component, want in (("phase", log.phases), ("mode", log.modes), ("key", map(key_label, log.key))):
        t, values = rec.rows("/step", component)
        np.testing.assert_allclose(t, log.time_s, atol=1e-9)
        assert [v[0] for v in values] == list(want), component
    _, changes = rec.rows("/events/phase", "TextLog:text")
    assert len(changes) == 1 + int(np.sum(log.phases[1:] != log.phases[:-1]))
    # numbered candidates, the intended one marked
    for k in range(len(log.plan.bank)):
        label = rec.static_value(f"/world/candidates/{k}/hand", "Boxes3D:labels")
        assert label == ([f"{k} intended"] if k == log.intended else [str(k)])
        assert rec.static_value(f"/world/candidates/{k}/hand", "Boxes3D:show_labels") == [True]
    # events with their details and levels
    _, text = rec.rows("/events", "TextLog:text")
    _, level = rec.rows("/events", "TextLog:level")
    assert np.ravel(text).tolist() == [event_text(e) for e in log.events]
    assert np.ravel(level).tolist() == [str(event_level(e.kind)) for e in log.events]
    # without the video, none of it
    plain = Readback(record_spatial_trial(log, tmp_path / "plain.rrd"))
    assert "/video" not in plain.static and "/video" not in plain.views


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
