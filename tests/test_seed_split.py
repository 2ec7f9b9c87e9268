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


def _held_out_literals(text: str) -> list[str]:
    return [n for n in NUMBER.findall(text) if int(n.replace("_", "")) in TEST]


def _code_blocks(markdown: str) -> str:
    """The fenced code of a Markdown file: its examples (a report may name the seeds it used)."""
    return "\n".join(re.findall(r"```[^\n]*\n(.*?)```", markdown, re.S))


def test_no_test_tool_or_example_names_a_held_out_seed() -> None:
    code = [*ROOT.glob("tests/**/*.py"), *ROOT.glob("tools/**/*.py"), *ROOT.glob("tasks/**/*.py")]
    code += [p for p in ROOT.glob("mjassist/**/*.py") if p != ROOT / "mjassist/experiment/seeds.py"]
    docs = [*ROOT.glob("docs/**/*.md"), ROOT / "README.md"]
    offenders = {
        str(p.relative_to(ROOT)): hits
        for p in code + docs
        if (hits := _held_out_literals(_code_blocks(p.read_text()) if p.suffix == ".md" else p.read_text()))
    }
    # The split's own definition names its bounds; nothing else may use one.
    assert not offenders, f"held-out seeds named outside mjassist/experiment/seeds.py: {offenders}"
    assert len(code) > 50 and len(docs) >= 5
