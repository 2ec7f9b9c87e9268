"""What the study and the evaluation share on disk and in their workers: the configuration record
written before any trial and checked on resume, fsynced rows, a partial last row cut back, the
worker pool and the progress bar."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from multiprocessing import get_context
from pathlib import Path
from typing import IO, Any, TypeVar

from mjassist.errors import StudyFileError
from mjassist.provenance import differences, versions

# Versions that move seeded rows; the platform string (kernel build) does not.
RESULT_VERSIONS = ("mjassist", "mujoco", "dm-control", "numpy", "scipy", "python")

Job = TypeVar("Job")


def max_workers() -> int:
    """The most worker processes a run takes: four per core."""
    return 4 * (os.cpu_count() or 1)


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


def pool_map(fn: Callable[[Job], Any], jobs: Iterable[Job], workers: int) -> Iterator[Any]:
    """``fn`` over ``jobs`` in order, in ``workers`` forked processes (serially for one worker or
    one job); fork: workers inherit the loaded libraries (no renderer is open in a run)."""
    jobs = list(jobs)
    if workers <= 1 or len(jobs) <= 1:
        yield from map(fn, jobs)
        return
    with get_context("fork").Pool(workers) as pool:
        yield from pool.imap(fn, jobs)


def progress(done: int, total: int) -> None:
    """A progress bar of trials on stderr."""
    width = 30
    filled = int(width * done / max(1, total))
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} trials")
    sys.stderr.flush()
