"""Trial videos: the MP4's frame count, duration and size; golden frames; the overlays are there and
follow the log; bad arguments raise."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import imageio_ffmpeg
import matplotlib.image
import numpy as np
import pytest
from numpy.typing import NDArray
from synthetic_log import synthetic_log

import mjassist as mja
from mjassist.experiment.trial_log import TrialLog
from mjassist.viz.video import TrialRenderer, render_trial, trial_frames

GOLDEN_DIR = Path(__file__).parent / "golden"
# name: (step, width, height) of synthetic_log() from the default camera, with overlays.
GOLDEN = {"synthetic_step0_320x240": (0, 320, 240), "synthetic_step55_320x240": (55, 320, 240)}
# EGL/Mesa renders bit-identically on one machine (only a renderer's very first frame differs from
# later ones, by RMS 0.3, max 2); other Mesa, driver or matplotlib versions move antialiased, shadow
# and glyph edges by a few levels. Real changes at this size measured above it: the user arrow
# missing RMS 4.3, the target outline missing 8.1, another candidate selected 24, no overlays 38.
GOLDEN_RMS = 3.0


def golden_frame(name: str) -> NDArray[np.uint8]:
    """The frame golden ``name`` names, rendered now (by a fresh renderer, as its first frame)."""
    step, width, height = GOLDEN[name]
    with TrialRenderer(synthetic_log(), width=width, height=height) as r:
        return r.frame(step)


def rms(a: NDArray, b: NDArray) -> float:
    return float(np.sqrt(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)))


def frame(log: TrialLog, step: int = 55, *, overlays: bool = True) -> NDArray[np.int64]:
    """Step ``step`` of ``log`` at 320x240, as int64."""
    with TrialRenderer(log, width=320, height=240, overlays=overlays) as r:
        return r.frame(step).astype(np.int64)


def masks(rgb: NDArray[np.int64]) -> dict[str, NDArray[np.bool_]]:
    """Pixels of the selected (cyan), target (magenta) and user arrow (red) overlay colours."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return {
        "selected": (r < 80) & (g > 180) & (b > 180),
        "target": (r > 180) & (g < 80) & (b > 180),
        "user": (r > 180) & (g < 80) & (b < 80),
    }


def test_video_has_one_frame_per_step_at_the_control_rate(tmp_path: Path) -> None:
    log = synthetic_log()
    path = render_trial(log, tmp_path / "sub" / "trial.mp4", width=160, height=120, shadows=False)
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
    path = render_trial(log, tmp_path / "t.MP4", width=160, height=120, every=3, fps=10, shadows=False)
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
    bare, drawn = frame(log, overlays=False), frame(log)
    for kind, mask in masks(drawn).items():
        assert mask.sum() > masks(bare)[kind].sum() + 10, kind
    assert masks(bare)["selected"].sum() == masks(bare)["target"].sum() == 0
    assert rms(drawn[:20, :200], bare[:20, :200]) > 30  # the text line, top-left
    assert rms(drawn, bare) > 20


def test_overlays_follow_the_log() -> None:
    log, n = synthetic_log(), len(synthetic_log())
    drawn = masks(frame(log))
    assert not masks(frame(dataclasses.replace(log, selected=np.full(n, -1))))["selected"].any()
    other = masks(frame(dataclasses.replace(log, selected=np.ones(n, np.int64))))["selected"]
    assert other.sum() > 200 and (other & drawn["selected"]).sum() < 0.5 * other.sum()
    assert not masks(frame(dataclasses.replace(log, target_object=-1)))["target"].any()
    still = masks(frame(dataclasses.replace(log, user_velocity=np.zeros((n, 2)))))["user"]
    assert still.sum() + 10 < drawn["user"].sum()
    # The target's outline follows the object's replayed pose: move it 5 cm to the left (-x).
    qpos = log.qpos.copy()
    obj = log.scene.objects[log.target_object]
    qpos[:, log.scene.model.joint(f"{obj.name}_x").qposadr[0]] -= 0.05
    moved = masks(frame(dataclasses.replace(log, qpos=qpos)))["target"]
    assert np.nonzero(moved)[1].mean() < np.nonzero(drawn["target"])[1].mean() - 10


def test_shadows_can_be_skipped() -> None:
    with TrialRenderer(synthetic_log(), width=160, height=120, shadows=False) as r:
        flat = r.frame(55)
    with TrialRenderer(synthetic_log(), width=160, height=120) as r:
        assert rms(flat, r.frame(55)) > 1.0


def test_text_line() -> None:
    log = synthetic_log()
    with TrialRenderer(log, width=64, height=48) as r:
        assert r.text(55) == "greedy  t  2.20 s  selected 0 of 4  w 1.00"
        assert r.text(0).endswith("engage") and r.text(len(log) - 1).endswith("close success")
        unselected = dataclasses.replace(log, selected=np.full(len(log), -1))
        assert "selected - of 4" in TrialRenderer(unselected, width=64, height=48).text(3)
        with pytest.raises(mja.InvalidArgumentError, match=r"\[0, 110\)"):
            r.frame(110)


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
    with pytest.raises(error, match=match):
        render_trial(args.pop("log"), args.pop("path"), **args)
    assert not list(tmp_path.iterdir())  # nothing written, not even a partial file
