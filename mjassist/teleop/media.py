"""Writing a teleop session's recordings once the viewer closed: the rerun recordings first
(fast), then the videos with a progress line (``ProgressLine``), each recording rewritten with
its video once that is whole; every file renamed into place when complete, and told to the
caller as it is (``Written``), so that an interrupt leaves what was written whole and known."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Protocol

from mjassist.experiment.trial_log import TrialLog

Progress = Callable[[int, int], None]  # (frames done, frames in all)


class MediaWriter(Protocol):
    """What ``write_media`` needs of a session: its world's writers and its ``echo``."""

    echo: Callable[[str], None]

    def record(self, trial_log: TrialLog, path: Path, *, video: Path | None = None) -> Path: ...

    def render(
        self, trial_log: TrialLog, path: Path, *, width: int, height: int, progress: Progress
    ) -> Path: ...


class Written(list[Path]):
    """The files written so far, each also told to ``on_written`` as it is complete (a caller
    interrupted later still knows what is whole)."""

    def __init__(self, on_written: Callable[[Path], object] | None) -> None:
        super().__init__()
        self.on_written = on_written

    def append(self, path: Path) -> None:
        super().append(path)
        if self.on_written is not None:
            self.on_written(path)


def write_media(
    session: MediaWriter,
    logs: Sequence[TrialLog],
    files: list[Path],
    *,
    rerun: str | Path | None,
    video: str | Path | None,
    width: int,
    height: int,
    recorded: bool = False,
) -> None:
    """Trial k's recording at ``<rerun stem>-<k>`` (k >= 2), then its video; ``files`` gets each
    path as it is complete (so a caller that catches an interrupt knows what is whole).
    ``recorded``: the recordings were written before; only rewrite them with their videos."""
    recordings = []
    for k, trial_log in enumerate(logs, 1):
        if rerun is not None:
            path = _numbered(Path(rerun), k)
            recordings.append(path if recorded else session.record(trial_log, path))
            if not recorded:
                files.append(path)
    if video is None:
        return
    for k, trial_log in enumerate(logs, 1):
        bar = ProgressLine(f"video {k} of {len(logs)}", session.echo)
        path = session.render(trial_log, _numbered(Path(video), k), width=width, height=height, progress=bar)
        files.append(path)
        if recordings:  # the recording again, now with its video on the timeline
            session.record(trial_log, recordings[k - 1], video=path)


class ProgressLine:
    """A progress callback (done, total) that shows ``label`` with a bar: redrawn in place on a
    terminal, in a few lines through ``echo`` otherwise."""

    WIDTH = 30

    def __init__(self, label: str, echo: Callable[[str], None], stream: IO[str] | None = None) -> None:
        self.label, self.echo, self.stream = label, echo, stream if stream is not None else sys.stderr
        self.tty, self._shown = self.stream.isatty(), -1

    def __call__(self, done: int, total: int) -> None:
        share = done / total if total else 1.0
        if self.tty:
            bar = "#" * round(self.WIDTH * share)
            self.stream.write(f"\r{self.label} [{bar:<{self.WIDTH}}] {done}/{total} frames")
            if done >= total:
                self.stream.write("\n")
            self.stream.flush()
        elif int(4 * share) > self._shown:  # 0 %, 25 %, 50 %, 75 %, 100 %
            self._shown = int(4 * share)
            self.echo(f"{self.label}: {done}/{total} frames")


def _numbered(path: Path, k: int) -> Path:
    return path if k == 1 else path.with_name(f"{path.stem}-{k}{path.suffix}")
