"""The study's questionnaires: the raw NASA-TLX, the SUS and the mode preference.

- NASA-TLX, raw (Hart & Staveland 1988; Hart 2006, "NASA-TLX 20 years later"): the six subscales
  with their standard questions and anchors, each an integer 0-100 (performance runs from
  "Perfect" to "Failure", so higher is worse on every subscale); raw TLX = their unweighted mean.
- SUS (Brooke 1996): the ten standard items, each 1 (strongly disagree) to 5 (strongly agree);
  score = 2.5 x (sum of (x - 1) over the odd items + (5 - x) over the even items), 0-100.
- Preference: which of the participant's blocks (by label, A, B, ...) they preferred.

A ``Questionnaire`` describes itself (``describe``: items, prompts, anchors, ranges) for any
front end; ``parse_answer`` reads one typed answer, ``validate_answers`` a whole set, and
``ask_in_terminal`` asks on a terminal, asking again after an invalid answer.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjassist.checks import brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError

Answer = int | str


@dataclass(frozen=True)
class Item:
    """One question: ``key`` (stored), ``title``, ``prompt``; a scale of integers ``lo``..``hi``
    with anchor texts ``low`` and ``high``, or (``choices`` non-empty) one of ``choices``."""

    key: str
    title: str
    prompt: str
    lo: int = 0
    hi: int = 0
    low: str = ""
    high: str = ""
    choices: tuple[str, ...] = ()

    @property
    def valid(self) -> str:
        """The valid answers, in words."""
        if self.choices:
            return f"one of {', '.join(self.choices)}"
        return f"a whole number from {self.lo} to {self.hi}"


@dataclass(frozen=True)
class Questionnaire:
    """``name`` (tlx, sus, preference), ``title``, ``instructions``, ``items``; ``context`` says
    what it is about (the block just finished), set by the runner."""

    name: str
    title: str
    instructions: str
    items: tuple[Item, ...]
    context: str = ""

    def item(self, key: str) -> Item:
        for it in self.items:
            if it.key == key:
                return it
        raise InvalidArgumentError(
            f"{self.name} has no item {key!r:.40}; it has {[i.key for i in self.items]}"
        )

    def describe(self) -> dict[str, Any]:
        """Everything a front end needs to show it (plain JSON-able values)."""
        return {
            "name": self.name,
            "title": self.title,
            "instructions": self.instructions,
            "context": self.context,
            "items": [
                {**dataclasses.asdict(i), "choices": list(i.choices), "valid": i.valid} for i in self.items
            ],
        }

    def score(self, answers: Mapping[str, Answer]) -> float | None:
        """Raw TLX (mean of the six, 0-100) or SUS score (0-100) of valid ``answers``; None for
        the preference."""
        a = validate_answers(self, answers)
        if self.name == "tlx":
            return float(np.mean([a[i.key] for i in self.items]))
        if self.name == "sus":
            odd_even = (
                int(a[i.key]) - 1 if k % 2 == 0 else 5 - int(a[i.key]) for k, i in enumerate(self.items)
            )
            return 2.5 * sum(odd_even)
        return None


def _tlx(key: str, title: str, prompt: str, low: str = "Very low", high: str = "Very high") -> Item:
    return Item(key, title, prompt, 0, 100, low, high)


TLX = Questionnaire(
    "tlx",
    "NASA Task Load Index (raw TLX)",
    "Rate the block you just finished on each scale from 0 to 100.",
    (
        _tlx("mental", "Mental demand", "How mentally demanding was the task?"),
        _tlx("physical", "Physical demand", "How physically demanding was the task?"),
        _tlx("temporal", "Temporal demand", "How hurried or rushed was the pace of the task?"),
        _tlx(
            "performance",
            "Performance",
            "How successful were you in accomplishing what you were asked to do?",
            "Perfect",
            "Failure",
        ),
        _tlx("effort", "Effort", "How hard did you have to work to accomplish your level of performance?"),
        _tlx(
            "frustration",
            "Frustration",
            "How insecure, discouraged, irritated, stressed, and annoyed were you?",
        ),
    ),
)
TLX_SUBSCALES = tuple(i.key for i in TLX.items)

_SUS_TEXT = (
    "I think that I would like to use this system frequently.",
    "I found the system unnecessarily complex.",
    "I thought the system was easy to use.",
    "I think that I would need the support of a technical person to be able to use this system.",
    "I found the various functions in this system were well integrated.",
    "I thought there was too much inconsistency in this system.",
    "I would imagine that most people would learn to use this system very quickly.",
    "I found the system very cumbersome to use.",
    "I felt very confident using the system.",
    "I needed to learn a lot of things before I could get going with this system.",
)
SUS = Questionnaire(
    "sus",
    "System Usability Scale (SUS)",
    "For each statement, answer from 1 (strongly disagree) to 5 (strongly agree).",
    tuple(
        Item(f"sus{k + 1}", f"Statement {k + 1}", text, 1, 5, "Strongly disagree", "Strongly agree")
        for k, text in enumerate(_SUS_TEXT)
    ),
)


def preference(labels: Sequence[str]) -> Questionnaire:
    """The mode preference among the participant's blocks ``labels`` (A, B, ...)."""
    if isinstance(labels, str) or len(labels) < 2 or len(set(labels)) != len(labels):
        raise InvalidArgumentError(f"labels must be 2 or more distinct block labels; got {brief(labels)}")
    return Questionnaire(
        "preference",
        "Preference",
        "Think of all the blocks you did.",
        (Item("preference", "Preference", "Which block did you prefer?", choices=tuple(labels)),),
    )


QUESTIONNAIRES = ("tlx", "sus", "preference")


def questionnaire(name: str, labels: Sequence[str]) -> Questionnaire:
    """The questionnaire called ``name`` (a preference among ``labels``)."""
    if name == "tlx":
        return TLX
    if name == "sus":
        return SUS
    if name == "preference":
        return preference(labels)
    raise InvalidArgumentError(f"unknown questionnaire {name!r:.40}; choose one of {list(QUESTIONNAIRES)}")


_INTEGER = re.compile(r"[+-]?\d+")


def parse_answer(item: Item, text: str) -> Answer:
    """``text`` typed for ``item`` as its answer: an integer in range (surrounding spaces
    ignored) or one of its choices (any case); InvalidArgumentError naming the item and the
    valid answers otherwise."""
    if not isinstance(text, str):
        raise InvalidTypeError(f"{item.key}: the typed answer must be a str; got {type(text).__name__}")
    typed = text.strip()
    if item.choices:
        for choice in item.choices:
            if typed.casefold() == choice.casefold():
                return choice
    elif _INTEGER.fullmatch(typed) and item.lo <= int(typed) <= item.hi:
        return int(typed)
    raise InvalidArgumentError(f"{item.key} ({item.title}): give {item.valid}; got {brief(typed)}")


def _value(item: Item, value: object) -> Answer:
    if isinstance(value, str):
        return parse_answer(item, value)
    where = f"{item.key} ({item.title}): give {item.valid}"
    if item.choices or isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InvalidArgumentError(f"{where}; got {brief(value)} of type {type(value).__name__}")
    v = float(value)
    # an integral float (a slider's 50.0) is that integer; NaN, infinities and fractions are not
    if not math.isfinite(v) or v != int(v) or not item.lo <= v <= item.hi:
        raise InvalidArgumentError(f"{where}; got {brief(value)}")
    return int(v)


def validate_answers(q: Questionnaire, answers: Mapping[str, object]) -> dict[str, Answer]:
    """``answers`` ({item key: answer}) checked against ``q``: every item answered once, each
    in its range (or one of its choices), nothing else; InvalidArgumentError naming the first
    problem and what is valid. Returns the answers in item order (ints and choice labels)."""
    if not isinstance(answers, Mapping):
        raise InvalidTypeError(f"{q.name} answers must be a mapping of item -> answer; got {brief(answers)}")
    keys = [i.key for i in q.items]
    extra = [k for k in answers if k not in keys]
    if extra:
        raise InvalidArgumentError(f"{q.name}: unknown item(s) {extra}; the items are {keys}")
    missing = [k for k in keys if k not in answers]
    if missing:
        item = q.item(missing[0])
        raise InvalidArgumentError(f"{q.name}: item {item.key} ({item.title}) is missing; give {item.valid}")
    return {i.key: _value(i, answers[i.key]) for i in q.items}


def ask_in_terminal(
    q: Questionnaire,
    input_fn: Callable[[str], str] = input,
    print_fn: Callable[[str], None] = print,
) -> dict[str, Answer] | None:
    """Ask ``q`` item by item on a terminal (``input_fn`` reads a line, ``print_fn`` writes one),
    asking again after an invalid answer; the answers, or None if the input ends (EOF)."""
    print_fn(f"== {q.title} ==")
    for line in (q.context, q.instructions):
        if line:
            print_fn(line)
    answers: dict[str, Answer] = {}
    for n, item in enumerate(q.items, start=1):
        print_fn(f"[{n}/{len(q.items)}] {item.title}: {item.prompt}")
        if item.choices:
            print_fn(f"    choose one of: {', '.join(item.choices)}")
            prompt = f"{'/'.join(item.choices)}> "
        else:
            print_fn(f"    {item.lo} = {item.low}, {item.hi} = {item.high}")
            prompt = f"{item.lo}-{item.hi}> "
        while item.key not in answers:
            try:
                text = input_fn(prompt)
            except EOFError:
                return None
            try:
                answers[item.key] = parse_answer(item, text)
            except InvalidArgumentError as err:
                print_fn(str(err))
    return answers
