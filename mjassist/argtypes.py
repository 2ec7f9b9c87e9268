"""Numeric argument types of the command lines (``mjassist`` and ``mjassist session``): each raises
``argparse.ArgumentTypeError`` naming the value and the range. Imports nothing heavy."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} is out of range; give {lo}..{hi}")
        return value

    parse.__name__ = "integer"
    return parse


def float_in(lo: float, hi: float, *, unit: str = "") -> Callable[[str], float]:
    """A finite float in (lo, hi]."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(value) and lo < value <= hi):
            raise argparse.ArgumentTypeError(
                f"{text} is out of range; give a number in ({lo:g}, {hi:g}]{unit}"
            )
        return value

    parse.__name__ = "number"
    return parse
