"""``mjassist session``: plan a human study, run a participant in the viewer, report.

``add_session_parser(subparsers)`` adds ``session plan|run|report`` to the command line's parser
(each sets ``func(args, outputs) -> exit code``, as cli's commands do); ``main(argv)`` runs them
on their own with cli's error handling (one line and exit 2 for bad input, 130 for Ctrl-C).
``session run`` calls ``run_in_viewer(schedule, participant, study_dir, answers=...) ->
SessionResult``, by default ``mjassist.teleop.study_session.run_participant_in_viewer``
(imported when it runs). This module imports nothing heavy: ``--help`` answers at once.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol

from mjassist.argtypes import float_in, int_in
from mjassist.errors import MjassistError
from mjassist.names import MAX_OBJECTS, MODES, WORLDS

DEFAULT_OUT = "out/session"
ANSWER_FRONT_ENDS = ("viewer", "terminal")
_ID = re.compile(r"P\d{2,3}")


class Outputs(Protocol):
    def add(self, path: Path) -> Path: ...


class _Written:
    """The files written, for the line printed when a run is interrupted (cli's ``Outputs``)."""

    def __init__(self) -> None:
        self.files: list[Path] = []

    def add(self, path: Path) -> Path:
        self.files.append(path)
        return path

    def describe(self) -> str:
        return "wrote " + ", ".join(map(str, self.files)) if self.files else "nothing was written"


_seconds = float_in(0.0, 600.0, unit=" s")  # a trial's time limit


def _participant_id(text: str) -> str:
    if not _ID.fullmatch(text):
        raise argparse.ArgumentTypeError(f"{text!r:.40} is not a participant ID; give one like P01")
    return text


def _progress(done: int, total: int) -> None:
    filled = int(30 * done / max(1, total))
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {done}/{total} scenes")
    sys.stderr.write("\n" if done == total else "")
    sys.stderr.flush()


def cmd_plan(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.errors import InvalidArgumentError
    from mjassist.outputs import check_out_dir
    from mjassist.protocol.schedule import plan_schedule

    out = Path(args.out)
    path = out / "schedule.json"
    if path.exists():  # a study under way keeps its plan
        raise InvalidArgumentError(
            f"{path} exists: a study's plan is never replaced; plan into another --out"
        )
    check_out_dir(out)
    schedule = plan_schedule(
        args.participants,
        args.modes,
        args.trials_per_block,
        args.seed,
        world=args.world,
        practice_trials=args.practice_trials,
        n_objects=args.objects,
        timeout_s=args.timeout,
        sus_per_block=args.sus_per_block,
        progress=None if args.quiet else _progress,
    )
    outputs.add(schedule.save(path))
    c = schedule.config
    for p in schedule.participants[: c.latin_rows]:
        print(f"{p.id}: {', '.join(p.order)}")
    if not c.balanced:
        print(f"note: {c.participants} participants is not a multiple of the {c.latin_rows} orders")
    print(f"wrote {path}: {c.participants} participants, {len(schedule.participants[0].trials)} trials each")
    return 0


def _default_run_in_viewer(*args: Any, **kwargs: Any) -> Any:
    from mjassist.teleop.study_session import run_participant_in_viewer

    return run_participant_in_viewer(*args, **kwargs)


def cmd_run(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.protocol.schedule import Schedule

    study = Path(args.out)
    schedule = Schedule.load(study / "schedule.json")
    schedule.participant(args.participant)  # an unknown ID fails before any window opens
    run = args.run_in_viewer or _default_run_in_viewer
    result = run(schedule, args.participant, study, answers=args.answers, video=not args.no_video)
    outputs.add(study / args.participant)
    counts = (
        f"{result.trials_done}/{result.trials_total} trials, "
        f"{result.questionnaires_done}/{result.questionnaires_total} questionnaires"
    )
    if result.completed:
        print(f"{result.participant}: complete ({counts}) in {study / result.participant}")
    else:
        print(f"{result.participant}: stopped before {result.next_step} ({counts}); run it again to resume")
    return 0


def cmd_report(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.protocol.report import report

    out = Path(args.out) if args.out is not None else Path(args.study) / "report"
    done = report(args.study, out, seed=args.seed)
    for name in ("trials.csv", "summary.json", "report.md", "questionnaires.csv", "questionnaires.json"):
        outputs.add(out / name)
    s = done["summary"]
    print(f"{s['n_trials']} measured trials of {len(s['operators'])} participants on {s['n_scenes']} scenes")
    print(f"wrote trials.csv, summary.json, report.md, questionnaires.csv and .json, and plots in {out}")
    return 0


def add_session_parser(
    subparsers: Any, *, run_in_viewer: Callable[..., Any] | None = None
) -> argparse.ArgumentParser:
    """Add ``session`` (``plan``, ``run``, ``report``) to ``subparsers`` (an
    ``add_subparsers()`` result); ``run_in_viewer`` replaces the viewer's session runner."""
    session = subparsers.add_parser(
        "session", help="the human-study protocol: plan a study, run a participant, report"
    )
    sub = session.add_subparsers(dest="session_command", required=True, metavar="STEP")

    p = sub.add_parser("plan", help="write a study's schedule: Latin-square mode orders, held-out scenes")
    p.add_argument("--participants", type=int_in(1, 999), required=True, help="number of participants")
    p.add_argument("--modes", nargs="+", choices=MODES, required=True, help="the modes, one block each")
    p.add_argument("--trials-per-block", type=int_in(1, 200), required=True, help="measured trials a block")
    p.add_argument("--seed", type=int_in(0, 2**31 - 1), required=True, help="seeds the scene orders")
    p.add_argument("--practice-trials", type=int_in(0, 20), default=2, help="before each block (default 2)")
    p.add_argument("--objects", type=int_in(1, MAX_OBJECTS), default=8, help="objects a scene (default 8)")
    p.add_argument(
        "--timeout", type=_seconds, default=20.0, metavar="S", help="a trial's limit (default 20 s)"
    )
    p.add_argument("--world", choices=WORLDS, default="planar", help="default planar")
    p.add_argument(
        "--sus-per-block", action="store_true", help="the SUS after every block, not once at the end"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--out", default=DEFAULT_OUT, metavar="DIR", help=f"the study's folder (default {DEFAULT_OUT})"
    )
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("run", help="run (or resume) one participant's session in the viewer")
    p.add_argument("--participant", type=_participant_id, required=True, metavar="ID", help="P01, P02, ...")
    p.add_argument(
        "--out", default=DEFAULT_OUT, metavar="DIR", help=f"the study's folder (default {DEFAULT_OUT})"
    )
    p.add_argument(
        "--answers",
        choices=ANSWER_FRONT_ENDS,
        default="viewer",
        help="questionnaires in the viewer (default)",
    )
    p.add_argument(
        "--no-video",
        action="store_true",
        help="skip the trials' videos (the state logs and rerun recordings are written regardless)",
    )
    p.set_defaults(func=cmd_run, run_in_viewer=run_in_viewer)

    p = sub.add_parser(
        "report", help="evaluate's tables and plots of every participant, and the questionnaires"
    )
    p.add_argument("study", metavar="DIR", help="the study's folder")
    p.add_argument("--out", default=None, metavar="DIR", help="default DIR/report")
    p.add_argument("--seed", type=int_in(0, 2**31 - 1), default=0, help="seeds the bootstrap (default 0)")
    p.set_defaults(func=cmd_report)
    return session  # type: ignore[no-any-return]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> Any:  # argparse's signature is NoReturn
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def main(argv: Sequence[str] | None = None, *, run_in_viewer: Callable[..., Any] | None = None) -> int:
    """``mjassist session ...`` on its own (cli's ``main`` runs it as one of its commands)."""
    parser = _Parser(prog="mjassist")
    add_session_parser(parser.add_subparsers(dest="command", required=True), run_in_viewer=run_in_viewer)
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:
        return done.code if isinstance(done.code, int) else 2
    written = _Written()
    prefix = f"mjassist session {args.session_command}"
    try:
        return int(args.func(args, written))
    except MjassistError as err:
        print(f"{prefix}: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    except OSError as err:
        where = f" ({err.filename})" if err.filename else ""
        print(
            f"{prefix}: error: cannot write{where}: {err.strerror or err}; {written.describe()}",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted; {written.describe()}", file=sys.stderr)
        return 130
