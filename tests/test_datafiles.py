"""Broken data files: every way a demonstration or contact-model ``.npz`` can be broken raises
DataFileError naming the file and the problem, and the values of a readable file go through the
same checks as the constructors (a negative cut-off, an absurd aperture, weights that do not sum
to one). Nothing else escapes: not zlib.error, NotImplementedError, RuntimeError, ValueError,
TypeError, AttributeError or MemoryError."""

from __future__ import annotations

import io
import pickle
import struct
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from test_api_validation import synthetic_link

from mjassist.datafile import MAX_FILE_BYTES
from mjassist.errors import DataFileError, InvalidTypeError
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.demo import Demonstration, load_demo

Loader = Callable[[Path], object]
LOADERS = {"demo": Demonstration.load, "model": ContactModel.load}


def synthetic_model() -> ContactModel:
    return ContactModel((synthetic_link(12, 0), synthetic_link(12, 1)), 0.01, 1e4, "synthetic")


@pytest.fixture(params=["demo", "model"])
def kind(request: pytest.FixtureRequest) -> str:
    return request.param


@pytest.fixture
def good(kind: str, tmp_path: Path) -> Path:
    """A valid file of ``kind`` (uncompressed, as ``save`` writes it)."""
    obj = load_demo("pinch") if kind == "demo" else synthetic_model()
    return obj.save(tmp_path / f"good-{kind}.npz")


def arrays_of(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def rewrite(src: Path, dst: Path, *, compressed: bool = False, **changes: object) -> Path:
    """``src``'s arrays with ``changes`` (None deletes a key), saved to ``dst``."""
    arrays: dict[str, object] = dict(arrays_of(src))
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    with dst.open("wb") as f:
        (np.savez_compressed if compressed else np.savez)(f, **arrays)  # type: ignore[arg-type]
    return dst


def refused(kind: str, path: Path, match: str) -> str:
    """Loading ``path`` raises DataFileError naming the file, one line, matching ``match``."""
    with pytest.raises(DataFileError, match=match) as info:
        LOADERS[kind](path)
    message = str(info.value)
    assert message.startswith(f"{path}:"), message
    assert "\n" not in message, message
    return message


def loads_or_refuses(kind: str, path: Path) -> None:
    """Either a valid object (built through its checked constructor) or DataFileError."""
    try:
        obj = LOADERS[kind](path)
    except DataFileError as err:
        assert str(err).startswith(f"{path}:") and "\n" not in str(err), str(err)
    else:
        assert isinstance(obj, Demonstration | ContactModel)


def central_headers(data: bytes) -> list[int]:
    """Offsets of the zip's central-directory file headers."""
    out, i = [], data.find(b"PK\x01\x02")
    while i >= 0:
        out.append(i)
        i = data.find(b"PK\x01\x02", i + 4)
    return out


def patch(path: Path, offset: int, fmt: str, value: int) -> Path:
    data = bytearray(path.read_bytes())
    struct.pack_into(fmt, data, offset, value)
    path.write_bytes(bytes(data))
    return path


# ---------------------------------------------------------------------------------- the file


def test_valid_files_load_and_round_trip(kind: str, good: Path, tmp_path: Path) -> None:
    obj = LOADERS[kind](good)
    again = LOADERS[kind](obj.save(tmp_path / "again.npz"))  # type: ignore[attr-defined]
    assert type(again) is type(obj)
    # A compressed file of the same arrays is as good.
    assert isinstance(LOADERS[kind](rewrite(good, tmp_path / "z.npz", compressed=True)), type(obj))


def test_a_missing_file_a_folder_and_a_device_are_refused(kind: str, tmp_path: Path) -> None:
    refused(kind, tmp_path / "missing.npz", "no such file")
    refused(kind, tmp_path, "is a folder, not a .npz file")
    if Path("/dev/null").exists():
        with pytest.raises(DataFileError, match=r"^/dev/null: not a regular file"):
            LOADERS[kind](Path("/dev/null"))


def test_an_unreadable_file_is_refused(kind: str, good: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def denied(*args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied", str(good))

    monkeypatch.setattr("mjassist.datafile.zipfile.ZipFile", denied)  # as a mode-000 file (root reads those)
    refused(kind, good, "cannot be read: permission denied")


def test_a_path_that_is_not_a_path_is_a_type_error(kind: str) -> None:
    for bad in (None, 3, b"demo.npz", ["demo.npz"]):
        with pytest.raises(InvalidTypeError, match=r"a data file path must be a str or os\.PathLike"):
            LOADERS[kind](bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("empty", b""),
        ("text", b"not a zip file at all\n"),
        ("random", np.random.default_rng(0).bytes(4096)),
        ("zip-magic-only", b"PK\x03\x04"),
        (
            "npy",
            b"\x93NUMPY\x01\x00v\x00{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }" + bytes(24),
        ),
        ("pickle", pickle.dumps({"format": "mjassist-demonstration", "version": 1})),
    ],
)
def test_files_that_are_not_zip_archives(kind: str, tmp_path: Path, name: str, content: bytes) -> None:
    path = tmp_path / f"{name}.npz"
    path.write_bytes(content)
    refused(kind, path, r"not a readable \.npz file \(truncated or corrupt\?\): BadZipFile")


def test_truncated_files_at_many_offsets(kind: str, good: Path, tmp_path: Path) -> None:
    data = good.read_bytes()
    n = len(data)
    path = tmp_path / "truncated.npz"
    for end in sorted({1, 2, 3, 4, 10, 29, 30, 64, n // 3, n // 2, n - 23, n - 22, n - 1, *range(0, n, 97)}):
        path.write_bytes(data[:end])
        refused(kind, path, "truncated or corrupt")


def test_a_corrupt_deflate_stream_is_refused_not_a_zlib_error(kind: str, good: Path, tmp_path: Path) -> None:
    path = rewrite(good, tmp_path / "deflate.npz", compressed=True)
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("box_pose.npy" if kind == "demo" else "left_weights.npy")
    data = bytearray(path.read_bytes())
    name_len, extra_len = struct.unpack_from("<HH", data, info.header_offset + 26)
    start = info.header_offset + 30 + name_len + extra_len
    data[start : start + 8] = b"\xff" * 8  # a reserved deflate block type
    path.write_bytes(bytes(data))
    refused(kind, path, "truncated or corrupt.*error: Error -3 while decompressing")


def test_zip_features_the_reader_does_not_support(kind: str, good: Path, tmp_path: Path) -> None:
    data = good.read_bytes()
    first = central_headers(data)[0]
    method = tmp_path / "method.npz"
    method.write_bytes(data)
    patch(method, first + 10, "<H", 99)  # AES: zipfile raises NotImplementedError
    refused(kind, method, "NotImplementedError: .*compression")
    encrypted = tmp_path / "encrypted.npz"
    encrypted.write_bytes(data)
    patch(encrypted, first + 8, "<H", 1)  # the encrypted flag: zipfile raises RuntimeError
    refused(kind, encrypted, "RuntimeError: .*encrypted")
    bomb = tmp_path / "bomb.npz"
    bomb.write_bytes(data)
    patch(bomb, first + 24, "<I", 0xFFFFFFF0)  # a member claiming 4 GB uncompressed
    refused(kind, bomb, f"claims .* bytes uncompressed; data files are at most {MAX_FILE_BYTES}")


def test_zip_archives_that_are_not_npz_files(kind: str, good: Path, tmp_path: Path) -> None:
    text = tmp_path / "text.npz"
    with zipfile.ZipFile(text, "w") as zf:
        zf.writestr("readme.txt", "hello")
    refused(kind, text, "a zip but not an .npz file: member 'readme.txt' is not a .npy array")
    folder = tmp_path / "folder.npz"
    with zipfile.ZipFile(folder, "w") as zf:
        zf.writestr("arrays/", "")
    refused(kind, folder, "member 'arrays/' is not a .npy array")
    garbage = tmp_path / "garbage-member.npz"
    with zipfile.ZipFile(garbage, "w") as zf:
        for name in arrays_of(good):
            zf.writestr(f"{name}.npy", b"\x93NUMPY garbage")
    refused(kind, garbage, "truncated or corrupt.*ValueError")
    header = tmp_path / "bad-header.npz"
    with zipfile.ZipFile(header, "w") as zf:
        zf.writestr("format.npy", b"\x93NUMPY\x01\x00\x10\x00{'descr': 'x9'}   \n")
    refused(kind, header, "truncated or corrupt")
    empty = tmp_path / "empty-zip.npz"
    with zipfile.ZipFile(empty, "w"):
        pass
    refused(kind, empty, "holds 'none' data")
    duplicate = tmp_path / "duplicate.npz"
    with zipfile.ZipFile(duplicate, "w") as zf, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns about the duplicate name
        for name, array in arrays_of(good).items():
            buf = io.BytesIO()
            np.save(buf, array)
            zf.writestr(f"{name}.npy", buf.getvalue())
        zf.writestr("format.npy", buf.getvalue())
    refused(kind, duplicate, "duplicate members")


def test_a_huge_shape_in_a_npy_header_is_refused(kind: str, good: Path, tmp_path: Path) -> None:
    path = tmp_path / "huge.npz"
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000000,), }"
    npy = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header) + 1) + header.encode() + b"\n" + bytes(8)
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("box_pose.npy" if kind == "demo" else "left_weights.npy", npy)
    refused(kind, path, "truncated or corrupt")


def test_every_flipped_byte_loads_or_raises_a_data_file_error(kind: str, good: Path, tmp_path: Path) -> None:
    """A sweep over the stored and the compressed file: flip one byte at a time."""
    for compressed in (False, True):
        src = rewrite(good, tmp_path / f"src-{compressed}.npz", compressed=compressed)
        data = src.read_bytes()
        path = tmp_path / "flipped.npz"
        for i in range(0, len(data), 11):
            flipped = bytearray(data)
            flipped[i] ^= 0xFF
            path.write_bytes(bytes(flipped))
            loads_or_refuses(kind, path)


# -------------------------------------------------------------------------- tags and arrays

TAG_CASES = [
    ("format-missing", {"format": None}, "holds 'none' data"),
    ("format-other", {"format": np.asarray("mjassist-trial-log")}, "holds 'mjassist-trial-log' data, not"),
    ("format-number", {"format": np.asarray(5)}, "'format' tag is a int64 array of shape"),
    ("format-list", {"format": np.asarray(["mjassist-demonstration"])}, "'format' tag is a <U22 array"),
    ("version-missing", {"version": None}, "has no format version; this mjassist reads 1"),
    ("version-2", {"version": np.asarray(2)}, "format version 2; this mjassist reads 1"),
    ("version-float", {"version": np.asarray(1.0)}, "format version must be one integer; got a float64"),
    ("version-nan", {"version": np.asarray(np.nan)}, "format version must be one integer"),
    ("version-str", {"version": np.asarray("1")}, "format version must be one integer; got a <U1"),
    ("version-pair", {"version": np.asarray([1, 1])}, r"format version must be one integer; .*shape \(2,\)"),
]


@pytest.mark.parametrize(("changes", "match"), [c[1:] for c in TAG_CASES], ids=[c[0] for c in TAG_CASES])
def test_wrong_format_tags_and_versions(
    kind: str, good: Path, tmp_path: Path, changes: dict, match: str
) -> None:
    refused(kind, rewrite(good, tmp_path / "tag.npz", **changes), match)


def test_another_kind_of_data_file_is_refused(tmp_path: Path) -> None:
    demo = load_demo("pinch").save(tmp_path / "demo.npz")
    model = synthetic_model().save(tmp_path / "model.npz")
    refused("model", demo, "holds 'mjassist-demonstration' data, not 'mjassist-contact-model'")
    refused("demo", model, "holds 'mjassist-contact-model' data, not 'mjassist-demonstration'")


# (kind, key, value, match): arrays of the wrong kind, shape or value, each one key at a time.
ARRAY_CASES = [
    ("demo", "box_pose", None, "file lacks 'box_pose'; it has"),
    ("demo", "name", None, "file lacks 'name'"),
    ("demo", "box_pose", np.array([1, "x", None], dtype=object), "Object arrays cannot be loaded"),
    ("demo", "box_pose", np.array(["a", "b", "c"]), "'box_pose' holds <U1 values, expected real numbers"),
    ("demo", "aperture_m", np.asarray("wide"), "'aperture_m' holds <U4 values, expected real numbers"),
    ("demo", "box_half_size_m", np.array([1 + 1j, 2j]), "'box_half_size_m' holds complex128 values"),
    ("demo", "aperture_m", np.asarray(np.nan + 1j), "holds complex128 values"),
    ("demo", "aperture_m", np.asarray(True), "'aperture_m' holds bool values"),
    ("demo", "box_pose", np.zeros(3, "datetime64[s]"), "holds datetime64"),
    ("demo", "box_pose", np.zeros(3, "V8"), "'box_pose' holds |V8 values"),
    ("demo", "box_pose", np.zeros(3, [("a", "<f8")]), "'box_pose' holds .* values, expected real numbers"),
    ("demo", "name", np.asarray(3.0), "'name' holds float64 values, expected a string"),
    ("demo", "name", np.asarray(b"pinch"), "'name' holds |S5 values, expected a string"),
    ("demo", "name", np.array(["a", "b"]), r"'name' has shape \(2,\), expected \(\)"),
    ("demo", "link_poses", np.zeros((3, 3)), r"'link_poses' has shape \(3, 3\), expected \(2, 3\)"),
    ("demo", "box_pose", np.zeros((1, 3)), r"'box_pose' has shape \(1, 3\), expected \(3,\)"),
    ("demo", "aperture_m", np.zeros(1), r"'aperture_m' has shape \(1,\), expected \(\)"),
    ("demo", "box_pose", np.array([np.inf, 0.0, 0.0]), r"'box_pose' holds non-finite values \(NaN or inf\)"),
    ("demo", "lift_m", np.asarray(np.nan), "'lift_m' holds non-finite values"),
    ("demo", "lift_m", np.asarray(np.longdouble("1e400")), "'lift_m' holds non-finite values"),
    ("model", "cutoff_m", None, "file lacks 'cutoff_m'"),
    ("model", "left_weights", None, "file lacks 'left_weights'"),
    ("model", "cutoff_m", np.asarray("1cm"), "'cutoff_m' holds <U3 values, expected real numbers"),
    ("model", "left_curvature", np.full(12, 1j), "'left_curvature' holds complex128 values"),
    ("model", "right_weights", np.array(["a"] * 12), "'right_weights' holds <U1 values"),
    ("model", "demo_name", np.asarray(5), "'demo_name' holds int64 values, expected a string"),
    ("model", "left_link_in_feature", np.zeros((12, 2)), r"has shape \(12, 2\), expected \(None, 3\)"),
    ("model", "left_weights", np.full(12, np.nan), "'left_weights' holds non-finite values"),
    ("model", "lambda_per_m2", np.asarray(np.inf), "'lambda_per_m2' holds non-finite values"),
]


@pytest.mark.parametrize(
    ("file_kind", "key", "value", "match"),
    ARRAY_CASES,
    ids=[f"{c[0]}-{c[1]}-{i}" for i, c in enumerate(ARRAY_CASES)],
)
def test_arrays_of_the_wrong_kind_shape_or_number(
    file_kind: str, key: str, value: object, match: str, tmp_path: Path
) -> None:
    obj = load_demo("pinch") if file_kind == "demo" else synthetic_model()
    good = obj.save(tmp_path / "good.npz")
    refused(file_kind, rewrite(good, tmp_path / "bad.npz", **{key: value}), match)


def test_integer_arrays_are_read_as_reals(tmp_path: Path) -> None:
    """Integers where reals belong are numbers all the same (then checked as values)."""
    good = load_demo("pinch").save(tmp_path / "good.npz")
    msg = refused("demo", rewrite(good, tmp_path / "ints.npz", box_pose=np.array([1, 0, 0])), "box_pose x")
    assert "must be within +-" in msg


# ------------------------------------------------------------------------ values in a file


def _shifted_link_poses(demo: Demonstration) -> np.ndarray:
    out = demo.link_poses.copy()
    out[:, 0] += 0.01
    return out


DEMO_VALUES: list[tuple[str, Callable[[Demonstration], object], str]] = [
    (
        "aperture_m",
        lambda d: np.asarray(-0.05),
        r"invalid demonstration: aperture_m must be in \[0.018, 0.12\] m",
    ),
    ("aperture_m", lambda d: np.asarray(5.0), r"aperture_m must be in \[0.018, 0.12\] m; got 5.0"),
    ("aperture_m", lambda d: np.asarray(0.05), "the links are .* m apart but aperture_m is 0.05"),
    ("box_half_size_m", lambda d: np.array([-0.025, 0.035]), "box_half_size_m must be in"),
    ("box_half_size_m", lambda d: np.array([1e6, 1.0]), r"box_half_size_m must be in \[0.008, 0.045\]"),
    ("box_pose", lambda d: d.box_pose + np.array([3.0, 0.0, 0.0]), "box_pose x must be within"),
    (
        "box_pose",
        lambda d: d.box_pose + np.array([0.0, 0.0, 0.5]),
        "link_poses must be box_pose o link_poses_in_box",
    ),
    ("link_poses", _shifted_link_poses, "link_poses must be box_pose o link_poses_in_box"),
    ("tcp_pose", lambda d: d.tcp_pose + np.array([0.0, 0.02, 0.0]), "must lie midway between the links"),
    ("lift_m", lambda d: np.asarray(-1.0), r"lift_m must be in \[0.0, 1.0\] m"),
    ("lift_m", lambda d: np.asarray(50.0), r"lift_m must be in \[0.0, 1.0\] m"),
    ("name", lambda d: np.asarray(""), "name must be a non-empty str"),
]


@pytest.mark.parametrize(
    ("key", "value", "match"), DEMO_VALUES, ids=[f"{c[0]}-{i}" for i, c in enumerate(DEMO_VALUES)]
)
def test_demonstration_values_are_checked_like_the_constructor(
    key: str, value: Callable[[Demonstration], object], match: str, tmp_path: Path
) -> None:
    demo = load_demo("pinch")
    good = demo.save(tmp_path / "good.npz")
    refused("demo", rewrite(good, tmp_path / "bad.npz", **{key: value(demo)}), match)


MODEL_VALUES: list[tuple[dict[str, Callable[[ContactModel], object]], str]] = [
    (
        {"cutoff_m": lambda m: np.asarray(-0.01)},
        r"invalid contact model: cutoff_m must be in \[0.002, 0.05\] m",
    ),
    ({"cutoff_m": lambda m: np.asarray(5.0)}, r"cutoff_m must be in \[0.002, 0.05\] m; got 5.0"),
    ({"cutoff_m": lambda m: np.asarray(0.003)}, "beyond the cut-off 0.003 m"),
    ({"lambda_per_m2": lambda m: np.asarray(-1.0)}, "lambda_per_m2 must be finite and >= 0.0"),
    ({"left_weights": lambda m: -m.links[0].weights}, "contact weights must be non-negative and sum to 1"),
    ({"left_weights": lambda m: np.zeros(12)}, "sum to 1; got min 0, sum 0"),
    ({"right_weights": lambda m: 2.0 * m.links[1].weights}, "sum to 1; got .* sum 2"),
    ({"left_weights": lambda m: np.full(5, 0.2)}, r"weights must have shape \(12,\); got \(5,\)"),
    ({"left_distance_m": lambda m: -m.links[0].distance_m}, "distance_m must be >= 0"),
    (
        {"left_distance_m": lambda m: m.links[0].distance_m + 1.0},
        "left link has a contact .* beyond the cut-off",
    ),
    ({"right_curvature": lambda m: np.full(12, 1e300)}, r"curvature must be within \+-1e\+06 1/m"),
    (
        {"left_link_in_feature": lambda m: m.links[0].link_in_feature + np.array([1.0, 0.0, 0.0])},
        "left link lies .* m from one of its contacts' features",
    ),
    (
        {
            "left_link_in_feature": lambda m: m.links[0].link_in_feature[:2],
            "left_curvature": lambda m: m.links[0].curvature[:2],
            "left_weights": lambda m: np.full(2, 0.5),
            "left_distance_m": lambda m: m.links[0].distance_m[:2],
        },
        r"a link needs at least 3 contacts as \(n, 3\) poses; got \(2, 3\)",
    ),
    ({"left_link_in_feature": lambda m: np.zeros((0, 3))}, r"at least 3 contacts .* got \(0, 3\)"),
]


@pytest.mark.parametrize(
    ("changes", "match"), MODEL_VALUES, ids=[f"model-{i}" for i in range(len(MODEL_VALUES))]
)
def test_contact_model_values_are_checked_like_the_constructor(
    changes: dict[str, Callable[[ContactModel], object]], match: str, tmp_path: Path
) -> None:
    model = synthetic_model()
    good = model.save(tmp_path / "good.npz")
    refused("model", rewrite(good, tmp_path / "bad.npz", **{k: f(model) for k, f in changes.items()}), match)


def test_the_shipped_demonstration_passes_every_check() -> None:
    demo = load_demo("pinch")
    assert demo.name == "pinch" and 0.018 <= demo.aperture_m <= 0.12


def test_saving_where_it_cannot_be_written_is_an_output_error(tmp_path) -> None:
    from mjassist.datafile import save_npz
    from mjassist.errors import OutputError

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(OutputError, match="cannot be written"):
        save_npz(blocker / "model.npz", "contact_model", 1, {"x": np.zeros(2)})
    folder = tmp_path / "taken.npz"
    folder.mkdir()
    with pytest.raises(OutputError, match=r"taken\.npz"):
        save_npz(folder, "contact_model", 1, {"x": np.zeros(2)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "taken.npz"]
