"""Small versioned ``.npz`` data files (demonstrations, contact models) with clear load errors.

Each file holds numeric arrays plus two tags, ``format`` (what it is) and ``version``; loading
checks both, every expected key and every array's shape, and never unpickles anything.
"""

from __future__ import annotations

import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mjassist.errors import DataFileError

FORMAT_KEY = "format"
VERSION_KEY = "version"


def save_npz(path: str | Path, kind: str, version: int, arrays: Mapping[str, NDArray | str | float]) -> Path:
    """Write ``arrays`` and the ``kind``/``version`` tags to ``path`` (folders created)."""
    path = Path(path)
    if path.suffix != ".npz":
        raise DataFileError(f"{path}: data files are .npz; give a path ending in .npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    payload[FORMAT_KEY] = np.asarray(kind)
    payload[VERSION_KEY] = np.asarray(version)
    # Write beside the target, then rename: an interrupted save never leaves a truncated file.
    tmp = path.with_name(path.name + ".part")
    with tmp.open("wb") as f:
        np.savez(f, **payload)  # type: ignore[arg-type]
    tmp.replace(path)
    return path


def load_npz(
    path: str | Path, kind: str, version: int, shapes: Mapping[str, tuple[int | None, ...]]
) -> dict[str, NDArray]:
    """Read a file written by ``save_npz``. ``shapes`` maps each required key to its shape,
    None for a free dimension. Raises DataFileError naming the problem otherwise."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
        raise DataFileError(f"{path}: not a readable .npz file (truncated or corrupt?): {err}") from err
    found = str(arrays.get(FORMAT_KEY, "none"))
    if found != kind:
        raise DataFileError(f"{path}: holds {found!r} data, not {kind!r}")
    if int(arrays.get(VERSION_KEY, -1)) != version:
        raise DataFileError(
            f"{path}: {kind} format version {int(arrays.get(VERSION_KEY, -1))}; this mjassist reads {version}"
        )
    for key, shape in shapes.items():
        if key not in arrays:
            raise DataFileError(f"{path}: {kind} file lacks {key!r}; it has {sorted(arrays)}")
        arr = arrays[key]
        fits = arr.ndim == len(shape) and all(s in (None, a) for s, a in zip(shape, arr.shape, strict=True))
        if not fits:
            raise DataFileError(f"{path}: {key!r} has shape {arr.shape}, expected {shape}")
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise DataFileError(f"{path}: {key!r} holds non-finite values")
    return arrays
