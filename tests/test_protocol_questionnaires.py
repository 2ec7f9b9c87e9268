"""The raw NASA-TLX, the SUS and the preference: their items, scores against hand-computed
values, one-line refusals of bad answers, and the terminal asker with scripted input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.protocol.questionnaires import (
    SUS,
    TLX,
    TLX_SUBSCALES,
    ask_in_terminal,
    parse_answer,
    preference,
    questionnaire,
    validate_answers,
)


def test_the_tlx_has_the_six_standard_subscales() -> None:
    assert TLX_SUBSCALES == ("mental", "physical", "temporal", "performance", "effort", "frustration")
    assert all((i.lo, i.hi) == (0, 100) for i in TLX.items)
    assert TLX.item("temporal").prompt == "How hurried or rushed was the pace of the task?"
    assert (TLX.item("performance").low, TLX.item("performance").high) == ("Perfect", "Failure")
    assert (TLX.item("effort").low, TLX.item("effort").high) == ("Very low", "Very high")


def test_raw_tlx_is_the_mean_of_the_subscales() -> None:
    answers = dict(zip(TLX_SUBSCALES, [10, 20, 30, 40, 50, 65], strict=True))
    assert TLX.score(answers) == pytest.approx(215 / 6)
    assert TLX.score(dict.fromkeys(TLX_SUBSCALES, 0)) == 0.0
    assert TLX.score(dict.fromkeys(TLX_SUBSCALES, 100)) == 100.0


def test_the_sus_score_against_hand_computed_values() -> None:
    assert len(SUS.items) == 10 and all((i.lo, i.hi) == (1, 5) for i in SUS.items)
    assert SUS.items[0].prompt == "I think that I would like to use this system frequently."
    keys = [i.key for i in SUS.items]
    assert SUS.score(dict.fromkeys(keys, 3)) == 50.0  # neutral throughout
    best = {k: 5 if n % 2 == 0 else 1 for n, k in enumerate(keys)}  # agree with odd, disagree with even
    assert SUS.score(best) == 100.0
    assert SUS.score({k: 6 - v for k, v in best.items()}) == 0.0
    # 4,2,5,1,4,2,5,2,4,1: odd items (4-1)+(5-1)+(4-1)+(5-1)+(4-1) = 17,
    # even items (5-2)+(5-1)+(5-2)+(5-2)+(5-1) = 17
    answers = dict(zip(keys, [4, 2, 5, 1, 4, 2, 5, 2, 4, 1], strict=True))
    assert SUS.score(answers) == 2.5 * 34


def test_the_preference_is_one_of_the_block_labels() -> None:
    q = preference(["A", "B", "C"])
    assert q.item("preference").choices == ("A", "B", "C")
    assert validate_answers(q, {"preference": "b"}) == {"preference": "B"}
    assert q.score({"preference": "A"}) is None
    with pytest.raises(InvalidArgumentError, match=r"preference .*give one of A, B, C; got 'D'"):
        validate_answers(q, {"preference": "D"})
    with pytest.raises(InvalidArgumentError, match="2 or more distinct block labels"):
        preference(["A"])
    assert questionnaire("preference", ["A", "B"]).item("preference").choices == ("A", "B")
    with pytest.raises(InvalidArgumentError, match="unknown questionnaire 'nasa'"):
        questionnaire("nasa", ["A", "B"])


def test_typed_answers_are_parsed() -> None:
    mental = TLX.item("mental")
    assert parse_answer(mental, " 42 ") == 42
    assert parse_answer(mental, "0") == 0 and parse_answer(mental, "100") == 100
    for text, shown in [("105", "105"), ("-1", "-1"), ("4.5", "4.5"), ("abc", "abc"), ("", "")]:
        with pytest.raises(InvalidArgumentError) as err:
            parse_answer(mental, text)
        assert str(err.value) == f"mental (Mental demand): give a whole number from 0 to 100; got {shown!r}"
    with pytest.raises(InvalidArgumentError, match=r"sus1 \(Statement 1\): give a whole number from 1 to 5"):
        parse_answer(SUS.item("sus1"), "0")
    with pytest.raises(InvalidTypeError, match="must be a str"):
        parse_answer(mental, 42)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (101, r"got 101$"),
        (-5, r"got -5$"),
        (50.5, r"got 50.5$"),
        (math.nan, r"got nan$"),
        (math.inf, r"got inf$"),
        (True, r"got True of type bool"),
        (None, r"got None of type NoneType"),
        ("lots", r"got 'lots'"),
    ],
)
def test_bad_answers_are_refused_in_one_line_naming_the_item_and_range(value: object, match: str) -> None:
    answers: dict[str, object] = dict.fromkeys(TLX_SUBSCALES, 50)
    answers["effort"] = value
    with pytest.raises(
        InvalidArgumentError, match=r"^effort \(Effort\): give a whole number from 0 to 100; " + match
    ):
        validate_answers(TLX, answers)


def test_whole_answer_sets_are_checked() -> None:
    answers: dict[str, object] = dict.fromkeys(TLX_SUBSCALES, 50)
    # integral floats (a slider's) and numpy integers are the integers they hold
    answers["mental"], answers["physical"] = 70.0, np.int64(30)
    valid = validate_answers(TLX, answers)
    assert valid["mental"] == 70 and type(valid["mental"]) is int and type(valid["physical"]) is int
    assert list(valid) == list(TLX_SUBSCALES)
    del answers["frustration"]
    with pytest.raises(InvalidArgumentError, match=r"tlx: item frustration \(Frustration\) is missing; give"):
        validate_answers(TLX, answers)
    with pytest.raises(InvalidArgumentError, match=r"unknown item\(s\) \['joy'\]"):
        validate_answers(TLX, {**dict.fromkeys(TLX_SUBSCALES, 1), "joy": 3})
    with pytest.raises(InvalidTypeError, match="must be a mapping"):
        validate_answers(TLX, [50] * 6)  # type: ignore[arg-type]


def test_the_description_carries_everything_a_front_end_shows() -> None:
    d = json.loads(json.dumps(TLX.describe()))
    assert d["name"] == "tlx" and len(d["items"]) == 6
    performance = d["items"][3]
    assert performance["key"] == "performance" and (performance["lo"], performance["hi"]) == (0, 100)
    assert (performance["low"], performance["high"]) == ("Perfect", "Failure")
    assert performance["valid"] == "a whole number from 0 to 100"
    assert json.loads(json.dumps(preference(["A", "B"]).describe()))["items"][0]["choices"] == ["A", "B"]


def test_the_terminal_asks_again_after_an_invalid_answer() -> None:
    typed = iter(["101", "x", "40", "20", "30", "40", " 50", "60"])
    printed: list[str] = []
    asked: list[str] = []

    def fake_input(prompt: str) -> str:
        asked.append(prompt)
        return next(typed)

    answers = ask_in_terminal(TLX, input_fn=fake_input, print_fn=printed.append)
    assert answers == dict(zip(TLX_SUBSCALES, [40, 20, 30, 40, 50, 60], strict=True))
    assert asked[:3] == ["0-100> "] * 3  # the first item asked three times
    errors = [line for line in printed if "give a whole number" in line]
    assert errors == [
        "mental (Mental demand): give a whole number from 0 to 100; got '101'",
        "mental (Mental demand): give a whole number from 0 to 100; got 'x'",
    ]
    assert any("0 = Perfect, 100 = Failure" in line for line in printed)
    # a preference, and an input that ends: None, nothing half-answered
    assert ask_in_terminal(preference(["A", "B"]), input_fn=lambda _: "a", print_fn=printed.append) == {
        "preference": "A"
    }

    def ended(_: str) -> str:
        raise EOFError

    assert ask_in_terminal(SUS, input_fn=ended, print_fn=printed.append) is None
