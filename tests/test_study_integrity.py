"""A study's files survive interruption and misuse: the config is written first and checked on
resume, a partial last row is cut back, a corrupt file is refused, results are written atomically."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from mjassist.errors import InvalidArgumentError, StudyFileError
from mjassist.experiment.study import CONFIG_FILE, StudyConfig, read_rows, run_study

# Scripted operator on 4-object clutter: the cheapest study that still runs every stage.
CONFIG = StudyConfig(participants=1, trials=2, modes=("manual", "bayes"), operator="scripted", n_objects=4)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted run of CONFIG."""
    out = tmp_path_factory.mktemp("reference")
    run_study(CONFIG, out, progress=False)
    return out


def _copy(src: Path, dst: Path, csv_bytes: bytes) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    (dst / CONFIG_FILE).write_bytes((src / CONFIG_FILE).read_bytes())
    (dst / "trials.csv").write_bytes(csv_bytes)


def test_config_and_versions_are_written_before_the_trials(reference) -> None:
    record = json.loads((reference / CONFIG_FILE).read_text())
    assert record["config"]["seed"] == 0 and record["config"]["modes"] == ["manual", "bayes"]
    for key in ("mjassist", "mujoco", "dm-control", "numpy", "platform"):
        assert record["versions"][key]
    summary = json.loads((reference / "summary.json").read_text())
    assert summary["versions"] == record["versions"]


@pytest.mark.parametrize("cut", [1, 7, 30])
def test_a_partial_last_row_is_cut_back_and_resume_equals_an_uninterrupted_run(
    reference, tmp_path, cut, caplog
) -> None:
    full = (reference / "trials.csv").read_bytes()
    _copy(reference, tmp_path, full[:-cut])
    run_study(CONFIG, tmp_path, resume=True, progress=False)
    assert (tmp_path / "trials.csv").read_bytes() == full
    assert "partial last row" in caplog.text


def test_resume_from_the_header_alone_reruns_every_trial(reference, tmp_path) -> None:
    full = (reference / "trials.csv").read_bytes()
    _copy(reference, tmp_path, full[: full.index(b"\n") + 1])
    run_study(CONFIG, tmp_path, resume=True, progress=False)
    assert (tmp_path / "trials.csv").read_bytes() == full


@pytest.mark.parametrize(
    ("change", "field"),
    [({"seed": 1}, "seed"), ({"participants": 2}, "participants"), ({"timeout_s": 5.0}, "timeout_s")],
)
def test_resume_with_another_config_is_refused_naming_the_field(reference, tmp_path, change, field) -> None:
    full = (reference / "trials.csv").read_bytes()
    _copy(reference, tmp_path, full)
    other = StudyConfig(**{**CONFIG.as_dict(), "modes": CONFIG.modes, **change})
    with pytest.raises(StudyFileError, match=f"different configuration.*{field}"):
        run_study(other, tmp_path, resume=True, progress=False)
    assert (tmp_path / "trials.csv").read_bytes() == full  # nothing appended


def test_resume_under_other_versions_is_refused(reference, tmp_path) -> None:
    _copy(reference, tmp_path, (reference / "trials.csv").read_bytes())
    record = json.loads((tmp_path / CONFIG_FILE).read_text())
    record["versions"]["mujoco"] = "3.0.0"
    (tmp_path / CONFIG_FILE).write_text(json.dumps(record))
    with pytest.raises(StudyFileError, match=r"other versions \(mujoco 3\.0\.0 in the study"):
        run_study(CONFIG, tmp_path, resume=True, progress=False)


@pytest.mark.parametrize(
    "damage",
    [
        lambda b: b[:20],  # the header cut mid-line
        lambda b: b"participant,trial\n" + b[b.index(b"\n") + 1 :],  # a header of other columns
        lambda b: b + b"0,1,bayes,scripted\n",  # a row with too few fields
        lambda b: b + b.splitlines(keepends=True)[1],  # a row twice
        lambda b: b.replace(b"True", b"Maybe", 1),  # an unparseable value
    ],
    ids=["truncated-header", "other-header", "short-row", "duplicate-row", "bad-value"],
)
def test_a_corrupt_trials_csv_is_refused_and_never_appended_to(reference, tmp_path, damage) -> None:
    broken = damage((reference / "trials.csv").read_bytes())
    _copy(reference, tmp_path, broken)
    with pytest.raises(StudyFileError, match=r"trials\.csv"):
        run_study(CONFIG, tmp_path, resume=True, progress=False)
    assert (tmp_path / "trials.csv").read_bytes() == broken


def test_a_missing_or_corrupt_config_is_refused(reference, tmp_path) -> None:
    _copy(reference, tmp_path, (reference / "trials.csv").read_bytes())
    (tmp_path / CONFIG_FILE).write_text("{not json")
    with pytest.raises(StudyFileError, match="not a study configuration"):
        run_study(CONFIG, tmp_path, resume=True, progress=False)
    (tmp_path / CONFIG_FILE).unlink()
    with pytest.raises(StudyFileError, match=r"no study\.json"):
        run_study(CONFIG, tmp_path, resume=True, progress=False)


def test_an_existing_study_is_not_overwritten(reference) -> None:
    before = (reference / "trials.csv").read_bytes()
    with pytest.raises(InvalidArgumentError, match="resume"):
        run_study(CONFIG, reference, progress=False)
    assert (reference / "trials.csv").read_bytes() == before


def test_summary_is_strict_json_and_names_the_direction_of_differences(reference) -> None:
    text = (reference / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    summary = json.loads(text)
    # Manual mode has no intent to be correct about: its fractions are null, not NaN.
    assert summary["modes"]["manual"]["correct_intent_fraction"]["mean"] is None
    for test in summary["paired_tests"]:
        assert test["difference"] == f"{test['a']} minus {test['b']}"


def test_results_files_are_replaced_atomically(reference, tmp_path, monkeypatch) -> None:
    """A failure while the report is written leaves the previous summary whole, and no temporary."""
    import mjassist.experiment.report as report

    _copy(reference, tmp_path, (reference / "trials.csv").read_bytes())
    (tmp_path / "summary.json").write_text('{"old": true}')

    def fail(*_args, **_kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report, "_box", fail)
    with pytest.raises(OSError):
        run_study(CONFIG, tmp_path, resume=True, progress=False)
    # summary.json was replaced whole before the plots failed; nothing half-written is left.
    assert json.loads((tmp_path / "summary.json").read_text())["config"]["seed"] == 0
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]


def test_read_rows_checks_rows_against_the_config(reference, tmp_path) -> None:
    rows = read_rows(reference / "trials.csv", CONFIG)
    assert len(rows) == 4
    smaller = StudyConfig(participants=1, trials=1, modes=CONFIG.modes, operator="scripted", n_objects=4)
    with pytest.raises(StudyFileError, match="not a trial of this study"):
        read_rows(reference / "trials.csv", smaller)


def test_a_worker_reading_another_scene_file_stops_the_study(tmp_path, user_scene_file) -> None:
    """A cluster's worker reads ``study --scene`` at the same path: another file there is refused."""
    from mjassist.experiment.study import _planned_scene

    with pytest.raises(StudyFileError, match="SHA-256 differs"):
        _planned_scene(str(user_scene_file), "0" * 64, 0, "generated")
