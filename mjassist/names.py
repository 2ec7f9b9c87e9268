"""The names and limits a user chooses from, importable without numpy or MuJoCo.

The command line builds its parser (and answers ``--help``) from these alone; the stages that
act on a choice import them from here, so the parser and the library cannot disagree.
"""

from __future__ import annotations

from enum import StrEnum

from mjassist.errors import InvalidArgumentError


class Mode(StrEnum):
    """How the assistant arbitrates between the user and the selected trajectory."""

    MANUAL = "manual"
    PAPER = "paper"
    GREEDY = "greedy"
    BAYES = "bayes"
    BLEND = "blend"

    @classmethod
    def parse(cls, value: object) -> Mode:
        """``value`` as a Mode; an unknown one raises InvalidArgumentError listing the valid."""
        try:
            return cls(value)  # type: ignore[arg-type]  # any value: a bad one is the error below
        except ValueError:
            raise InvalidArgumentError(
                f"unknown mode {value!r:.80}; choose one of {[m.value for m in cls]}"
            ) from None


MODES = tuple(m.value for m in Mode)
OPERATORS = ("participant", "scripted", "noisy", "laggy", "switching")
DEFAULT_MODES = ("manual", "paper", "bayes")  # bayes: the best assisted mode in the study
GRASP_METHODS = ("kde", "antipodal")
MAX_OBJECTS = 12  # a 0.6 m wide floor takes about 12 props of up to 7 cm, counting stacks
