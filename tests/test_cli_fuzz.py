"""Property-based tests of the command line's parser: any argument list either parses into
values inside their documented ranges or is refused with one line and exit code 2."""

from __future__ import annotations

import contextlib
import io
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mjassist.cli import build_parser, max_workers
from mjassist.names import MAX_OBJECTS, MODES, OPERATORS

COMMANDS = ["scene", "grasps", "demo", "trial", "study", "teleop"]
OPTIONS = [
    "--seed", "--objects", "--scene", "--out", "--width", "--height", "--mode", "--modes",
    "--operator", "--participant", "--participants", "--trials", "--target", "--timeout",
    "--workers", "--max-candidates", "--method", "--demo", "--max-seconds", "--video",
    "--rerun", "--state-log", "--resume", "--no-verify",
]  # fmt: skip
VALUES = st.one_of(
    st.integers(-(2**40), 2**40).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["nan", "-inf", "1e309", "0x10", "", " ", "-", "--", "1_000", "\uff13", "None", "x.png"]),
    st.sampled_from([*MODES, *OPERATORS, "kde", "antipodal", "pinch"]),
    st.text(max_size=12),
)
ARGV = st.tuples(
    st.sampled_from(COMMANDS), st.lists(st.one_of(st.sampled_from(OPTIONS), VALUES), max_size=8)
).map(lambda t: [t[0], *t[1]])

FUZZ = settings(
    max_examples=400, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


def _parse(argv: list[str]):
    parser = build_parser()
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            return parser.parse_args(argv), ""
        except SystemExit as done:
            assert done.code in (0, 2), (argv, done.code)
            return None, err.getvalue()


@FUZZ
@given(ARGV)
def test_any_argv_parses_into_range_or_is_one_line_exit_2(argv: list[str]) -> None:
    args, err = _parse(argv)
    if args is None:
        assert "Traceback" not in err
        assert len(err.strip().splitlines()) <= 1 or err.startswith("usage:"), err  # --help prints usage
        return
    # Whatever parsed lies inside the documented ranges: the commands never see bad values.
    assert 0 <= args.seed <= 2**31 - 1
    if hasattr(args, "objects"):
        assert 1 <= args.objects <= MAX_OBJECTS
    for name in ("timeout", "max_seconds"):
        value = getattr(args, name, None)
        assert value is None or (math.isfinite(value) and value > 0)
    if hasattr(args, "workers"):
        assert 1 <= args.workers <= max_workers()
    for name in ("width", "height"):
        assert getattr(args, name, 16) >= 16
    for name in ("participant", "target"):
        value = getattr(args, name, None)
        assert value is None or value >= 0
    if hasattr(args, "modes"):
        assert set(args.modes) <= set(MODES)


@FUZZ
@given(st.lists(st.text(max_size=10), max_size=6))
def test_arbitrary_text_never_raises_past_the_parser(argv: list[str]) -> None:
    _parse(argv)
