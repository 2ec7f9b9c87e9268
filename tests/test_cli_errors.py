"""Everything a user can get wrong on the command line: one line on stderr, exit code 2, no
traceback, validated before any work starts, and nothing left behind."""

from __future__ import annotations

import errno
import json
import subprocess
import sys
from pathlib import Path

import pytest

from mjassist.cli import main

SMALL = ["--width", "320", "--height", "240"]


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["study", "--seed", "-1"], ["--seed", "-1", "0..2147483647"]),
        (["study", "--workers", "0"], ["--workers", "0", "1.."]),
        (["study", "--workers", "100000"], ["--workers", "1.."]),
        (["study", "--participants", "0"], ["--participants", "1..1000"]),
        (["study", "--trials", "1001"], ["--trials", "1..1000"]),
        (["study", "--modes", "psychic"], ["--modes", "psychic", "manual"]),
        (["study", "--timeout", "nan"], ["--timeout", "nan"]),
        (["trial", "--participant", "-1"], ["--participant", "-1"]),
        (["demo", "--participant", "-1"], ["--participant", "-1"]),
        (["trial", "--timeout", "0"], ["--timeout", "(0, 3600]"]),
        (["trial", "--timeout", "inf"], ["--timeout", "inf"]),
        (["trial", "--width", "4000"], ["--width", "16..1280"]),
        (["trial", "--height", "ten"], ["--height", "'ten' is not an integer"]),
        (["trial", "--operator", "robot"], ["--operator", "robot", "participant"]),
        (["scene", "--objects", "40"], ["--objects", "1..12"]),
        (["scene", "--out", "picture"], ["--out", "no extension", ".png"]),
        (["scene", "--out", "picture.bmp"], ["--out", ".bmp", ".png"]),
        (["grasps", "--max-candidates", "0"], ["--max-candidates", "1..1000"]),
        (["grasps", "--method", "psychic"], ["--method", "kde", "antipodal"]),
        (["teleop", "--max-seconds", "-3"], ["--max-seconds", "-3"]),
        (["teleop", "--max-seconds", "nan"], ["--max-seconds", "nan"]),
        (["teleop", "--video", "session.avi"], ["--video", ".mp4"]),
        (["teleop", "--rerun", "session"], ["--rerun", ".rrd"]),
        (["frobnicate"], ["frobnicate", "scene", "grasps"]),
    ],
)
def test_bad_arguments_are_one_line_errors_with_exit_code_2(
    tmp_path, capsys, monkeypatch, argv, names
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    line = _error_line(capsys)
    for name in names:
        assert name in line, line
    assert list(tmp_path.iterdir()) == []  # rejected before anything was made


def test_scene_file_that_is_a_folder_or_missing(tmp_path, capsys) -> None:
    for command in ("scene", "grasps", "trial", "demo", "study", "teleop"):
        assert main([command, "--scene", str(tmp_path)]) == 2
        assert "is a folder" in _error_line(capsys)
        assert main([command, "--scene", str(tmp_path / "nope.xml")]) == 2
        assert "does not exist" in _error_line(capsys)


def test_out_naming_an_existing_file_or_a_path_under_one(tmp_path, capsys) -> None:
    regular = tmp_path / "results"
    regular.write_text("keep me")
    assert main(["grasps", "--no-verify", "--out", str(regular), *SMALL]) == 2
    assert "is an existing file, not a folder" in _error_line(capsys)
    assert main(["study", "--out", str(regular / "sub")]) == 2
    assert "is a file, so no folder can be made" in _error_line(capsys)
    assert regular.read_text() == "keep me"


def test_out_on_a_read_only_filesystem(tmp_path, capsys, monkeypatch) -> None:
    import tempfile

    def read_only(*_args, **_kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "NamedTemporaryFile", read_only)
    assert main(["trial", "--out", str(tmp_path / "t")]) == 2
    assert "cannot be written: Read-only file system" in _error_line(capsys)


def test_video_size_is_checked_before_the_trial(tmp_path, capsys, monkeypatch) -> None:
    import mjassist.experiment.setup

    def never(*_args, **_kwargs):
        raise AssertionError("the trial was prepared before its arguments were checked")

    monkeypatch.setattr(mjassist.experiment.setup.TrialSetup, "prepare", never)
    assert main(["trial", "--video", "--width", "321", "--out", str(tmp_path / "t")]) == 2
    assert "even" in _error_line(capsys)


def test_a_study_rejected_for_its_arguments_leaves_nothing_behind(tmp_path, capsys) -> None:
    out = tmp_path / "study"
    assert main(["study", "--modes", "manual", "manual", "--out", str(out)]) == 2
    assert "distinct" in _error_line(capsys)
    assert not out.exists()


def test_ctrl_c_prints_one_line_exits_130_and_says_what_was_written(tmp_path, capsys, monkeypatch) -> None:
    import mjassist.experiment.study

    def interrupted(config, out, **_kwargs):
        (Path(out) / "trials.csv").write_text("partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(mjassist.experiment.study, "run_study", interrupted)
    out = tmp_path / "s"
    assert main(["study", "--out", str(out)]) == 130
    line = _error_line(capsys)
    assert line.startswith("mjassist study: interrupted;") and "trials.csv" in line and "--resume" in line


def test_a_user_scene_that_does_not_parse_is_one_line(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='a'>\n<geom type='box' size='0.1 0.1'/>\n</mujoco>")
    assert main(["scene", "--scene", str(bad), "--out", str(tmp_path / "x.png")]) == 2
    assert str(bad) in _error_line(capsys)


def test_version_and_help_import_nothing_heavy() -> None:
    """``--help`` and ``--version`` answer from the parser alone: no MuJoCo, numpy or scipy."""
    code = (
        "import sys, contextlib, io\n"
        "from mjassist.cli import main\n"
        "for argv in (['--help'], ['--version'], ['study', '--help'], ['trial', '--help']):\n"
        "    with contextlib.redirect_stdout(io.StringIO()) as out:\n"
        "        assert main(argv) == 0, argv\n"
        "    assert out.getvalue(), argv\n"
        "heavy = {'mujoco', 'numpy', 'scipy', 'trimesh', 'dm_control', 'rerun', 'matplotlib'}\n"
        "print(sorted(heavy & {m.split('.')[0] for m in sys.modules}))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout + done.stderr


def test_version_names_mjassist_and_the_stack(capsys) -> None:
    import mjassist

    assert main(["--version"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"mjassist {mjassist.__version__} (mujoco ")


def test_results_files_record_the_versions(tmp_path) -> None:
    from mjassist.provenance import versions

    out = tmp_path / "g"
    assert main(["grasps", "--seed", "3", "--objects", "3", "--no-verify", "--out", str(out), *SMALL]) == 0
    report = json.loads((out / "candidates.json").read_text())
    assert report["versions"] == versions()
