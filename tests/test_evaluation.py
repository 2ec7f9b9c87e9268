"""The evaluation runner on development scenes: paired rows, serial and parallel alike, resume,
the files it writes, and its refusals. (The held-out split is never run in the tests.)"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from mjassist.cli import main
from mjassist.errors import InvalidArgumentError, StudyFileError
from mjassist.experiment.evaluation import COLUMNS, EvaluationConfig, read_rows, run_evaluation
from mjassist.experiment.seeds import DEV, TEST

SMALL = EvaluationConfig(
    scenes=2,
    split="dev",
    modes=("manual", "greedy"),
    operators=("participant", "planner"),
    ablations=("pull0",),
)


def test_the_default_evaluation_is_the_protocols() -> None:
    config = EvaluationConfig()
    assert config.split == "test" and config.scenes == 200
    assert config.operators == ("participant", "planner", "emg")
    assert config.modes == ("manual", "paper", "greedy", "bayes", "blend", "hindsight")
    assert len(config.conditions) * len(config.operators) * config.scenes == 3600
    assert all(seed in TEST for seed in config.seeds)
    assert all(seed in DEV for seed in SMALL.seeds)
    assert SMALL.conditions == ("manual", "greedy", "bayes+pull0")


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("eval") / "serial"
    summary = run_evaluation(SMALL, out, progress=False)
    return out, summary


def test_every_scene_runs_every_operator_in_every_condition(serial) -> None:
    out, summary = serial
    rows = read_rows(out / "trials.csv", SMALL)
    keys = {(int(r["scene"]), r["operator"], r["mode"]) for r in rows}
    assert keys == {(k, o, c) for k in range(2) for o in SMALL.operators for c in SMALL.conditions}
    for k in range(2):  # paired: one setup per scene, whatever the operator and condition
        mine = [r for r in rows if int(r["scene"]) == k]
        assert len({(r["seed"], r["target_object"], r["intended"]) for r in mine}) == 1
        assert all(int(r["seed"]) in DEV and r["split"] == "dev" for r in mine)
    assert summary["n_trials"] == len(rows) == 12
    assert set(summary["groups"]) == {"participant", "planner", "all"}
    written = json.loads((out / "summary.json").read_text())
    assert written["n_trials"] == 12 and written["versions"]["mujoco"]
    assert "| manual |" in (out / "report.md").read_text()
    for stem in ("time_to_success_s", "position_error_mm", "survival"):
        for ext in ("png", "pdf"):
            assert (out / f"{stem}.{ext}").stat().st_size > 1000
    assert json.loads((out / "evaluation.json").read_text())["config"]["split"] == "dev"


def test_parallel_rows_are_the_serial_rows(serial, tmp_path) -> None:
    out, _ = serial
    run_evaluation(SMALL, tmp_path / "parallel", workers=2, progress=False)
    assert (tmp_path / "parallel" / "trials.csv").read_bytes() == (out / "trials.csv").read_bytes()


def test_resume_after_an_interruption_loses_nothing(serial, tmp_path) -> None:
    out, _ = serial
    full = (out / "trials.csv").read_bytes()
    lines = full.splitlines(keepends=True)
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "evaluation.json").write_bytes((out / "evaluation.json").read_bytes())
    # The first scene's rows and half a line of the next: a run killed while writing.
    (cut / "trials.csv").write_bytes(b"".join(lines[:7]) + lines[7][:20])
    run_evaluation(SMALL, cut, resume=True, progress=False)
    assert (cut / "trials.csv").read_bytes() == full
    with pytest.raises(InvalidArgumentError, match="exists"):
        run_evaluation(SMALL, cut, progress=False)
    other = EvaluationConfig(scenes=3, split="dev", modes=SMALL.modes, operators=SMALL.operators)
    with pytest.raises(StudyFileError, match="different configuration"):
        run_evaluation(other, cut, resume=True, progress=False)


def test_a_corrupt_trials_file_is_refused(tmp_path) -> None:
    path = tmp_path / "trials.csv"
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([COLUMNS, ["0", "participant"]])
    with pytest.raises(StudyFileError, match="fields"):
        read_rows(path)


def test_the_command_line_runs_and_refuses(tmp_path, capsys) -> None:
    out = tmp_path / "cli"
    args = ["evaluate", "--split", "dev", "--scenes", "1", "--modes", "manual", "greedy"]
    assert main([*args, "--operators", "emg", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4 trials" not in printed and "2 trials on 1 dev scenes" in printed
    assert (out / "report.md").is_file()
    for bad, says in (
        (["--scenes", "0"], "--scenes"),
        (["--operators", "robot"], "invalid choice"),
        (["--split", "holdout"], "invalid choice"),
        (["--ablations", "more"], "invalid choice"),
    ):
        assert main(["evaluate", *bad, "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert main([*args, "--operators", "emg", "--out", str(out)]) == 2  # exists, no --resume
    assert "--resume" in capsys.readouterr().err
