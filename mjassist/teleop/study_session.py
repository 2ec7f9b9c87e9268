"""A participant's study session in the MuJoCo viewer (``mjassist session run``).

``protocol.runner.run_participant`` walks the schedule; this module gives it the viewer:

- a trial (``ViewerTrials``): the scheduled scene and target in a viewer window, in the block's
  mode with no key to change it (the assistance, next-target and new-scene keys do nothing),
  ended by its verdict (after the hold is observed) or its time limit; F10 or closing the window
  gives it up (``abandoned``, reason ``quit``), which stops the session there: that trial runs
  again on resume. Each trial's state log (``<ID>/media/b<block>-t<trial>.jsonl``) is written as
  it runs and its rerun recording right after; the videos are rendered when the session stops
  (a progress line each; ``video=False`` skips them), every file renamed into place whole;
- a text to read and the questionnaires (``ViewerPrompt``), in a window of their own: the text in
  large type, Enter to go on; a questionnaire item by item, answered with the keypad's digits or
  the digit row, Backspace (or Delete) to erase, Enter to confirm; an answer out of range is
  refused with the item's valid range and asked again; a choice (the preferred block) by its
  number. ``answers="terminal"`` asks them on the terminal instead (``ask_in_terminal``).

Nothing here records a person beyond the participant ID the schedule gave.
"""

from __future__ import annotations

import queue
import textwrap
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import mujoco

from mjassist.errors import InvalidArgumentError
from mjassist.experiment.trial_log import TrialLog
from mjassist.names import Mode
from mjassist.protocol.questionnaires import Answer, Item, Questionnaire, ask_in_terminal, parse_answer
from mjassist.protocol.runner import SessionResult, run_participant
from mjassist.protocol.schedule import Schedule, TrialSpec
from mjassist.teleop.media import write_media
from mjassist.teleop.session import _check_options, _prepare, _Session

ENTER = (257, 335)  # Return, KP_Enter
ERASE = (259, 261, 330)  # Backspace, Delete, KP_Decimal
QUIT = 299  # F10
DIGITS = {48 + d: str(d) for d in range(10)} | {320 + d: str(d) for d in range(10)}  # digit row, keypad
PROMPT_XML = (
    '<mujoco model="mjassist-prompt"><visual><global offwidth="64" offheight="64"/></visual></mujoco>'
)
POLL_S = 0.05
SCREEN_COLUMNS = 52  # characters a line of large type fits in the viewer's default window


class ViewerPrompt:
    """Texts and questionnaires in a viewer window of their own (see the module docstring); each
    screen opens the window and closes it when answered. ``None`` from ``ask`` (and False from
    ``show``) when the person closed the window or pressed F10."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string(PROMPT_XML)

    def _open(self) -> tuple[Any, queue.SimpleQueue[int], set[threading.Thread]]:
        import mujoco.viewer

        keys: queue.SimpleQueue[int] = queue.SimpleQueue()
        before = set(threading.enumerate())
        viewer = mujoco.viewer.launch_passive(
            self.model,
            mujoco.MjData(self.model),
            key_callback=keys.put,
            show_left_ui=False,
            show_right_ui=False,
        )
        return viewer, keys, set(threading.enumerate()) - before

    @staticmethod
    def _close(viewer: Any, threads: set[threading.Thread]) -> None:
        viewer.close()
        for t in threads:
            t.join(timeout=10.0)

    @staticmethod
    def _key(viewer: Any, keys: queue.SimpleQueue[int]) -> int | None:
        """The next key pressed; None once the window closed."""
        while viewer.is_running():
            try:
                return keys.get(timeout=POLL_S)
            except queue.Empty:
                continue
        return None

    def show(self, text: str) -> bool:
        """``text`` until Enter (True); False if the window closed or F10."""
        viewer, keys, threads = self._open()
        try:
            viewer.set_texts([_screen(text, "Press Enter to go on.")])
            while (key := self._key(viewer, keys)) is not None:
                if key in ENTER:
                    return True
                if key == QUIT:
                    return False
            return False
        finally:
            self._close(viewer, threads)

    def ask(self, q: Questionnaire) -> dict[str, Answer] | None:
        """Every item of ``q`` typed and confirmed (see the module docstring); None if the window
        closed or F10 (nothing of ``q`` is kept then)."""
        viewer, keys, threads = self._open()
        answers: dict[str, Answer] = {}
        try:
            for n, item in enumerate(q.items, 1):
                answer = self._ask_item(viewer, keys, q, item, n)
                if answer is None:
                    return None
                answers[item.key] = answer
            return answers
        finally:
            self._close(viewer, threads)

    def _ask_item(
        self, viewer: Any, keys: queue.SimpleQueue[int], q: Questionnaire, item: Item, n: int
    ) -> Answer | None:
        typed, error = "", ""
        while True:
            viewer.set_texts([_screen(item_text(q, item, n), _typed_line(item, typed, error))])
            key = self._key(viewer, keys)
            if key is None or key == QUIT:
                return None
            if key in DIGITS and len(typed) < 3:
                typed, error = typed + DIGITS[key], ""
            elif key in ERASE:
                typed = typed[:-1]
            elif key in ENTER:
                try:
                    return parse_answer(item, _as_choice(item, typed))
                except InvalidArgumentError as err:
                    typed, error = "", str(err)


def item_text(q: Questionnaire, item: Item, n: int) -> str:
    """The screen of item ``n`` of ``q``: the questionnaire, its context, the question, the scale."""
    lines = [f"{q.title}   ({n} of {len(q.items)})"]
    lines += [line for line in (q.context, q.instructions) if line]
    lines += ["", f"{item.title}: {item.prompt}"]
    if item.choices:
        lines.append("   ".join(f"{k} = {c}" for k, c in enumerate(item.choices, 1)))
    else:
        lines.append(f"{item.lo} = {item.low}      {item.hi} = {item.high}")
    return "\n".join(lines)


def _typed_line(item: Item, typed: str, error: str) -> str:
    valid = f"a number 1 to {len(item.choices)}" if item.choices else f"{item.lo} to {item.hi}"
    line = f"Your answer ({valid}): {typed}_\n(type digits, Backspace erases, Enter confirms)"
    return f"{line}\n\n{error}" if error else line


def _as_choice(item: Item, typed: str) -> str:
    """A choice item's typed number as its choice (1 = the first); other items' text as typed."""
    if item.choices and typed.isdigit() and 1 <= int(typed) <= len(item.choices):
        return item.choices[int(typed) - 1]
    return typed


def _screen(text: str, footer: str) -> tuple[int, int, str, str]:
    """The screen's text in large type, wrapped to ``SCREEN_COLUMNS`` (the viewer does not wrap)."""
    lines = [wrapped for line in f"{text}\n\n{footer}".split("\n") for wrapped in _wrap(line)]
    return (int(mujoco.mjtFont.mjFONT_BIG), int(mujoco.mjtGridPos.mjGRID_TOPLEFT), "\n".join(lines), "")


def _wrap(line: str) -> list[str]:
    return textwrap.wrap(line, SCREEN_COLUMNS) or [""]


class ViewerTrials:
    """``run_trial`` for ``run_participant``: one viewer session per ``TrialSpec`` (see the module
    docstring); the trials' logs are kept for the videos rendered at the end (``write_videos``)."""

    def __init__(
        self, media_dir: Path, *, video: bool, width: int, height: int, echo: Callable[[str], None]
    ) -> None:
        self.media_dir, self.video, self.width, self.height, self.echo = media_dir, video, width, height, echo
        self.done: list[tuple[_Session, TrialLog, Path]] = []
        self.files: list[Path] = []

    def __call__(self, spec: TrialSpec) -> TrialLog | None:
        session = _trial_session(spec)
        stem = self.media_dir / f"b{spec.block}-t{spec.trial}"
        stem.parent.mkdir(parents=True, exist_ok=True)
        session.echo = self.echo
        session.single_trial, session.block_label = True, spec.label
        with (stem.with_suffix(".jsonl")).open("w") as state:
            session.state_log = state
            session.run()
        self.files.append(stem.with_suffix(".jsonl"))
        if not session.logs:
            return None
        trial_log = session.logs[0]
        if not trial_log.abandoned:  # an abandoned trial stops the session; it runs again on resume
            write_media(
                session,
                [trial_log],
                self.files,
                rerun=stem.with_suffix(".rrd"),
                video=None,
                width=0,
                height=0,
            )
            self.done.append((session, trial_log, stem))
        return trial_log

    def write_videos(self) -> None:
        """Every finished trial's video, with a progress line each (and its recording rewritten
        with the video on its timeline)."""
        if not self.video:
            return
        for k, (session, trial_log, stem) in enumerate(self.done, 1):
            session.echo(f"video {k} of {len(self.done)}: {stem.name}")
            write_media(
                session,
                [trial_log],
                self.files,
                rerun=stem.with_suffix(".rrd"),
                video=stem.with_suffix(".mp4"),
                width=self.width,
                height=self.height,
                recorded=True,
            )


def _trial_session(spec: TrialSpec) -> _Session:
    mode = Mode.parse(spec.mode)
    if spec.world == "spatial":
        from mjassist.teleop.spatial_session import _prepare_spatial, _SpatialSession

        setup = _prepare_spatial(spec.seed, spec.n_objects, None, spec.target_object)
        return _SpatialSession(setup, mode, spec.seed, spec.n_objects, timeout_s=spec.timeout_s)
    return _Session(
        _prepare(spec.seed, spec.n_objects, None, spec.target_object),
        mode,
        spec.seed,
        spec.n_objects,
        timeout_s=spec.timeout_s,
    )


def run_participant_in_viewer(
    schedule: Schedule,
    participant: str,
    study_dir: str | Path,
    *,
    answers: str = "viewer",
    video: bool = True,
    width: int = 640,
    height: int = 480,
    echo: Callable[[str], None] = print,
) -> SessionResult:
    """Run (or resume) ``participant``'s session of ``schedule`` in the viewer, into
    ``study_dir``/<ID>/ (see the module docstring); the questionnaires ``answers`` in the
    ``viewer`` or the ``terminal``."""
    if answers not in ("viewer", "terminal"):
        raise InvalidArgumentError(f"answers must be 'viewer' or 'terminal'; got {answers!r}")
    _check_options(rerun=None, video=None, width=width, height=height, max_seconds=None)
    study = Path(study_dir)
    trials = ViewerTrials(study / participant / "media", video=video, width=width, height=height, echo=echo)
    if answers == "viewer":
        prompt = ViewerPrompt()
        ask: Callable[[Questionnaire], Mapping[str, object] | None] = prompt.ask

        def show(text: str) -> None:
            prompt.show(text)
    else:
        ask = ask_in_terminal

        def show(text: str) -> None:
            echo(text)
            input("Press Enter to go on. ")

    try:
        return run_participant(schedule, participant, study, trials, ask, show)
    finally:
        trials.write_videos()
