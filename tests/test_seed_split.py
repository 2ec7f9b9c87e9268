"""The held-out seeds stay held out: no test, tool, example or document uses one."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import mjassist as mja
from mjassist.errors import InvalidArgumentError
from mjassist.experiment import seeds
from mjassist.experiment.seeds import DEV, TEST, Split, evaluation_seeds, split_of

ROOT = Path(__file__).resolve().parents[1]
# Integer literals, with or without digit separators.
NUMBER = re.compile(r"(?<![\w.])\d[\d_]*(?![\w.])")


def test_the_ranges_split_the_seeds() -> None:
    assert DEV.end == TEST.start == seeds.TEST_SEED_START
    assert split_of(0) is Split.DEV and split_of(TEST.start - 1) is Split.DEV
    assert split_of(TEST.start) is Split.TEST and split_of(TEST.end - 1) is Split.TEST
    with pytest.raises(InvalidArgumentError, match="seed must be in"):
        split_of(TEST.end)
    # Nine reseeds (experiment.setup) stay in the split they started in.
    from mjassist.experiment.setup import RESEED_STRIDE, SETUP_ATTEMPTS

    for seed in evaluation_seeds("test", 200) + evaluation_seeds("dev", 200):
        assert split_of(seed) is split_of(seed + RESEED_STRIDE * (SETUP_ATTEMPTS - 1))
    assert all(s in TEST for s in evaluation_seeds("test", 10))
    assert all(s in DEV for s in evaluation_seeds("dev", 10))


def test_the_suite_refuses_held_out_scenes() -> None:
    with pytest.raises(AssertionError, match="held-out scene"):
        mja.Scene.generate(TEST.start, 3)


def _held_out_literals(path: Path) -> list[str]:
    found = []
    for number in NUMBER.findall(path.read_text(errors="replace")):
        value = int(number.replace("_", ""))
        if value in TEST:
            found.append(number)
    return found


def test_no_test_tool_or_document_names_a_held_out_seed() -> None:
    files = [
        *ROOT.glob("tests/**/*.py"),
        *ROOT.glob("tools/**/*.py"),
        *ROOT.glob("tasks/**/*.py"),
        *ROOT.glob("docs/**/*.md"),
        *ROOT.glob("mjassist/**/*.py"),
        ROOT / "README.md",
    ]
    # The split's own definition names its bounds; nothing else may.
    allowed = {ROOT / "mjassist/experiment/seeds.py"}
    offenders = {
        str(p.relative_to(ROOT)): hits for p in files if p not in allowed if (hits := _held_out_literals(p))
    }
    assert not offenders, f"held-out seeds named outside mjassist/experiment/seeds.py: {offenders}"
    assert len(files) > 50
