"""The ``mjassist`` command: outputs read back, errors reported with exit code 2."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np

from mjassist.cli import main

ROOT = Path(__file__).resolve().parents[1]
SMALL = "--width 320 --height 240"


def test_scene_command_writes_png_with_features_drawn(tmp_path, capsys) -> None:
    out = tmp_path / "sub" / "scene.png"
    assert main(f"scene --seed 3 --objects 5 --out {out} {SMALL}".split()) == 0
    line = capsys.readouterr().out.strip()
    assert re.fullmatch(
        r"generated\(seed=3\): 5 objects \(.*\), settled in .* s; "
        r"\d+ surface features on \d objects; wrote .*",
        line,
    )
    img = matplotlib.image.imread(out)
    assert img.shape[:2] == (240, 320)
    # Feature overlay: green (flat) and red (corner) pixels that the bare scene does not have.
    rgb = img[..., :3]
    green = (rgb[..., 1] > 0.6) & (rgb[..., 0] < 0.3) & (rgb[..., 2] < 0.4)
    assert green.sum() > 50


def test_scene_command_takes_a_user_scene(tmp_path, capsys, user_scene_file) -> None:
    out = tmp_path / "user.png"
    assert main(f"scene --scene {user_scene_file} --out {out} {SMALL}".split()) == 0
    assert "3 objects (1 box, 1 disc, 1 polygon)" in capsys.readouterr().out
    assert out.is_file()


def test_bad_arguments_exit_2_with_a_message(tmp_path, capsys) -> None:
    assert main(["scene", "--objects", "40", "--out", str(tmp_path / "x.png")]) == 2
    assert "1..12" in capsys.readouterr().err
    assert main(["scene", "--scene", str(tmp_path / "nope.xml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_module_entry_point_prints_help() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "mjassist", "--help"], capture_output=True, text=True, check=True
    )
    assert "scene" in done.stdout


def test_ci_runs_exactly_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- test-command -->\s*```(?:bash|sh)?\n(.*?)\n```", readme, re.S)
    assert block, "README must mark its test command with <!-- test-command -->"
    command = block.group(1).strip()
    assert command in (ROOT / ".ci" / "run").read_text()
    assert np.char.count(command, "pytest") >= 1


def test_grasps_command_writes_candidates_json_and_png(tmp_path, capsys) -> None:
    import json

    out = tmp_path / "g"
    assert main(f"grasps --seed 3 --objects 5 --out {out} {SMALL}".split()) == 0
    assert "kde candidates" in capsys.readouterr().out
    report = json.loads((out / "candidates.json").read_text())
    assert report["method"] == "kde" and report["demo"] == "pinch"
    assert report["scene"]["source"] == "generated(seed=3)" and len(report["scene"]["objects"]) == 5
    cands = report["candidates"]
    assert len(cands) == report["n_candidates"] >= 1
    assert [c["rank"] for c in cands] == list(range(len(cands)))
    for c in cands:
        assert len(c["pose"]) == 3 and 0.018 <= c["aperture_m"] <= 0.12
        assert c["verification"]["outcome"] in {
            "verified",
            "collision_on_approach",
            "no_contact",
            "slipped",
            "unstable",
        }
    assert report["n_verified"] == sum(c["verification"]["outcome"] == "verified" for c in cands)
    img = matplotlib.image.imread(out / "candidates.png")
    assert img.shape[:2] == (240, 320)
    # Verified candidates are drawn in green, which the bare scene does not contain.
    rgb = img[..., :3]
    green = (rgb[..., 1] > 0.5) & (rgb[..., 0] < 0.3) & (rgb[..., 2] < 0.35)
    assert green.sum() > 20


def test_grasps_command_baseline_without_verification(tmp_path) -> None:
    import json

    out = tmp_path / "a"
    args = f"grasps --seed 3 --objects 5 --method antipodal --no-verify --out {out} {SMALL}"
    assert main(args.split()) == 0
    report = json.loads((out / "candidates.json").read_text())
    assert report["method"] == "antipodal" and report["demo"] is None
    assert all(c["verification"] is None for c in report["candidates"])


def test_grasps_command_rejects_unknown_demo(tmp_path, capsys) -> None:
    assert main(["grasps", "--demo", "power", "--out", str(tmp_path / "x")]) == 2
    assert "available: ['pinch']" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_trial_command_writes_json_video_and_recording(tmp_path, capsys) -> None:
    import json

    import imageio_ffmpeg

    out = tmp_path / "t"
    args = f"trial --seed 2 --objects 6 --operator scripted --mode bayes --video --rerun --out {out} {SMALL}"
    assert main(args.split()) == 0
    assert "bayes trial by scripted" in capsys.readouterr().out
    report = json.loads((out / "trial.json").read_text())
    assert report["mode"] == "bayes" and report["metrics"]["success"] is True
    assert report["metrics"]["position_error_mm"] < 5.0
    assert any(e["kind"] == "close" for e in report["events"])
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out / "trial.mp4"))
    assert frames > 20
    assert (out / "trial.rrd").stat().st_size > 10_000


def test_study_command_prints_the_table(tmp_path, capsys) -> None:
    out = tmp_path / "s"
    args = f"study --participants 1 --trials 1 --modes manual bayes --objects 5 --out {out}"
    assert main(args.split()) == 0
    text = capsys.readouterr().out
    assert "manual" in text and "bayes" in text and "success" in text
    assert (out / "trials.csv").read_text().count("\n") == 3


def test_study_command_refuses_to_overwrite_without_resume(tmp_path, capsys) -> None:
    out = tmp_path / "s"
    args = f"study --participants 1 --trials 1 --modes bayes --objects 5 --out {out}".split()
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 2
    assert "--resume" in capsys.readouterr().err
    assert main([*args, "--resume"]) == 0
