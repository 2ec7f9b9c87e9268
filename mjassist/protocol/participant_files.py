"""One participant's files, ``<study>/<ID>/``, appended and fsynced as the session goes.

- ``schedule.json``: the participant's part of the plan (every trial as the viewer runs it) and
  the plan's sha256; a session of another plan is refused.
- ``trials.csv``: one row per completed trial, evaluate's columns (``evaluation.COLUMNS``: the
  strict metrics, ``operator`` = the participant's ID) and then ``SESSION_COLUMNS`` (participant,
  block, label, trial, practice, started, ended wall-clock times in UTC, the ``metrics`` outcome).
- ``answers.jsonl``: one line per questionnaire (its answers, score and timings).
- ``session.json``: every run of the session (started, ended, status, where it resumed, versions,
  machine); nothing that identifies a person (no host or user name).

A crash loses at most the trial or questionnaire in progress: the resume point is the first
step of the schedule not on disk (``done``); a partial last line is cut before appending.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import platform
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mjassist.errors import StudyFileError
from mjassist.experiment import results_file
from mjassist.experiment.evaluation import COLUMNS as EVALUATE_COLUMNS
from mjassist.experiment.trial_log import TrialLog
from mjassist.outputs import write_json
from mjassist.protocol.questionnaires import QUESTIONNAIRES, questionnaire, validate_answers
from mjassist.protocol.schedule import ParticipantSchedule, Schedule, TrialSpec

PART_FORMAT = "mjassist-session-participant-schedule"
SESSION_FORMAT = "mjassist-session-participant"
SESSION_COLUMNS = ["participant", "block", "label", "trial", "practice", "started", "ended", "outcome"]
COLUMNS = [*EVALUATE_COLUMNS, *SESSION_COLUMNS]
KEY_COLUMNS = ["block", "trial"]
PLANNED_COLUMNS = ("operator", "mode", "scene", "split", "seed", "practice")  # a row's, as planned
Step = tuple[str, int, int]  # ("trial", block, trial) or (questionnaire, block, 0); block 0: the end


def now() -> str:
    """The wall clock in UTC, ISO 8601 with milliseconds."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def trial_row(spec: TrialSpec, log: TrialLog, started: str, ended: str) -> dict[str, object]:
    """The trials.csv row of ``spec`` run as ``log``: evaluate's columns (a failure's time to
    success at the scheduled timeout when the log has none) and the session's."""
    from mjassist.experiment.executors import worker_versions
    from mjassist.experiment.metrics import metrics
    from mjassist.experiment.strict import strict_metrics

    m = strict_metrics(log).as_dict()
    if not m["grasp_success"] and not math.isfinite(float(m["time_to_success_s"])):  # type: ignore[arg-type]
        m["time_to_success_s"] = spec.timeout_s  # censored at the timeout, as evaluate's are
    return {
        "scene": spec.scene,
        "operator": spec.participant,
        "mode": spec.mode,
        "split": spec.split,
        "seed": spec.seed,
        "target_object": log.target_object,
        "intended": log.intended,
        "candidates": len(log.plan.bank),
        **m,
        "timeout_s": spec.timeout_s,
        "versions": worker_versions(),
        "participant": spec.participant,
        "block": spec.block,
        "label": spec.label,
        "trial": spec.trial,
        "practice": spec.practice,
        "started": started,
        "ended": ended,
        "outcome": metrics(log).outcome,
    }


def _machine() -> dict[str, object]:
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "cpus": os.cpu_count(),
    }


def _cut_partial(path: Path) -> None:
    """Cut an unterminated last line (a crash mid-write) so that the next line starts clean."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)
            results_file.sync(f)


class ParticipantFiles:
    """The files of ``participant`` (an ID of ``schedule``) under ``study_dir``/<ID>/."""

    def __init__(self, study_dir: str | Path, schedule: Schedule, participant: str) -> None:
        self.schedule = schedule
        self.part: ParticipantSchedule = schedule.participant(participant)
        self.folder = Path(study_dir) / self.part.id
        self.schedule_path = self.folder / "schedule.json"
        self.trials_path = self.folder / "trials.csv"
        self.answers_path = self.folder / "answers.jsonl"
        self.session_path = self.folder / "session.json"
        self._specs = {t.key: t for t in self.part.trials}

    # ---- the participant's schedule -------------------------------------------------------------

    def part_record(self) -> dict[str, Any]:
        return {
            "format": PART_FORMAT,
            "plan_sha256": self.schedule.sha256,
            "config": self.schedule.config.as_dict(),
            "participant": self.part.as_dict(),
            "trials": [dataclasses.asdict(t) for t in self.part.trials],
            "planned_with": dict(self.schedule.versions),
        }

    def check_plan(self) -> bool:
        """Whether the folder holds this plan's session (False: nothing yet); StudyFileError if it
        holds another plan's, or files without their schedule.json."""
        if not self.schedule_path.is_file():
            if self.trials_path.exists() or self.answers_path.exists():
                raise StudyFileError(
                    f"{self.folder} has session files but no schedule.json; restore it or use another folder"
                )
            return False
        try:
            stored = json.loads(self.schedule_path.read_text())
            ok = stored["format"] == PART_FORMAT
            sha, pid = stored["plan_sha256"], stored["participant"]["id"]
        except (ValueError, KeyError, TypeError) as err:
            raise StudyFileError(f"{self.schedule_path} is corrupt ({err}); restore it") from None
        if not ok or sha != self.schedule.sha256 or pid != self.part.id:
            raise StudyFileError(
                f"{self.folder} holds {pid}'s session of another plan (sha256 {str(sha)[:12]}, this "
                f"plan {self.schedule.sha256[:12]}); run it with its own schedule.json or another folder"
            )
        return True

    def start(self) -> None:
        """Create the folder and its schedule.json, or check they are this plan's."""
        if not self.check_plan():
            self.folder.mkdir(parents=True, exist_ok=True)
            write_json(self.schedule_path, self.part_record())

    # ---- reading back -----------------------------------------------------------------------------

    def rows(self) -> list[dict[str, str]]:
        """The completed trials' rows; StudyFileError for a row that is not a trial of this
        schedule (a key, mode, scene or seed that differs from the plan's)."""

        def belongs(row: Mapping[str, str]) -> bool:
            try:
                spec = self._specs[(int(row["block"]), int(row["trial"]))]
            except (KeyError, ValueError):
                return False
            planned = (
                spec.participant,
                spec.mode,
                str(spec.scene),
                spec.split,
                str(spec.seed),
                str(spec.practice),
            )
            return (
                row["operator"],
                row["mode"],
                row["scene"],
                row["split"],
                row["seed"],
                row["practice"],
            ) == planned

        return results_file.read_keyed_rows(self.trials_path, COLUMNS, KEY_COLUMNS, belongs, "a session's")

    def answers(self) -> list[dict[str, Any]]:
        """The questionnaires answered, in order; StudyFileError for a line that does not parse,
        is not a questionnaire of this schedule, repeats one, or holds invalid answers."""
        if not self.answers_path.is_file():
            return []
        planned = steps(self.part, self.schedule.config.sus_per_block)
        expected = {(name, block) for name, block, _ in planned if name != "trial"}
        modes = {b.number: b.mode for b in self.part.blocks} | {0: ""}
        labels = [b.label for b in self.part.blocks]
        records, seen = [], set()
        for n, line in enumerate(self.answers_path.read_text().splitlines(keepends=True), start=1):
            if not line.endswith("\n"):
                break  # a partial last line: cut before the next append
            try:
                rec = json.loads(line)
                key = (rec["questionnaire"], int(rec["block"]))
                if rec["questionnaire"] not in QUESTIONNAIRES or key not in expected or key in seen:
                    raise ValueError(f"{key} is not a questionnaire of this schedule, or is there twice")
                if rec["mode"] != modes[key[1]] or rec["participant"] != self.part.id:
                    raise ValueError(
                        f"{rec['participant']!r} mode {rec['mode']!r}: not {self.part.id}'s block {key[1]}"
                    )
                validate_answers(questionnaire(rec["questionnaire"], labels), rec["answers"])
            except (ValueError, KeyError, TypeError) as err:
                text = " ".join(str(err).split())
                raise StudyFileError(
                    f"{self.answers_path} line {n} is invalid ({text}); restore it"
                ) from None
            seen.add(key)
            records.append(rec)
        return records

    def done(self) -> set[Step]:
        """The steps on disk."""
        found: set[Step] = {("trial", int(r["block"]), int(r["trial"])) for r in self.rows()}
        return found | {(a["questionnaire"], int(a["block"]), 0) for a in self.answers()}

    # ---- appending --------------------------------------------------------------------------------

    def append_row(self, row: Mapping[str, object]) -> None:
        """Append one trial's row (the header first in a new file), fsynced."""
        new = not self.trials_path.exists()
        if not new:
            results_file.repair(self.trials_path)
        with self.trials_path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            if new:
                writer.writeheader()
            writer.writerow(row)
            results_file.sync(f)

    def append_answers(self, record: Mapping[str, Any]) -> None:
        """Append one questionnaire's record as a JSON line, fsynced."""
        if self.answers_path.exists():
            _cut_partial(self.answers_path)
        with self.answers_path.open("a") as f:
            f.write(json.dumps(record, allow_nan=False) + "\n")
            results_file.sync(f)

    # ---- session.json -------------------------------------------------------------------------------

    def begin_run(self, resumed_at: str | None) -> None:
        """Record a run starting (an earlier run still "running" was interrupted)."""
        record = self._session()
        for run in record["runs"]:
            if run["status"] == "running":
                run["status"] = "interrupted"
        from mjassist.provenance import versions

        run = {"started": now(), "ended": None, "status": "running", "resumed_at": resumed_at}
        record["runs"].append({**run, "versions": versions(), "machine": _machine()})
        record["started"] = record["started"] or run["started"]
        write_json(self.session_path, record)

    def end_run(self, status: str) -> None:
        """Record the run ending: "completed" (the whole schedule is on disk) or "stopped"."""
        record = self._session()
        if not record["runs"]:
            raise StudyFileError(f"{self.session_path} has no run to end")
        record["runs"][-1].update(ended=now(), status=status)
        if status == "completed":
            record["ended"] = record["runs"][-1]["ended"]
        write_json(self.session_path, record)

    def _session(self) -> dict[str, Any]:
        if not self.session_path.is_file():
            sha = self.schedule.sha256
            return {"format": SESSION_FORMAT, "participant": self.part.id, "plan_sha256": sha,
                    "started": None, "ended": None, "runs": []}  # fmt: skip
        try:
            record: dict[str, Any] = json.loads(self.session_path.read_text())
            if record["format"] != SESSION_FORMAT or not isinstance(record["runs"], list):
                raise ValueError(f"format {record['format']!r}")
        except (ValueError, KeyError, TypeError) as err:
            raise StudyFileError(f"{self.session_path} is corrupt ({err}); restore it") from None
        return record


def steps(part: ParticipantSchedule, sus_per_block: bool) -> list[Step]:
    """A participant's session in order: each block's trials, then its TLX (and SUS, if per
    block); at the end (block 0) the SUS (if not per block) and the preference."""
    out: list[Step] = []
    for block in part.blocks:
        out += [("trial", block.number, t.trial) for t in block.trials]
        out += [("tlx", block.number, 0)] + ([("sus", block.number, 0)] if sus_per_block else [])
    return out + ([] if sus_per_block else [("sus", 0, 0)]) + [("preference", 0, 0)]
