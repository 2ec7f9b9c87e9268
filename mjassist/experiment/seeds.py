"""The seed split: a development range for tuning, tests and examples, a held-out test range for claims.

Scene seeds below ``TEST_SEED_START`` (10^9) are development seeds: tune, test and show examples
on them. Seeds in [10^9, 2 x 10^9) are held out: only ``mjassist evaluate --split test`` (the
default) draws from them, and nothing is tuned on what it reports. A scene that offers no
plannable grasp is replaced by one ``RESEED_STRIDE`` seeds on (``experiment.setup``); nine such
steps stay inside the range they started in. The test suite refuses to generate a held-out
scene (``tests/conftest.py``), and a test checks that no test, tool or document names one.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from mjassist.checks import brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError

TEST_SEED_START = 1_000_000_000
TEST_SEED_END = 2_000_000_000  # exclusive; below 2^31, the largest seed the command line takes
DEV_EVALUATION_START = 500_000_000  # ``evaluate --split dev`` draws here, clear of the study's seeds


class Split(StrEnum):
    DEV = "dev"
    TEST = "test"


@dataclass(frozen=True)
class SeedRange:
    """Seeds ``start`` <= seed < ``end`` of one split."""

    split: Split
    start: int
    end: int

    def __contains__(self, seed: object) -> bool:
        return isinstance(seed, int) and not isinstance(seed, bool) and self.start <= seed < self.end


DEV = SeedRange(Split.DEV, 0, TEST_SEED_START)
TEST = SeedRange(Split.TEST, TEST_SEED_START, TEST_SEED_END)


def split_of(seed: int) -> Split:
    """Which split a scene seed belongs to; InvalidArgumentError outside [0, 2 x 10^9)."""
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise InvalidTypeError(f"seed must be an int; got {brief(seed)}")
    if seed in DEV:
        return Split.DEV
    if seed in TEST:
        return Split.TEST
    raise InvalidArgumentError(f"seed must be in [0, {TEST_SEED_END}); got {seed}")


def parse_split(split: Split | str) -> Split:
    """``split`` as a Split; InvalidArgumentError naming the choices otherwise."""
    try:
        return Split(split)
    except ValueError:
        raise InvalidArgumentError(
            f"unknown split {brief(split)}; choose one of {[s.value for s in Split]}"
        ) from None


def evaluation_seeds(split: Split | str, n: int) -> list[int]:
    """The scene seeds of an evaluation of ``n`` scenes: consecutive from the start of the held-out
    range (test) or from ``DEV_EVALUATION_START`` (dev), so that evaluations of different sizes
    share their first scenes."""
    split = parse_split(split)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100_000:
        raise InvalidArgumentError(f"the number of scenes must be an int in [1, 100000]; got {brief(n)}")
    start = TEST_SEED_START if split is Split.TEST else DEV_EVALUATION_START
    return list(range(start, start + n))
