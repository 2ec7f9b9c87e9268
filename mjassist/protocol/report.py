"""A session study's report (``mjassist session report``): every participant's files read back.

Into ``out`` (default ``<study>/report/``): ``trials.csv`` (every participant's measured trials,
practice left out: evaluate's columns, ``operator`` = the participant, then the session's),
``summary.json``, the plots and the trial tables of ``report.md`` as ``evaluate`` makes them
(``eval_summary``: pairs by (scene, participant), per participant and pooled; the plots show
the pooled group when there is more than one participant), and the questionnaires:
``questionnaires.csv`` (one row per answer and per score) and ``questionnaires.json`` with
``report.md``'s sections on them and on each participant's success and time (``analysis``: the
participant as the unit).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError
from mjassist.outputs import atomic_path, check_out_dir, strict, write_json
from mjassist.protocol import analysis
from mjassist.protocol.participant_files import COLUMNS, ParticipantFiles
from mjassist.protocol.questionnaires import TLX_SUBSCALES
from mjassist.protocol.runner import SessionResult, progress
from mjassist.protocol.schedule import Schedule

QUESTIONNAIRES_FORMAT = "mjassist-session-questionnaires"
ANSWER_COLUMNS = ["participant", "questionnaire", "block", "label", "mode", "item", "value", "started",
                  "ended", "duration_s"]  # fmt: skip
# Per participant and mode over the measured trials: name, column, how.
PERFORMANCE = (
    ("grasp_success_rate", "grasp_success", np.mean),
    ("median_time_to_success_s", "time_to_success_s", np.median),
    ("mean_key_presses", "key_presses", np.mean),
)


@dataclass(frozen=True)
class StudyData:
    """What a study's folder holds: the ``schedule``, each participant's ``progress`` (those with
    a folder), the measured trials' ``rows`` and the questionnaires' ``answers`` records."""

    schedule: Schedule
    progress: Mapping[str, SessionResult]
    rows: list[dict[str, str]]
    practice_rows: int
    answers: list[dict[str, Any]]


def read_study(study_dir: str | Path) -> StudyData:
    """Every participant's files in ``study_dir``, checked against its schedule.json."""
    study = Path(study_dir)
    schedule = Schedule.load(study / "schedule.json")
    found: dict[str, SessionResult] = {}
    rows, answers, practice = [], [], 0
    for pid in schedule.ids:
        files = ParticipantFiles(study, schedule, pid)
        if not files.check_plan():
            continue
        found[pid] = progress(files)
        mine = files.rows()
        rows += [r for r in mine if r["practice"] == "False"]
        practice += len(mine) - len([r for r in mine if r["practice"] == "False"])
        answers += files.answers()
    if not found:
        raise InvalidArgumentError(
            f"{study} has no participant's session yet; run `mjassist session run` first"
        )
    return StudyData(schedule, found, rows, practice, answers)


def performance(rows: Sequence[Mapping[str, str]], modes: Sequence[str]) -> dict[str, Any]:
    """Each participant's grasp success rate, median time to success (failures at the timeout)
    and mean key presses per mode, compared across modes (``analysis.compare_modes``)."""
    from mjassist.experiment.eval_summary import parse_rows

    table = parse_rows(rows)
    out = {}
    for name, column, how in PERFORMANCE:
        values: dict[str, dict[str, float]] = {}
        for p in dict.fromkeys(table["operator"].tolist()):
            mine = table["operator"] == p
            values[p] = {
                m: float(how(table[column][mine & (table["mode"] == m)].astype(np.float64)))
                for m in modes
                if np.any(mine & (table["mode"] == m))
            }
        out[name] = analysis.compare_modes(values, modes)
    return out


def questionnaire_stats(data: StudyData) -> dict[str, Any]:
    """Per-block questionnaires compared across modes (raw TLX, its subscales, and the SUS when
    asked per block), the end SUS described, and the preference counted per mode and position."""
    config = data.schedule.config
    modes = list(config.modes)
    per_block: dict[str, dict[str, dict[str, float]]] = {}
    end_sus: list[float] = []
    counts = {m: 0 for m in modes}
    by_label: dict[str, int] = {}
    for rec in data.answers:
        p, name, mode = rec["participant"], rec["questionnaire"], rec["mode"]
        if name == "preference":
            label = rec["answers"]["preference"]
            preferred = {b.label: b.mode for b in data.schedule.participant(p).blocks}[label]
            counts[preferred] += 1
            by_label[label] = by_label.get(label, 0) + 1
        elif rec["block"] == 0:
            end_sus.append(float(rec["score"]))
        else:
            measures = {"raw_tlx": rec["score"]} | {f"tlx_{k}": rec["answers"][k] for k in TLX_SUBSCALES}
            for measure, v in (measures if name == "tlx" else {"sus": rec["score"]}).items():
                per_block.setdefault(measure, {}).setdefault(p, {})[mode] = float(v)
    return strict(
        {
            "kind": QUESTIONNAIRES_FORMAT,
            "modes": modes,
            "baseline": config.baseline,
            "sus_per_block": config.sus_per_block,
            "methods": analysis.METHODS,
            "per_block": {m: analysis.compare_modes(v, modes) for m, v in per_block.items()},
            "sus_end": analysis.describe(end_sus) if not config.sus_per_block else None,
            "preference": {"n": sum(counts.values()), "by_mode": counts, "by_block_position": by_label},
        }
    )


def _write_answers_csv(answers: Sequence[Mapping[str, Any]], path: Path) -> None:
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=ANSWER_COLUMNS)
        writer.writeheader()
        for rec in answers:
            base = {k: rec[k] for k in ANSWER_COLUMNS if k in rec}
            for item, value in rec["answers"].items():
                writer.writerow({**base, "item": item, "value": value})
            if rec["score"] is not None:
                writer.writerow({**base, "item": "score", "value": rec["score"]})


def _write_rows(rows: Sequence[Mapping[str, str]], path: Path) -> None:
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def report(study_dir: str | Path, out: str | Path | None = None, *, seed: int = 0) -> dict[str, Any]:
    """Write the study's report files (see the module docstring) into ``out`` (default
    ``<study_dir>/report``); ``seed`` seeds the bootstrap. Returns {"summary", "questionnaires",
    "performance"}."""
    from mjassist.experiment.eval_plots import plot
    from mjassist.experiment.eval_report import write_report
    from mjassist.experiment.eval_summary import POOLED, summarize
    from mjassist.protocol.report_md import session_markdown

    data = read_study(study_dir)
    config = data.schedule.config
    target = check_out_dir(Path(study_dir) / "report" if out is None else out)
    if not data.rows:
        raise InvalidArgumentError(f"{study_dir} has no measured trial yet (only practice); run more first")
    if not any(r["mode"] == config.baseline for r in data.rows):
        raise InvalidArgumentError(
            f"{study_dir} has no measured trial in the baseline mode {config.baseline!r} yet; run more first"
        )
    _write_rows(data.rows, target / "trials.csv")
    summary = summarize(data.rows, baseline=config.baseline, seed=seed)
    write_json(target / "summary.json", summary)
    write_report(summary, target)
    # A panel per participant does not fit a page: the plots show the pooled group.
    shown = (
        summary
        if len(summary["operators"]) == 1
        else {**summary, "groups": {POOLED: summary["groups"][POOLED]}}
    )
    plot(data.rows, shown, target)
    questionnaires = questionnaire_stats(data)
    per_participant = strict({"methods": analysis.METHODS, **performance(data.rows, config.modes)})
    write_json(target / "questionnaires.json", {**questionnaires, "performance": per_participant})
    _write_answers_csv(data.answers, target / "questionnaires.csv")
    trials_md = (target / "report.md").read_text()
    with atomic_path(target / "report.md") as tmp:
        tmp.write_text(session_markdown(data, questionnaires, per_participant, trials_md))
    return {"summary": summary, "questionnaires": questionnaires, "performance": per_participant}
