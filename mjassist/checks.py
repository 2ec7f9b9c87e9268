"""The argument checks every stage shares: a user's value shown briefly in a message, and real
numbers checked for type, finiteness and range with the library's errors."""

from __future__ import annotations

import math
import numbers

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError


def brief(value: object) -> str:
    """A one-line repr of a user's value for an error message (numbers as str), at most 80 characters."""
    text = str(value) if isinstance(value, float | int | np.number) else repr(value)
    text = " ".join(text.split())
    return text if len(text) <= 80 else text[:77] + "..."


def real(
    name: str,
    value: object,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    unit: str = "",
) -> float:
    """``value`` as a finite float in [lo, hi] ((lo, hi] with ``lo_open``); bools are not numbers.
    InvalidTypeError for a non-number, InvalidArgumentError outside the range or not finite."""
    if type(value) is float:  # the common case, checked in control loops: skip the ABC checks
        v = value
    elif isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(
            f"{name} must be a real number; got {brief(value)} of type {type(value).__name__}"
        )
    else:
        try:
            v = float(value)
        except OverflowError:  # an int beyond float range
            v = math.inf
    if not (math.isfinite(v) and (lo < v if lo_open else lo <= v) and v <= hi):
        raise InvalidArgumentError(
            f"{name} must be {interval(lo, hi, lo_open)}{' ' + unit if unit else ''}; got {brief(value)}"
        )
    return v


def interval(lo: float, hi: float, lo_open: bool = False) -> str:
    """The valid range in words: ``in [lo, hi]``, ``in (lo, hi]``, ``finite and >= lo``, ``finite``."""
    if hi == math.inf:
        return "finite" if lo == -math.inf else f"finite and {'>' if lo_open else '>='} {lo}"
    return f"in {'(' if lo_open else '['}{lo}, {hi}]"
