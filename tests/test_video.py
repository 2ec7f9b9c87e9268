"""Trial videos: the MP4's frame count, duration and size; golden frames; the overlays are there and
follow the log (numbered candidates, the fade after the close, the per-step mode and the events'
details); frames from worker processes are the serial ones, in order; progress and interruption;
bad arguments raise."""

from __future__ import annotations

import dataclasses
import functools
import math
import multiprocessing as mp
import os
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import matplotlib.image
import numpy as np
import pytest
from numpy.typing import NDArray
from synthetic_log import synthetic_log

import mjassist as mja
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.geometry import se2
from mjassist.viz.frame_workers import FrameStream, auto_workers
from mjassist.viz.render import OVERLAY_Y_M, PlacedLabel, TextPanel, grasp_rgba
from mjassist.viz.video import (
    FRONT_M,
    LABEL_OUT_M,
    TrialRenderer,
    render_trial,
    trial_extent,
    trial_frames,
)

GOLDEN_DIR = Path(__file__).parent / "golden"
# name: (step, width, height) of synthetic_log() from the default camera, with overlays.
GOLDEN = {"synthetic_step0_320x240": (0, 320, 240), "synthetic_step55_320x240": (55, 320, 240)}
# EGL/Mesa renders bit-identically on one machine (every renderer renders one frame before its
# first, whose pixels differ from later ones); other Mesa, driver or matplotlib versions move
# antialiased and glyph edges by a few levels. Real changes at this size measured above it: the
# user arrow missing RMS 4.3, the target outline missing 8.1, another candidate selected 24, no
# overlays 38.
GOLDEN_RMS = 3.0
W, H = 320, 240


def golden_frame(name: str) -> NDArray[np.uint8]:
    """The frame golden ``name`` names, rendered now (by a fresh renderer)."""
    step, width, height = GOLDEN[name]
    with TrialRenderer(synthetic_log(), width=width, height=height) as r:
        return r.frame(step)


def rms(a: NDArray, b: NDArray) -> float:
    return float(np.sqrt(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)))


def drawn(log: TrialLog, step: int = 55, **options: object) -> tuple[NDArray[np.int64], list[PlacedLabel]]:
    """Step ``step`` of ``log`` at W x H, as int64, and the labels drawn on it."""
    with TrialRenderer(log, width=W, height=H, **options) as r:  # type: ignore[arg-type]
        return r.frame(step).astype(np.int64), list(r.renderer.labels)


def frame(log: TrialLog, step: int = 55, *, overlays: bool = True) -> NDArray[np.int64]:
    return drawn(log, step, overlays=overlays)[0]


def masks(rgb: NDArray[np.int64], labels: list[PlacedLabel] = ()) -> dict[str, NDArray[np.bool_]]:  # type: ignore[assignment]
    """Pixels of the selected (cyan), target (magenta) and user arrow (red) overlay colours,
    outside the boxes of ``labels``."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    out = {
        "selected": (r < 80) & (g > 180) & (b > 180),
        "target": (r > 180) & (g < 80) & (b > 180),
        "user": (r > 180) & (g < 80) & (b < 80),
    }
    for label in labels:
        left, top, right, bottom = label.box
        for mask in out.values():
            mask[max(top, 0) : bottom, max(left, 0) : right] = False
    return out


def test_video_has_one_frame_per_step_at_the_control_rate(tmp_path: Path) -> None:
    log = synthetic_log()
    path = render_trial(log, tmp_path / "sub" / "trial.mp4", width=160, height=120)
    assert path == tmp_path / "sub" / "trial.mp4" and path.is_file()
    assert not list(path.parent.glob("*.partial.mp4"))
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    fps = 1.0 / log.dt_s
    assert n == len(log) == 110
    assert abs(secs - n / fps) <= 1.0 / fps
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert tuple(meta["size"]) == (160, 120)
    frames = [np.frombuffer(f, np.uint8) for f in reader]
    assert len(frames) == n and all(f.size == 160 * 120 * 3 for f in frames)


def test_every_and_fps(tmp_path: Path) -> None:
    log = synthetic_log()
    path = render_trial(log, tmp_path / "t.MP4", width=160, height=120, every=3, fps=10)
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n == math.ceil(len(log) / 3) == 37
    assert abs(secs - n / 10) <= 1 / 10
    frames = list(trial_frames(log, width=64, height=48, every=25))
    assert len(frames) == 5 and all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_frame(name: str) -> None:
    path = GOLDEN_DIR / f"{name}.png"
    assert path.is_file(), f"{path} missing: run tools/regen_golden.py"
    golden = np.rint(matplotlib.image.imread(path)[..., :3] * 255.0).astype(np.uint8)
    rgb = golden_frame(name)
    assert rgb.shape == golden.shape
    assert rms(rgb, golden) < GOLDEN_RMS, "if the change is intended, run tools/regen_golden.py"


def test_overlays_are_drawn() -> None:
    log = synthetic_log()
    bare, (lit, labels) = frame(log, overlays=False), drawn(log)
    for kind, mask in masks(lit, labels).items():
        assert mask.sum() > masks(bare)[kind].sum() + 10, kind
    assert masks(bare)["selected"].sum() == masks(bare)["target"].sum() == 0
    assert rms(lit[:20, :200], bare[:20, :200]) > 30  # the text panel, top-left
    assert rms(lit, bare) > 20


def test_overlays_follow_the_log() -> None:
    log, n = synthetic_log(), len(synthetic_log())
    lit = masks(*drawn(log))
    assert not masks(*drawn(dataclasses.replace(log, selected=np.full(n, -1))))["selected"].any()
    other = masks(*drawn(dataclasses.replace(log, selected=np.ones(n, np.int64))))["selected"]
    assert other.sum() > 200 and (other & lit["selected"]).sum() < 0.5 * other.sum()
    assert not masks(*drawn(dataclasses.replace(log, target_object=-1)))["target"].any()
    still = masks(*drawn(dataclasses.replace(log, user_velocity=np.zeros((n, 2)))))["user"]
    assert still.sum() + 10 < lit["user"].sum()
    # The target's outline follows the object's replayed pose: move it 5 cm to the left (-x), on
    # the same camera (the default one frames the trial's own poses).
    qpos = log.qpos.copy()
    obj = log.scene.objects[log.target_object]
    qpos[:, log.scene.model.joint(f"{obj.name}_x").qposadr[0]] -= 0.05
    moved = masks(*drawn(dataclasses.replace(log, qpos=qpos), camera="front"))["target"]
    before = masks(*drawn(log, camera="front"))["target"]
    assert np.nonzero(moved)[1].mean() < np.nonzero(before)[1].mean() - 10


def label_anchors(log: TrialLog) -> NDArray[np.float64]:
    """(m, 3) world points the planar candidates' labels are centred on."""
    hand = log.scene.hand
    xz = [
        se2.transform_points(g.pose, [[0.0, hand.palm_top_m + LABEL_OUT_M]])[0] for g in log.plan.bank.grasps
    ]
    return np.array([[x, OVERLAY_Y_M - FRONT_M, z] for x, z in xz])


def box_colour(rgb: NDArray[np.int64], box: tuple[int, int, int, int], inset: int) -> NDArray[np.float64]:
    """The mean colour of a label's box ``inset`` px inside its top-left corner (clear of the text)."""
    left, top = box[:2]
    return rgb[top + inset : top + inset + 2, left + inset : left + inset + 2].reshape(-1, 3).mean(0)


def test_every_candidate_carries_its_number_where_the_camera_projects_it() -> None:
    log = dataclasses.replace(synthetic_log(), selected=np.full(len(synthetic_log()), 1))  # 0 intended
    bank = log.plan.bank
    with TrialRenderer(log, width=W, height=H) as r:
        rgb = r.frame(10).astype(np.int64)
        labels, xy = (
            {label.text: label.box for label in r.renderer.labels},
            r.renderer.project(label_anchors(log)),
        )
    with TrialRenderer(log, width=W, height=H, overlays=False) as r:
        bare = r.frame(10).astype(np.int64)
    inside = [k for k in range(len(bank)) if 0 <= xy[k, 0] < W and 0 <= xy[k, 1] < H]
    assert len(inside) >= 3 and set(labels) == {str(k) for k in inside}
    for k in inside:
        left, top, right, bottom = labels[str(k)]
        assert left - 2 <= xy[k, 0] <= right + 2, k  # centred on it, shifted up or down to clear others
        assert abs(0.5 * (top + bottom) - xy[k, 1]) <= 4.5 * (bottom - top), k
        assert np.abs(rgb[top:bottom, left:right] - bare[top:bottom, left:right]).mean() > 30, k
    # colours: the selected cyan, the intended magenta, the others their candidate's colour
    assert np.allclose(box_colour(rgb, labels["1"], 3), [0, 255, 255], atol=40)
    assert np.allclose(box_colour(rgb, labels["0"], 3), [255, 0, 255], atol=40)
    for k in set(inside) - {0, 1}:
        want = 255.0 * np.asarray(grasp_rgba(bank.grasps[k], k, len(bank))[:3])
        assert np.allclose(box_colour(rgb, labels[str(k)], 3), want, atol=50), k
    # selected and intended at once: cyan framed in magenta
    with TrialRenderer(synthetic_log(), width=W, height=H) as r:
        rgb = r.frame(10).astype(np.int64)
        both = next(label.box for label in r.renderer.labels if label.text == "0")
    assert np.allclose(box_colour(rgb, both, 0), [255, 0, 255], atol=40)
    assert np.allclose(box_colour(rgb, both, 3), [0, 255, 255], atol=40)


def test_overlays_fade_once_the_hand_closed() -> None:
    log = synthetic_log()
    last = len(log) - 1  # the synthetic log closes at its last step
    assert [e.kind for e in log.events if e.time_s <= log.time_s[last]].count("close") == 1
    never = dataclasses.replace(log, events=tuple(e for e in log.events if e.kind != "close"))
    bare = frame(log, last, overlays=False)
    (closed, closed_labels), (open_, open_labels) = drawn(log, last), drawn(never, last)
    assert {label.text for label in closed_labels} == {"0"}  # selected and intended
    assert {label.text for label in open_labels} == {str(k) for k in range(len(log.plan.bank))}

    def other(rgb: NDArray[np.int64], labels: list[PlacedLabel]) -> int:
        """Overlay pixels but the selected's (cyan), the target's (magenta) and the labels'."""
        m = masks(rgb, labels)
        changed = np.abs(rgb - bare).max(-1) > 40
        changed[: math.ceil(TextPanel.reserved(H, 2) * H)] = False  # the text panel
        return int((changed & ~m["selected"] & ~m["target"] & ~m["user"]).sum())

    assert other(closed, closed_labels + open_labels) < 0.5 * other(open_, closed_labels + open_labels)
    assert masks(closed)["selected"].sum() > 100  # the selected candidate stays highlighted


def test_text_shows_the_mode_of_each_step_and_the_events_with_their_details() -> None:
    log = synthetic_log()
    n, t = len(log), log.time_s
    toggled = np.where(np.arange(n) < 50, "manual", "greedy").astype("<U9")
    added = [
        Event(t[30], "assist_off"),
        Event(t[50], "assist_on", "greedy"),
        Event(t[70], "switch", "0 -> 2"),
        Event(t[71], "switch", "-1 -> 1"),
        Event(t[90], "abandoned", "restart"),
    ]
    events = tuple(sorted((*log.events, *added), key=lambda e: e.time_s))
    assert 12 * log.dt_s < 0.5 < 13 * log.dt_s  # EVENT_SHOW_S: an event shows for 13 steps
    with TrialRenderer(dataclasses.replace(log, step_mode=toggled, events=events), width=64, height=48) as r:
        assert r.text(55) == ["greedy  t  2.20 s  selected 0 of 4  w 1.00", "assist_on (greedy)"]
        assert r.text(20) == ["manual  t  0.80 s  selected 0 of 4  w 1.00"]
        assert r.text(31) == ["manual  t  1.24 s  selected 0 of 4  w 1.00", "assist_off"]
        assert r.text(71)[1] == "switch 0 -> 2  switch none -> 1"
        assert r.text(95)[1] == "abandoned (restart)" and len(r.text(89)) == 1
        assert r.text(0)[-1] == "engage" and r.text(n - 1)[-1] == "close  success"
    with TrialRenderer(log, width=64, height=48) as r:  # an older log: its one mode at every step
        assert r.text(55) == ["greedy  t  2.20 s  selected 0 of 4  w 1.00"]
        unselected = dataclasses.replace(log, selected=np.full(n, -1))
        assert "selected - of 4" in TrialRenderer(unselected, width=64, height=48).text(3)[0]
        with pytest.raises(mja.InvalidArgumentError, match=r"\[0, 110\)"):
            r.frame(110)


def test_default_camera_frames_the_trial_below_the_panel() -> None:
    log = synthetic_log()
    xz = trial_extent(log)
    for width, height in ((W, H), (640, 480)):
        with TrialRenderer(log, width=width, height=height) as r:
            r.frame(0)
            for y in (OVERLAY_Y_M - FRONT_M, 0.02):  # the overlays' and the props' back faces' depths
                cols, rows = r.renderer.project(np.column_stack([xz[:, 0], np.full(len(xz), y), xz[:, 1]])).T
                panel = TextPanel.reserved(height, 2) * height
                assert cols.min() >= 0 and cols.max() <= width and rows.max() <= height
                assert rows.min() >= panel - 1  # below the text panel
                if y < 0:  # the nearer points fill the frame between the panel and the bottom, or across
                    across = cols.min() < 0.07 * width and cols.max() > 0.93 * width
                    assert across or (rows.min() < panel + 0.1 * height and rows.max() > 0.93 * height)


def test_shadows_can_be_turned_on() -> None:
    with TrialRenderer(synthetic_log(), width=160, height=120, camera="front") as r:
        flat = r.frame(55)
    with TrialRenderer(synthetic_log(), width=160, height=120, camera="front", shadows=True) as r:
        assert rms(flat, r.frame(55)) > 1.0


class StepRenderer:
    """A renderer without GL for the stream's own tests: frame i is filled with i % 256 (step
    ``fail`` raises)."""

    def __init__(self, fail: int = -1) -> None:
        self.fail = fail

    def __enter__(self) -> StepRenderer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        pass

    def frame(self, i: int) -> NDArray[np.uint8]:
        if i == self.fail:
            raise mja.InvalidArgumentError(f"step {i} cannot be rendered")
        return np.full((4, 4, 3), i % 256, np.uint8)


def test_stream_hands_frames_over_in_order_with_bounded_memory() -> None:
    steps = list(range(3, 900, 3))
    for workers, here in ((1, True), (3, True), (2, False)):
        with FrameStream(StepRenderer, steps, workers=workers, here=here, frame_bytes=48) as stream:
            values = [int(rgb[0, 0, 0]) for rgb in stream]
        assert values == [i % 256 for i in steps], (workers, here)
        assert stream.peak <= stream.slots * stream.chunk, (workers, here)
        assert (stream.rendered_here == 0) == (not here)
    assert not mp.active_children()


def test_a_workers_error_is_raised_here_and_the_workers_stop() -> None:
    stream = FrameStream(functools.partial(StepRenderer, 7), range(20), workers=2, here=False)
    with pytest.raises(mja.InvalidArgumentError, match="step 7 cannot be rendered") as excinfo, stream:
        list(stream)
    assert any("in frame worker" in note for note in excinfo.value.__notes__)
    assert not mp.active_children()


UNGUARDED_SCRIPT = """
import functools, sys
import numpy as np
from mjassist.errors import MjassistError
from mjassist.viz.frame_workers import FrameStream

class Renderer:
    def __init__(self, ballast):
        self.ballast = ballast
    def __enter__(self):
        return self
    def __exit__(self, *exc):
        pass
    def frame(self, i):
        return np.zeros((2, 2, 3), np.uint8)

# No main guard, and a factory far larger than a pipe's buffer (a trial log is).
factory = functools.partial(Renderer, bytes(8 * 2**20))
try:
    with FrameStream(factory, range(10), workers=2, here=False) as stream:
        list(stream)
except MjassistError as err:
    print(err)
    sys.exit(3)
"""


def test_a_script_without_a_main_guard_gets_an_error_not_a_hang(tmp_path: Path) -> None:
    script = tmp_path / "unguarded.py"
    script.write_text(UNGUARDED_SCRIPT)
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert done.returncode == 3, done.stderr[-2000:]
    assert "frame workers ended" in done.stdout and '__name__ == "__main__"' in done.stdout


def test_frames_rendered_by_workers_are_the_serial_ones() -> None:
    log = synthetic_log()
    factory = functools.partial(TrialRenderer, log, width=160, height=120)
    steps = range(0, len(log), 4)
    with FrameStream(factory, steps, workers=1) as stream:
        serial = [rgb.copy() for rgb in stream]
    with FrameStream(factory, steps, workers=2, here=False, frame_bytes=160 * 120 * 3) as stream:
        parallel = [rgb.copy() for rgb in stream]
    assert len(serial) == len(parallel) == 28 and stream.rendered_here == 0
    assert all(np.array_equal(a, b) for a, b in zip(serial, parallel, strict=True))


def test_progress_counts_every_frame(tmp_path: Path) -> None:
    calls: list[tuple[int, int]] = []
    render_trial(
        synthetic_log(), tmp_path / "t.mp4", width=64, height=48, every=5, progress=lambda *a: calls.append(a)
    )
    assert calls == [(k, 22) for k in range(23)]


@pytest.mark.parametrize("workers", [1, 2])
def test_an_interrupted_render_leaves_no_file(tmp_path: Path, workers: int) -> None:
    def interrupt(done: int, total: int) -> None:
        if done == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render_trial(
            synthetic_log(), tmp_path / "t.mp4", width=160, height=120, workers=workers, progress=interrupt
        )
    assert not list(tmp_path.iterdir())  # neither the video nor its partial file
    assert not mp.active_children()  # the workers were stopped


def test_auto_workers_render_short_or_small_videos_here() -> None:
    assert auto_workers(110, 160, 120) == 1 and auto_workers(145, 640, 480) == 1
    cores = len(os.sched_getaffinity(0))
    assert auto_workers(600, 640, 480) == min(2, cores) and auto_workers(1000, 640, 480) == min(4, cores)


PER_STEP = ("time_s", "qpos", "tcp_pose", "aperture_m", "key", "user_velocity", "command", "selected")


def empty(log: TrialLog) -> TrialLog:
    """``log`` with no steps."""
    fields = (*PER_STEP, "weight", "costs", "belief")
    return dataclasses.replace(log, **{name: getattr(log, name)[:0] for name in fields}, events=())


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"path": "trial.avi"}, mja.InvalidArgumentError, r"\.mp4"),
        ({"path": "trial"}, mja.InvalidArgumentError, r"\.mp4"),
        ({"path": 3}, mja.InvalidTypeError, "str or Path"),
        ({"width": 321}, mja.InvalidArgumentError, "even"),
        ({"height": 8}, mja.InvalidArgumentError, ">= 16"),
        ({"width": 1282}, mja.InvalidArgumentError, "1280x960"),
        ({"width": 640.0}, mja.InvalidTypeError, "integer"),
        ({"every": 0}, mja.InvalidArgumentError, ">= 1"),
        ({"fps": 0}, mja.InvalidArgumentError, "fps"),
        ({"fps": float("nan")}, mja.InvalidArgumentError, "fps"),
        ({"fps": "25"}, mja.InvalidTypeError, "fps"),
        ({"camera": "top"}, mja.InvalidArgumentError, "workspace"),
        ({"camera": 3}, mja.InvalidTypeError, "camera must be None"),
        ({"workers": 0}, mja.InvalidArgumentError, "workers must be >= 1"),
        ({"workers": 1.5}, mja.InvalidTypeError, "workers must be an integer"),
        ({"progress": "bar"}, mja.InvalidTypeError, "progress must be None or a callable"),
        ({"log": "log"}, mja.InvalidTypeError, "TrialLog"),
        ({"log": "empty"}, mja.InvalidArgumentError, "no steps"),
    ],
)
def test_bad_arguments_raise(tmp_path: Path, kwargs: dict, error: type[Exception], match: str) -> None:
    args = {"log": synthetic_log(), "path": "trial.mp4", "width": 64, "height": 48} | kwargs
    if args["log"] == "empty":
        args["log"] = empty(synthetic_log())
    if isinstance(args["path"], str):
        args["path"] = tmp_path / args["path"]
    with pytest.raises(error, match=match) as excinfo:
        render_trial(args.pop("log"), args.pop("path"), **args)
    assert "\n" not in str(excinfo.value)
    assert not list(tmp_path.iterdir())  # nothing written, not even a partial file
