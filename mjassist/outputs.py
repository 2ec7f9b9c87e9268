"""Writing results safely: output folders checked before work starts, strict JSON, atomic files.

A result file is written beside its target and renamed over it, so an interrupted run never
leaves half a file; JSON is strict (``null`` for NaN and infinities) so any tool can read it.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mjassist.errors import OutputError


def check_out_dir(path: str | Path) -> Path:
    """Create folder ``path`` (and parents) if needed and check it can be written; raises
    OutputError naming the problem otherwise. Nothing is left behind if it fails."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"--out {path} is an existing file, not a folder; give a folder")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"--out {path}: {existing} is a file, so no folder can be made under it")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"--out {path}: {existing} is not writable; give a folder you can write to")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".mjassist-probe-"):
            pass
    except OSError as err:
        raise OutputError(f"--out {path} cannot be written: {err.strerror or err}") from err
    return path


def check_out_file(path: str | Path, suffixes: tuple[str, ...]) -> Path:
    """Check that a single output file ``path`` has one of ``suffixes`` and that its folder can
    be written (the folder is created)."""
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        shown = path.suffix or "no extension"
        raise OutputError(f"{path} has {shown}; give a file name ending in one of {list(suffixes)}")
    if path.is_dir():
        raise OutputError(f"{path} is a folder; give a file name ending in one of {list(suffixes)}")
    check_out_dir(path.parent)
    return path


def strict(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (JSON ``null``), recursively."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict(v) for v in obj]
    return obj


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is fsynced and renamed to ``path``,
    on failure removed. Writers that take a file name (matplotlib, ffmpeg) write to it."""
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with tmp.open("rb") as f:
            os.fsync(f.fileno())
        # mkstemp creates the file 0600; give it the mode any new file gets (0666 less the umask).
        umask = os.umask(0)
        os.umask(umask)
        tmp.chmod(0o666 & ~umask)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as strict, indented JSON to ``path``, atomically."""
    path = Path(path)
    text = json.dumps(strict(obj), indent=2, allow_nan=False)
    with atomic_path(path) as tmp:
        tmp.write_text(text + "\n")
    return path
