"""What the study, the evaluation and the sweep share on disk: the configuration record written
before any trial and checked on resume, fsynced rows, a partial last row cut back, and the
progress bar."""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import os
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mjassist.experiment.executors import Executor

from mjassist.errors import StudyFileError
from mjassist.provenance import RESULT_VERSIONS, differences, versions

log = logging.getLogger(__name__)


def config_record(kind: str, config: Mapping[str, object]) -> dict[str, object]:
    """The record written beside the rows: ``format`` ``kind``, the ``config`` and ``versions()``."""
    return {"format": kind, "config": dict(config), "versions": versions()}


def check_resume(path: Path, kind: str, config: Mapping[str, object], noun: str) -> None:
    """Refuse to continue the run whose record ``path`` (of format ``kind``) holds another
    configuration than ``config`` or other result-moving versions, naming every differing field;
    ``noun`` ("study", "evaluation") names the run in the messages."""
    rows = path.parent / "trials.csv"
    if not path.is_file():
        raise StudyFileError(
            f"{rows} has no {path.name} beside it, so it cannot be checked; "
            f"start the {noun} again in another --out"
        )
    try:
        record = json.loads(path.read_text())
        if record.get("format") != kind:
            raise ValueError(f"format {record.get('format')!r}")
        stored, stored_versions = dict(record["config"]), dict(record["versions"])
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        raise StudyFileError(f"{path} is not a {noun} configuration ({err}); restore it") from None
    changed = {
        k: (stored.get(k), config.get(k))
        for k in sorted(set(stored) | set(config))
        if stored.get(k) != config.get(k)
    }
    if changed:
        listed = "; ".join(f"{k}: {a!r} in the {noun}, {b!r} now" for k, (a, b) in changed.items())
        raise StudyFileError(
            f"--resume with a different configuration ({listed}); use the {noun}'s or another --out"
        )
    moved = {k: v for k, v in differences(stored_versions, versions()).items() if k in RESULT_VERSIONS}
    if moved:
        listed = "; ".join(f"{k} {a} in the {noun}, {b} now" for k, (a, b) in moved.items())
        raise StudyFileError(
            f"--resume with other versions ({listed}): rows would mix results; "
            "reinstall those or use another --out"
        )


def repair(path: Path) -> int:
    """Cut an unterminated last line (power loss, disk full) back to the last complete row;
    returns the bytes removed (0 if the file ended cleanly)."""
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return 0
    keep = data.rfind(b"\n") + 1
    if keep == 0:
        raise StudyFileError(f"{path} has no complete header line; it is not a trials.csv of a study")
    with path.open("r+b") as f:
        f.truncate(keep)
        f.flush()
        os.fsync(f.fileno())
    return len(data) - keep


def sync(f: IO[Any]) -> None:
    """Flush ``f`` and fsync it: an interrupted run keeps every row written."""
    f.flush()
    os.fsync(f.fileno())


def progress(done: int, total: int) -> None:
    """A progress bar of trials on stderr."""
    width = 30
    filled = int(width * done / max(1, total))
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} trials")
    sys.stderr.flush()


def start_or_resume(
    out: Path,
    config_file: str,
    kind: str,
    config: Mapping[str, object],
    noun: str,
    read_rows: Callable[[Path], object],
    resume: bool,
) -> Path:
    """The ``trials.csv`` of a run in ``out``: refused if it exists without ``resume``; on resume
    the record ``config_file`` is checked (``check_resume``), the rows parsed (``read_rows``
    raises on a corrupt file before anything is appended) and a partial last row cut; a new run
    gets the record first."""
    path = out / "trials.csv"
    if path.exists() and not resume:
        from mjassist.errors import InvalidArgumentError

        raise InvalidArgumentError(
            f"{path} exists: pass resume=True (--resume) to continue it, or another --out"
        )
    if path.exists():
        check_resume(out / config_file, kind, config, noun)
        read_rows(path)
        cut = repair(path)
        if cut:
            log.warning("%s: cut a partial last row (%d bytes) left by an interrupted run", path, cut)
    else:
        from mjassist.outputs import write_json

        out.mkdir(parents=True, exist_ok=True)
        write_json(out / config_file, config_record(kind, config))
    return path


def append_rows(
    path: Path,
    columns: Sequence[str],
    fn: Callable[[Any], list[dict[str, object]]],
    jobs: Iterable[Any],
    executor: Executor,
    *,
    finished: int,
    total: int,
    show_progress: bool,
) -> None:
    """Run ``fn`` over ``jobs`` on ``executor`` and append each job's rows to ``path`` (the header
    first if the file is new), flushed and fsynced per job: an interrupted run keeps every
    finished job, and the rows come in job order whatever ran them."""
    new_file = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns))
        if new_file:
            writer.writeheader()
            sync(f)
        for rows in executor.map(fn, jobs):
            writer.writerows(rows)
            sync(f)
            finished += len(rows)
            if show_progress:
                progress(finished, total)
    if show_progress:
        sys.stderr.write("\n")


def read_keyed_rows(
    path: Path,
    columns: Sequence[str],
    key_columns: Sequence[str],
    belongs: Callable[[Mapping[str, str]], bool],
    what: str,
) -> list[dict[str, str]]:
    """The rows of a trials.csv with header ``columns`` (none if the file does not exist). A file
    of another header, a row of another width, a key (``key_columns``) seen twice or a row that
    does not ``belong`` to the run raises StudyFileError naming the line; an unterminated last
    line is ignored (``repair`` cuts it). ``what`` ("an evaluation's") names the file's kind."""
    if not path.is_file():
        return []
    lines = path.read_text().splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]
    records = list(csv.reader(lines))
    if not records or records[0] != list(columns):
        raise StudyFileError(f"{path} is not {what} trials.csv (header differs); use another --out")
    rows, seen = [], set()
    for n, rec in enumerate(records[1:], start=2):
        if len(rec) != len(columns):
            raise StudyFileError(
                f"{path} line {n} has {len(rec)} fields, not {len(columns)}; the file is corrupt"
            )
        row = dict(zip(columns, rec, strict=True))
        key = tuple(row[k] for k in key_columns)
        if key in seen:
            raise StudyFileError(f"{path} line {n}: trial {key} appears twice")
        if not belongs(row):
            raise StudyFileError(f"{path} line {n}: {key} is not a trial of this run's config")
        seen.add(key)
        rows.append(row)
    return rows


@dataclass(frozen=True)
class RunFiles:
    """What one kind of run keeps in its ``--out``: the record ``config_file`` (of format
    ``kind``), the header ``columns`` of its trials.csv; ``noun`` ("study") names it in messages."""

    config_file: str
    kind: str
    noun: str
    columns: Sequence[str]


def run_jobs(
    out: Path,
    files: RunFiles,
    record: Mapping[str, object],
    read_rows: Callable[[Path], list[dict[str, str]]],
    plan: Callable[[list[dict[str, str]]], tuple[list[Any], int]],
    fn: Callable[[Any], list[dict[str, object]]],
    *,
    executor: Executor | None,
    workers: int,
    resume: bool,
    progress: bool,
    renders: bool = False,
) -> list[dict[str, str]]:
    """Start (or, with ``resume``, continue) a run in ``out`` and return all its rows: the record
    first (``start_or_resume``), then ``plan(rows done)`` gives (the jobs still to run, the total
    of rows), and each job's rows from ``fn`` on ``executor`` (or ``workers`` local processes)
    are appended in job order (``append_rows``). ``renders``: the jobs render with OpenGL, so a
    local pool spawns its workers instead of forking them (``executors.for_rendering``)."""
    from mjassist.experiment.executors import for_rendering, open_executor

    with open_executor(workers) if executor is None else contextlib.nullcontext(executor) as ex:
        ex = for_rendering(ex) if renders else ex
        path = start_or_resume(out, files.config_file, files.kind, record, files.noun, read_rows, resume)
        done = read_rows(path)
        jobs, total = plan(done)
        append_rows(
            path, files.columns, fn, jobs, ex, finished=len(done), total=total, show_progress=progress
        )
    return read_rows(path)
