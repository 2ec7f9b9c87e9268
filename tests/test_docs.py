"""The documentation tells the truth: the example lines of docs/cli.md are what the commands
print, and the README's numbers are what ``tools/regen_results.py`` measured on these versions."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

from mjassist.cli import main
from mjassist.provenance import versions

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results.json"
sys.path.insert(0, str(ROOT / "tools"))
import regen_results  # noqa: E402


def _block(path: Path, name: str) -> str:
    found = re.search(rf"<!-- regen:{name} -->\n(.*?)\n<!-- /regen:{name} -->", path.read_text(), re.S)
    assert found, f"{path.name} lacks the regen:{name} block"
    return found.group(1)


def _example(name: str) -> str:
    return _block(ROOT / "docs" / "cli.md", name).strip("`\n")


def _results() -> dict:
    results = json.loads(RESULTS.read_text())
    keys = ("mjassist", "mujoco", "dm-control", "numpy", "scipy", "python")
    moved = {k: (results["versions"].get(k), versions().get(k)) for k in keys}
    moved = {k: v for k, v in moved.items() if v[0] != v[1]}
    if moved:
        pytest.skip(f"the quoted numbers were measured on other versions: {moved}")
    return results


def test_every_regen_block_holds_what_the_results_file_says() -> None:
    results = json.loads(RESULTS.read_text())
    for name, body in regen_results.blocks(results).items():
        for path in regen_results.FILES:
            if f"<!-- regen:{name} -->" in path.read_text():
                assert _block(path, name) == body, f"{path.name} {name}: run tools/regen_results.py"


def test_a_run_made_apart_is_read_back_with_its_wall_time_and_workers(tmp_path) -> None:
    (tmp_path / "eval_spatial").mkdir()
    summary = {"n_scenes": 3, "n_trials": 54, "groups": {}}
    (tmp_path / "eval_spatial" / "summary.json").write_text(json.dumps(summary))
    (tmp_path / "eval_spatial.log").write_text("[...] 54/54 trials\n54 trials on 3 test scenes in 125 s\n")
    run = regen_results.read_run(tmp_path, "eval_spatial")
    assert (run["summary"], run["scenes"], run["wall_s"], run["workers"]) == (summary, 3, 125.0, 1)
    # a resumed run's log says only its last part: runs.json overrides it
    (tmp_path / "runs.json").write_text(json.dumps({"eval_spatial": {"workers": 2, "wall_s": 4000}}))
    run = regen_results.read_run(tmp_path, "eval_spatial")
    assert (run["wall_s"], run["workers"]) == (4000.0, 2)


def test_the_scene_example_is_what_the_command_prints(tmp_path, monkeypatch, capsys) -> None:
    _results()
    monkeypatch.chdir(tmp_path)
    assert main(["scene", "--width", "320", "--height", "240"]) == 0
    assert capsys.readouterr().out.strip() == _example("scene-line")


def test_the_grasps_example_is_what_the_command_prints(tmp_path, monkeypatch, capsys) -> None:
    _results()
    monkeypatch.chdir(tmp_path)
    assert main(["grasps", "--width", "320", "--height", "240"]) == 0
    wall = r"\(generated in [0-9.]+ s\)"
    printed = re.sub(wall, "(generated in T s)", capsys.readouterr().out.strip())
    assert printed == re.sub(wall, "(generated in T s)", _example("grasps-line"))


def test_the_demo_example_is_what_the_trial_prints(tmp_path, monkeypatch, capsys) -> None:
    """``demo`` is ``trial --seed 2 --objects 6`` with a video and a recording: the trial's line
    must match up to the list of files written."""
    _results()
    monkeypatch.chdir(tmp_path)
    assert main(["trial", "--seed", "2", "--objects", "6"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed.split("; wrote")[0] == _example("demo-line").split("; wrote")[0]


def test_the_default_study_reproduces_the_readme_table(tmp_path) -> None:
    """The headline numbers, bit for bit, from the default study on the locked versions."""
    from mjassist.experiment.study import StudyConfig, run_study
    from mjassist.outputs import strict

    results = _results()
    summary = run_study(StudyConfig(), tmp_path, workers=2, progress=False)
    quoted = results["study"]
    for mode, stats in quoted["modes"].items():
        assert strict(summary["modes"][mode]) == stats, mode
