"""Small versioned ``.npz`` data files (demonstrations, contact models) with clear load errors.

Each file holds numeric arrays plus two tags, ``format`` (what it is) and ``version``; loading
checks both, every expected key, every array's kind (real numbers or text) and shape, and that
every number is finite, and never unpickles anything. Whatever is wrong with a file (missing, a
folder, empty, truncated, random bytes, a corrupt deflate stream, a zip that is not an ``.npz``,
pickled objects, strings or complex numbers where reals belong, a wrong shape, tag or version)
raises ``DataFileError`` naming the file and the problem.
"""

from __future__ import annotations

import contextlib
import os
import struct
import zipfile
import zlib
from collections.abc import Collection, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mjassist.errors import DataFileError, InvalidTypeError, OutputError

FORMAT_KEY = "format"
VERSION_KEY = "version"
# Uncompressed size a data file may claim in all: a contact model or demonstration is a few kB,
# so anything near this is not one (and a zip bomb is refused before it is inflated).
MAX_FILE_BYTES = 64 * 2**20
REAL_KINDS = "iuf"  # numpy dtype kinds read as real numbers (converted to float64)

# What a corrupt archive or .npy member can raise from zipfile, zlib and numpy's reader.
_READ_ERRORS = (
    OSError,
    EOFError,
    ValueError,  # includes UnicodeDecodeError
    TypeError,  # a .npy header naming a dtype numpy cannot build
    KeyError,
    IndexError,
    NotImplementedError,  # a zip compression method zipfile does not support
    RuntimeError,  # an encrypted zip member
    OverflowError,
    MemoryError,  # a .npy header claiming an enormous shape
    SyntaxError,
    struct.error,
    zlib.error,  # a corrupt deflate stream
    zipfile.BadZipFile,
)


def data_path(path: object) -> Path:
    """``path`` (str or os.PathLike) as a Path; InvalidTypeError for anything else."""
    if isinstance(path, bytes) or not isinstance(path, str | os.PathLike):
        raise InvalidTypeError(f"a data file path must be a str or os.PathLike; got {type(path).__name__}")
    return Path(path)


def save_npz(path: str | Path, kind: str, version: int, arrays: Mapping[str, NDArray | str | float]) -> Path:
    """Write ``arrays`` and the ``kind``/``version`` tags to ``path`` (folders created)."""
    path = data_path(path)
    if path.suffix != ".npz":
        raise DataFileError(f"{path}: data files are .npz; give a path ending in .npz")
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    payload[FORMAT_KEY] = np.asarray(kind)
    payload[VERSION_KEY] = np.asarray(version)
    # Write beside the target, then rename: an interrupted save never leaves a truncated file.
    tmp = path.with_name(path.name + ".part")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tmp.open("wb") as f:
            np.savez(f, **payload)  # type: ignore[arg-type]
        tmp.replace(path)
    except OSError as err:
        with contextlib.suppress(OSError):  # the folder itself may be what failed
            tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot be written: {err.strerror or err}") from err
    return path


def load_npz(
    path: str | Path,
    kind: str,
    version: int,
    shapes: Mapping[str, tuple[int | None, ...]],
    *,
    text: Collection[str] = (),
) -> dict[str, NDArray]:
    """Read a file written by ``save_npz``. ``shapes`` maps each required key to its shape,
    None for a free dimension; the keys in ``text`` hold a string (0-d unicode arrays), every
    other required key real numbers, returned as finite float64 arrays. Keys not required are
    returned as read. Raises DataFileError naming the file and the problem otherwise."""
    path = data_path(path)
    if path.is_dir():
        raise DataFileError(f"{path}: is a folder, not a .npz file")
    if not path.is_file():
        problem = "not a regular file" if path.exists() else "no such file"
        raise DataFileError(f"{path}: {problem}")
    arrays = _read_arrays(path)
    _check_tags(path, arrays, kind, version)
    out = dict(arrays)
    for key, shape in shapes.items():
        if key not in arrays:
            raise DataFileError(f"{path}: {kind} file lacks {key!r}; it has {sorted(arrays)}")
        arr = arrays[key]
        fits = arr.ndim == len(shape) and all(s in (None, a) for s, a in zip(shape, arr.shape, strict=True))
        if not fits:
            raise DataFileError(f"{path}: {key!r} has shape {arr.shape}, expected {shape}")
        if key in text:
            if arr.dtype.kind != "U":
                raise DataFileError(f"{path}: {key!r} holds {arr.dtype} values, expected a string")
            continue
        if arr.dtype.kind not in REAL_KINDS:
            raise DataFileError(f"{path}: {key!r} holds {arr.dtype} values, expected real numbers")
        with np.errstate(over="ignore"):  # a long double beyond float64 becomes inf: refused below
            real = arr.astype(np.float64)
        if not np.all(np.isfinite(real)):
            raise DataFileError(f"{path}: {key!r} holds non-finite values (NaN or inf)")
        out[key] = real
    return out


def _read_arrays(path: Path) -> dict[str, NDArray]:
    """Every member of the zip archive at ``path`` as an array (``name.npy`` -> ``name``)."""
    problem = f"{path}: not a readable .npz file (truncated or corrupt?)"
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            names = [info.filename for info in infos]
            if len(set(names)) != len(names):
                raise DataFileError(f"{problem}: it holds duplicate members")
            claimed = sum(info.file_size for info in infos)
            if claimed > MAX_FILE_BYTES:
                raise DataFileError(
                    f"{path}: claims {claimed} bytes uncompressed; data files are at most {MAX_FILE_BYTES}"
                )
            arrays: dict[str, NDArray] = {}
            for info in infos:
                if not info.filename.endswith(".npy"):
                    raise DataFileError(
                        f"{path}: a zip but not an .npz file: member {info.filename!r} is not a .npy array"
                    )
                with zf.open(info) as member:
                    arrays[info.filename[:-4]] = np.lib.format.read_array(member, allow_pickle=False)
    except DataFileError:
        raise
    except PermissionError as err:
        raise DataFileError(f"{path}: cannot be read: permission denied") from err
    except _READ_ERRORS as err:
        detail = " ".join(str(err).split())  # one line
        raise DataFileError(f"{problem}: {type(err).__name__}: {detail}") from err
    return arrays


def _check_tags(path: Path, arrays: Mapping[str, NDArray], kind: str, version: int) -> None:
    tag = arrays.get(FORMAT_KEY)
    if tag is None:
        raise DataFileError(f"{path}: holds 'none' data, not {kind!r} (it has no {FORMAT_KEY!r} tag)")
    if tag.shape != () or tag.dtype.kind != "U":
        raise DataFileError(
            f"{path}: its {FORMAT_KEY!r} tag is a {tag.dtype} array of shape {tag.shape}, "
            f"not the string {kind!r}"
        )
    if str(tag) != kind:
        raise DataFileError(f"{path}: holds {str(tag)!r} data, not {kind!r}")
    ver = arrays.get(VERSION_KEY)
    if ver is None:
        raise DataFileError(f"{path}: {kind} file has no format version; this mjassist reads {version}")
    if ver.shape != () or ver.dtype.kind not in "iu":
        raise DataFileError(
            f"{path}: {kind} format version must be one integer; got a {ver.dtype} array of shape {ver.shape}"
        )
    if int(ver) != version:
        raise DataFileError(f"{path}: {kind} format version {int(ver)}; this mjassist reads {version}")
