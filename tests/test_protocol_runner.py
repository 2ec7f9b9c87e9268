"""A participant's session through fake front ends: every step on disk in order, rows that are
evaluate's rows of the logs given, questionnaires with their scores, and resumption after a
crash, a quit or a partial line at the first step not on disk."""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
from collections.abc import Callable, Mapping
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

import mjassist as mja
from mjassist.errors import InvalidArgumentError, StudyFileError
from mjassist.experiment.evaluation import COLUMNS as EVALUATE_COLUMNS
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.strict import StrictMetrics, strict_metrics
from mjassist.experiment.trial import run_trial
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.protocol.participant_files import COLUMNS, steps
from mjassist.protocol.questionnaires import TLX_SUBSCALES, Questionnaire
from mjassist.protocol.runner import SessionResult, run_participant
from mjassist.protocol.schedule import Schedule, TrialSpec, plan_schedule

STRICT_FIELDS = [f.name for f in dataclasses.fields(StrictMetrics)]


@functools.cache
def base_log() -> TrialLog:
    """A real trial on a development scene that succeeds strictly (the scripted operator)."""
    log = run_trial(TrialSetup.prepare(2, 6), "greedy", mja.ScriptedOperator())
    assert strict_metrics(log).grasp_success
    return log


@functools.cache
def schedule(participants: int = 2, k: int = 2, practice: int = 1, sus_per_block: bool = False) -> Schedule:
    # Every scene's target is the base log's target, so that its log fits every trial.
    target = base_log().target_object
    return plan_schedule(
        participants,
        ("manual", "bayes"),
        k,
        5,
        practice_trials=practice,
        sus_per_block=sus_per_block,
        resolve=lambda seed: (seed, target),
    )


def log_for(spec: TrialSpec, outcome: str = "success") -> TrialLog:
    """The base log as the record of ``spec``: its mode, its scene's seed; "timeout" drops the
    close (nothing was grasped); "abandoned:<reason>" also adds the person's giving up."""
    base = base_log()
    events = base.events
    if outcome != "success":
        events = tuple(e for e in base.events if e.kind not in ("close", "grasp", "success"))
    if outcome.startswith("abandoned:"):
        events += (Event(base.time_s[-1], "abandoned", outcome.split(":")[1]),)
    return dataclasses.replace(
        base,
        mode=spec.mode,
        step_mode=np.full(len(base), spec.mode, "<U9"),
        scene=dataclasses.replace(base.scene, seed=spec.seed),
        events=events,
    )


def tlx_answers(participant: str, block: int) -> dict[str, int]:
    """Known TLX answers: 10 x block + the subscale's index + the participant's number."""
    p = int(participant[1:])
    return {k: 10 * block + i + p for i, k in enumerate(TLX_SUBSCALES)}


class FakeFrontEnd:
    """``run_trial``, ``ask`` and ``show`` from a script; ``outcome(spec)`` says how a trial
    ends ("success", "timeout", "abandoned:<reason>", "stop": None, "crash": an exception)."""

    def __init__(
        self,
        outcome: Callable[[TrialSpec], str] = lambda spec: "success",
        stop_at: str | None = None,
        answers: Callable[[Questionnaire, int], Mapping[str, object]] | None = None,
    ) -> None:
        self.outcome, self.stop_at, self.answers = outcome, stop_at, answers
        self.trials: list[tuple[int, int]] = []
        self.asked: list[str] = []
        self.shown: list[str] = []
        self.block = 0

    def run_trial(self, spec: TrialSpec) -> TrialLog | None:
        self.trials.append(spec.key)
        self.block = spec.block
        how = self.outcome(spec)
        if how == "crash":
            raise RuntimeError("the viewer crashed")
        return None if how == "stop" else log_for(spec, how)

    def ask(self, q: Questionnaire) -> Mapping[str, object] | None:
        self.asked.append(q.name)
        if q.name == self.stop_at:
            return None
        if self.answers is not None:
            return self.answers(q, self.block)
        if q.name == "tlx":
            return tlx_answers(self.participant, self.block)
        if q.name == "sus":
            return {i.key: 3 for i in q.items}
        return {"preference": "B"}

    def show(self, text: str) -> None:
        self.shown.append(text)

    def run(self, s: Schedule, participant: str, out: Path) -> SessionResult:
        self.participant = participant
        return run_participant(s, participant, out, self.run_trial, self.ask, self.show)


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_a_session_writes_every_step_in_order(tmp_path: Path) -> None:
    s = schedule()
    part = s.participant("P02")
    fails = {
        (t.block, t.trial) for t in part.trials if t.mode == "manual" and t.scene == 1 and not t.practice
    }
    front = FakeFrontEnd(lambda spec: "timeout" if spec.key in fails else "success")
    result = front.run(s, "P02", tmp_path)
    assert result.completed and result.next_step is None
    assert (result.trials_done, result.trials_total) == (6, 6)
    assert (result.questionnaires_done, result.questionnaires_total) == (4, 4)
    assert front.trials == [t.key for t in part.trials]
    assert front.asked == ["tlx", "tlx", "sus", "preference"]
    assert front.shown[0].startswith("Welcome, participant P02.") and front.shown[-1].startswith("Thank you")
    assert any("practice is over" in text for text in front.shown)

    folder = tmp_path / "P02"
    with (folder / "trials.csv").open(newline="") as f:
        header = next(csv.reader(f))
    assert header == COLUMNS and header[: len(EVALUATE_COLUMNS)] == EVALUATE_COLUMNS
    rows = read_rows(folder / "trials.csv")
    assert len(rows) == 6
    for row, spec in zip(rows, part.trials, strict=True):
        expected = strict_metrics(log_for(spec, "timeout" if spec.key in fails else "success")).as_dict()
        for name in STRICT_FIELDS:
            assert row[name] == str(expected[name]), name
        assert row["outcome"] == ("timeout" if spec.key in fails else "success")
        assert (row["operator"], row["participant"], row["mode"], row["label"]) == (
            "P02",
            "P02",
            spec.mode,
            spec.label,
        )
        assert (row["block"], row["trial"], row["practice"]) == (
            str(spec.block),
            str(spec.trial),
            str(spec.practice),
        )
        assert (row["scene"], row["split"], row["seed"]) == (str(spec.scene), spec.split, str(spec.seed))
        assert row["target_object"] == str(spec.target_object) and row["timeout_s"] == "20.0"
        started, ended = datetime.fromisoformat(row["started"]), datetime.fromisoformat(row["ended"])
        assert (
            started <= ended and started.utcoffset() is not None and started.utcoffset().total_seconds() == 0
        )
    assert [r["outcome"] for r in rows].count("timeout") == 1

    answers = [json.loads(line) for line in (folder / "answers.jsonl").read_text().splitlines()]
    assert [(a["questionnaire"], a["block"]) for a in answers] == [
        ("tlx", 1),
        ("tlx", 2),
        ("sus", 0),
        ("preference", 0),
    ]
    for a in answers[:2]:
        known = tlx_answers("P02", a["block"])
        assert a["answers"] == known and a["score"] == pytest.approx(np.mean(list(known.values())))
        assert a["mode"] == part.blocks[a["block"] - 1].mode and a["duration_s"] >= 0
    assert answers[2]["score"] == 50.0 and answers[3]["answers"] == {"preference": "B"}

    session = json.loads((folder / "session.json").read_text())
    assert [r["status"] for r in session["runs"]] == ["completed"] and session["ended"] is not None
    assert set(session["runs"][0]) == {"started", "ended", "status", "resumed_at", "versions", "machine"}
    assert json.loads((folder / "schedule.json").read_text())["plan_sha256"] == s.sha256

    again = FakeFrontEnd()
    assert again.run(s, "P02", tmp_path).completed and again.trials == [] and again.asked == []


def test_a_crash_resumes_at_the_trial_in_progress(tmp_path: Path) -> None:
    s = schedule()
    part = s.participant("P01")
    crash = part.trials[2].key
    front = FakeFrontEnd(lambda spec: "crash" if spec.key == crash else "success")
    with pytest.raises(RuntimeError, match="crashed"):
        front.run(s, "P01", tmp_path)
    assert len(read_rows(tmp_path / "P01" / "trials.csv")) == 2
    session = json.loads((tmp_path / "P01" / "session.json").read_text())
    assert session["runs"][-1]["status"] == "error"

    resumed = FakeFrontEnd()
    result = resumed.run(s, "P01", tmp_path)
    assert result.completed
    assert resumed.trials == [t.key for t in part.trials[2:]]  # from the trial in progress on
    assert "Welcome back: the session continues at block A trial 3." in resumed.shown[0]
    rows = read_rows(tmp_path / "P01" / "trials.csv")
    assert [(int(r["block"]), int(r["trial"])) for r in rows] == [t.key for t in part.trials]
    session = json.loads((tmp_path / "P01" / "session.json").read_text())
    assert [r["status"] for r in session["runs"]] == ["error", "completed"]
    assert session["runs"][1]["resumed_at"] == "block A trial 3"


def test_quitting_stops_and_resumes_at_the_same_step(tmp_path: Path) -> None:
    s = schedule()
    part = s.participant("P01")
    quit_at = part.trials[1].key
    front = FakeFrontEnd(lambda spec: "abandoned:quit" if spec.key == quit_at else "success")
    result = front.run(s, "P01", tmp_path)
    assert not result.completed and result.next_step == "block A trial 2" and result.trials_done == 1
    assert json.loads((tmp_path / "P01" / "session.json").read_text())["runs"][-1]["status"] == "stopped"
    # The front end stops in a questionnaire: the trials are kept, the questionnaire asked again.
    front = FakeFrontEnd(stop_at="tlx")
    result = front.run(s, "P01", tmp_path)
    assert front.trials == [t.key for t in part.blocks[0].trials[1:]] and front.asked == ["tlx"]
    assert result.next_step == "block A tlx"
    front = FakeFrontEnd(lambda spec: "stop")
    assert front.run(s, "P01", tmp_path).next_step == "block B trial 1" and front.asked == ["tlx"]
    assert front.trials == [part.blocks[1].trials[0].key]


def test_a_partial_last_line_is_cut_before_appending(tmp_path: Path) -> None:
    s = schedule()
    FakeFrontEnd(stop_at="tlx").run(s, "P01", tmp_path)
    trials, answers = tmp_path / "P01" / "trials.csv", tmp_path / "P01" / "answers.jsonl"
    with trials.open("a") as f:
        f.write("0,P01,manual,te")  # a crash mid-row
    answers.write_text('{"questionnaire": "tl')  # and mid-line
    assert FakeFrontEnd().run(s, "P01", tmp_path).completed
    rows = read_rows(trials)
    assert len(rows) == 6 and all(r["participant"] == "P01" for r in rows)
    assert [json.loads(line)["questionnaire"] for line in answers.read_text().splitlines()] == [
        "tlx",
        "tlx",
        "sus",
        "preference",
    ]


def test_an_abandoned_trial_is_recorded_as_abandoned(tmp_path: Path) -> None:
    s = schedule()
    FakeFrontEnd(lambda spec: "abandoned:next_target" if spec.trial == 2 else "success").run(
        s, "P01", tmp_path
    )
    rows = read_rows(tmp_path / "P01" / "trials.csv")
    given_up = [r for r in rows if r["trial"] == "2"]
    assert len(given_up) == 2 and {r["outcome"] for r in given_up} == {"abandoned"}
    assert all(r["grasp_success"] == "False" and r["time_to_success_s"] == "20.0" for r in given_up)


def test_the_sus_can_follow_every_block() -> None:
    part = schedule(sus_per_block=True).participant("P01")
    names = [(name, block) for name, block, _ in steps(part, True) if name != "trial"]
    assert names == [("tlx", 1), ("sus", 1), ("tlx", 2), ("sus", 2), ("preference", 0)]


def test_another_plan_or_other_versions_are_refused(tmp_path: Path) -> None:
    s = schedule()
    FakeFrontEnd(stop_at="tlx").run(s, "P01", tmp_path)
    other = schedule(k=3)
    with pytest.raises(StudyFileError, match="holds P01's session of another plan"):
        FakeFrontEnd().run(other, "P01", tmp_path)
    moved = dataclasses.replace(s, versions={**s.versions, "mujoco": "0.0.1"})
    with pytest.raises(StudyFileError, match=r"other versions than the plan \(mujoco 0.0.1 in the plan"):
        FakeFrontEnd().run(moved, "P01", tmp_path)
    (tmp_path / "P01" / "schedule.json").unlink()
    with pytest.raises(StudyFileError, match=r"has session files but no schedule\.json"):
        FakeFrontEnd().run(s, "P01", tmp_path)
    with pytest.raises(InvalidArgumentError, match="unknown participant 'P07'"):
        FakeFrontEnd().run(s, "P07", tmp_path)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda log: dataclasses.replace(log, mode="greedy"), "a session trial's mode is fixed"),
        (  # the assistance toggled halfway
            lambda log: dataclasses.replace(
                log, step_mode=np.where(np.arange(len(log)) < 50, log.mode, "bayes").astype("<U9")
            ),
            "a session trial's mode is fixed",
        ),
        (lambda log: dataclasses.replace(log, target_object=log.target_object + 1), "the schedule has seed"),
        (
            lambda log: dataclasses.replace(log, scene=dataclasses.replace(log.scene, seed=3)),
            "ran scene seed 3",
        ),
        (lambda log: dataclasses.replace(log, timeout_s=30.0), "not the planned 20.0 s"),
    ],
)
def test_logs_that_do_not_match_their_trial_are_refused(tmp_path: Path, change, match: str) -> None:
    s = schedule()
    front = FakeFrontEnd()
    with pytest.raises(InvalidArgumentError, match=match):
        run_participant(s, "P01", tmp_path, lambda spec: change(log_for(spec)), front.ask, front.show)
    assert not (tmp_path / "P01" / "trials.csv").exists()


def test_invalid_answers_are_refused_and_not_written(tmp_path: Path) -> None:
    s = schedule()
    front = FakeFrontEnd(answers=lambda q, block: {**tlx_answers("P01", block), "mental": 101})
    with pytest.raises(
        InvalidArgumentError, match=r"mental \(Mental demand\): give a whole number from 0 to 100"
    ):
        front.run(s, "P01", tmp_path)
    assert not (tmp_path / "P01" / "answers.jsonl").exists()
    assert len(read_rows(tmp_path / "P01" / "trials.csv")) == 3  # block A's trials are kept
    # An answers file edited by hand is refused on resume, naming the line.
    (tmp_path / "P01" / "answers.jsonl").write_text(
        json.dumps(
            {
                "participant": "P01",
                "questionnaire": "tlx",
                "block": 1,
                "mode": "manual",
                "answers": {"mental": 5},
            }
        )
        + "\n"
    )
    with pytest.raises(StudyFileError, match=r"answers.jsonl line 1 is invalid \(tlx: item physical"):
        FakeFrontEnd().run(s, "P01", tmp_path)
