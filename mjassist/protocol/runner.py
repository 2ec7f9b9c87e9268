"""One participant's session, front-end free: the schedule's steps through three callables.

``run_participant`` shows the instructions, then for each block its practice and measured trials
and its TLX (and SUS, when planned per block), and at the end the SUS and the preference. The
front end (the viewer, or fakes in tests) provides:

- ``run_trial(spec) -> TrialLog | None``: runs one ``TrialSpec`` (its scene set up with
  ``prepare(spec.seed, spec.n_objects, target=spec.target_object)``, in ``spec.mode`` without a
  way to change it, given up after ``spec.timeout_s``); None, or a log abandoned with reason
  ``quit``, stops the session there (the trial is not recorded and runs again on resume);
- ``ask(questionnaire) -> answers | None``: the answers ({item key: value}); None stops;
- ``show(text)``: a text to read (the instructions, a block's start, the end).

Each finished step is on disk before the next begins (``participant_files``); run again, the
session resumes at the first step not on disk. A different plan's folder, or a machine whose
result-moving versions differ from the plan's (scenes and targets would differ), is refused.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError, StudyFileError
from mjassist.experiment.trial_log import TrialLog
from mjassist.protocol.participant_files import ParticipantFiles, Step, now, steps, trial_row
from mjassist.protocol.questionnaires import Questionnaire, questionnaire, validate_answers
from mjassist.protocol.schedule import Block, ParticipantSchedule, Schedule, TrialSpec

RunTrial = Callable[[TrialSpec], TrialLog | None]
Ask = Callable[[Questionnaire], Mapping[str, object] | None]
Show = Callable[[str], None]


@dataclass(frozen=True)
class SessionResult:
    """Where a participant's session stands: steps on disk of all, and the next one (None when
    ``completed``)."""

    participant: str
    completed: bool
    trials_done: int
    trials_total: int
    questionnaires_done: int
    questionnaires_total: int
    next_step: str | None


def check_versions(schedule: Schedule) -> None:
    """Refuse to run where a result-moving version differs from the plan's: the scenes, and the
    targets the plan fixed on them, would not be the same."""
    from mjassist.provenance import RESULT_VERSIONS, differences, versions

    moved = {k: v for k, v in differences(schedule.versions, versions()).items() if k in RESULT_VERSIONS}
    if moved:
        listed = "; ".join(f"{k} {a} in the plan, {b} here" for k, (a, b) in moved.items())
        raise StudyFileError(f"this machine runs other versions than the plan ({listed}); install the plan's")


def describe_step(part: ParticipantSchedule, step: Step) -> str:
    """A step in words: "block B trial 3", "block B tlx", "the end sus"."""
    name, block, trial = step
    where = f"block {part.blocks[block - 1].label}" if block else "the end"
    return f"{where} trial {trial}" if name == "trial" else f"{where} {name}"


def progress(files: ParticipantFiles) -> SessionResult:
    """The state of ``files``' session."""
    plan = steps(files.part, files.schedule.config.sus_per_block)
    done = files.done()
    todo = [s for s in plan if s not in done]
    trials = [s for s in plan if s[0] == "trial"]
    return SessionResult(
        files.part.id,
        not todo,
        sum(s in done for s in trials),
        len(trials),
        sum(s in done for s in plan if s[0] != "trial"),
        len(plan) - len(trials),
        describe_step(files.part, todo[0]) if todo else None,
    )


def instructions(schedule: Schedule, part: ParticipantSchedule, resumed_at: str | None) -> str:
    c = schedule.config
    labels = ", ".join(b.label for b in part.blocks)
    practice = f"{_trials(c.practice_trials, 'practice trial')}, then " if c.practice_trials else ""
    sus = "and about the system's usability " if c.sus_per_block else ""
    lines = [
        f"Welcome, participant {part.id}.",
        f"You will grasp objects with a robot gripper in {len(part.blocks)} blocks ({labels}). The "
        "assistance works differently in each block; you are not told how.",
        f"Each block has {practice}{_trials(c.trials_per_block, 'trial')} that count. In each trial, "
        f"grasp the highlighted target object; a trial ends after {c.timeout_s:g} s.",
        f"After each block you answer questions about the workload {sus}(scales from 0 to 100); at the "
        "end, questions about the system and which block you preferred.",
        "Take a break between blocks whenever you like.",
    ]
    if resumed_at is not None:
        lines.insert(1, f"Welcome back: the session continues at {resumed_at}.")
    return "\n".join(lines)


def _check_log(spec: TrialSpec, log: object) -> TrialLog:
    """``log`` as the record of ``spec``: the scheduled mode at every step, target and scene."""
    if not isinstance(log, TrialLog):
        raise InvalidTypeError(f"run_trial must return a TrialLog or None; got {type(log).__name__}")
    what = f"run_trial({spec.participant} block {spec.block} trial {spec.trial})"
    if len(log) == 0:
        raise InvalidArgumentError(f"{what} returned a log without steps")
    if log.mode != spec.mode or np.any(log.modes != spec.mode):
        raise InvalidArgumentError(
            f"{what} ran in {sorted(set(log.modes.tolist()) | {log.mode})}, not {spec.mode!r}: "
            "a session trial's mode is fixed (the assistance key must not change it)"
        )
    seed = getattr(log.scene, "seed", None)
    if log.target_object != spec.target_object or (seed is not None and seed != spec.seed):
        raise InvalidArgumentError(
            f"{what} ran scene seed {seed} target {log.target_object}; the schedule has seed "
            f"{spec.seed} target {spec.target_object}"
        )
    if not (np.isnan(log.timeout_s) or log.timeout_s == spec.timeout_s):
        raise InvalidArgumentError(
            f"{what} timed out at {log.timeout_s} s, not the planned {spec.timeout_s} s"
        )
    return log


def _quit(log: TrialLog | None) -> bool:
    return log is None or any(e.detail == "quit" for e in log.events_of("abandoned"))


def block_text(schedule: Schedule, block: Block, trial: int) -> str:
    """What a participant reads as ``block`` begins (or continues at ``trial``)."""
    c = schedule.config
    again = "continues" if trial > 1 else "begins"
    practice = f"{_trials(c.practice_trials, 'practice trial')}, then " if c.practice_trials else ""
    where = f"Block {block.label} ({block.number} of {len(c.modes)})"
    return f"{where} {again}: {practice}{_trials(c.trials_per_block, 'trial')}."


def _trials(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _answer(files: ParticipantFiles, name: str, block: Block | None, ask: Ask) -> bool:
    """Ask questionnaire ``name`` (about ``block``, or the session at the end) and append its
    record; False if the front end stopped instead."""
    q = questionnaire(name, [b.label for b in files.part.blocks])
    about = f"block {block.label}, which you just finished" if block else "the whole session"
    q = dataclasses.replace(q, context=f"About {about}.")
    started, t0 = now(), time.monotonic()
    answers = ask(q)
    if answers is None:
        return False
    valid = validate_answers(q, answers)
    files.append_answers(
        {
            "participant": files.part.id,
            "questionnaire": name,
            "block": block.number if block else 0,
            "label": block.label if block else "",
            "mode": block.mode if block else "",
            "answers": valid,
            "score": q.score(valid),
            "started": started,
            "ended": now(),
            "duration_s": round(time.monotonic() - t0, 3),
        }
    )
    return True


def run_participant(
    schedule: Schedule, participant: str, out_dir: str | Path, run_trial: RunTrial, ask: Ask, show: Show
) -> SessionResult:
    """Run (or resume) ``participant``'s session of ``schedule`` into ``out_dir``/<ID>/ (see the
    module docstring); returns where it stands."""
    files = ParticipantFiles(out_dir, schedule, participant)
    check_versions(schedule)
    files.start()
    part, n_practice = files.part, schedule.config.practice_trials
    done = files.done()
    todo = [s for s in steps(part, schedule.config.sus_per_block) if s not in done]
    if not todo:
        show(f"{part.id}'s session is complete.")
        return progress(files)
    resumed_at = describe_step(part, todo[0]) if done else None
    files.begin_run(resumed_at)
    specs = {t.key: t for t in part.trials}
    status, current = "stopped", 0
    try:
        show(instructions(schedule, part, resumed_at))
        for name, number, trial in todo:
            block = part.blocks[number - 1] if number else None
            if name != "trial":
                if not _answer(files, name, block, ask):
                    break
                continue
            assert block is not None
            if number != current:
                show(block_text(schedule, block, trial))
                current = number
            if trial == n_practice + 1 and n_practice:
                show(f"The practice is over: the trials of block {block.label} that count begin.")
            spec = specs[(number, trial)]
            started = now()
            log = run_trial(spec)
            ended = now()
            if _quit(log):
                break
            files.append_row(trial_row(spec, _check_log(spec, log), started, ended))
        else:
            status = "completed"
            show(f"Thank you: {part.id}'s session is complete.")
    except Exception:
        status = "error"
        raise
    except BaseException:  # Ctrl-C: what is on disk stays, the run is marked
        status = "interrupted"
        raise
    finally:
        files.end_run(status)
    return progress(files)
