"""The argument checks every stage shares: a user's value shown briefly in a message, and real
numbers checked for type, finiteness and range with the library's errors."""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import NDArray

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


def flag(name: str, value: object) -> bool:
    """``value`` as a bool (a numpy bool too); InvalidTypeError for anything else (0 and 1 included)."""
    if value is True or value is False:
        return value
    if not isinstance(value, np.bool_):
        raise InvalidTypeError(f"{name} must be a bool; got {brief(value)} of type {type(value).__name__}")
    return bool(value)


def interval(lo: float, hi: float, lo_open: bool = False) -> str:
    """The valid range in words: ``in [lo, hi]``, ``in (lo, hi]``, ``finite and >= lo``, ``finite``."""
    if hi == math.inf:
        return "finite" if lo == -math.inf else f"finite and {'>' if lo_open else '>='} {lo}"
    return f"in {'(' if lo_open else '['}{lo}, {hi}]"


_FLOAT64 = np.dtype(np.float64)


def real_array(value: object, name: str, shape: tuple[int, ...], want: str) -> NDArray[np.float64]:
    """``value`` as a float64 array of ``shape``; InvalidTypeError unless it holds real numbers,
    InvalidArgumentError for another shape (``want`` says what is valid). Finiteness is the caller's."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == shape:
        return value  # the common case, every control step
    try:
        arr = np.asarray(value)  # type: ignore[call-overload]  # any value: a bad one is refused here
    except (TypeError, ValueError) as err:  # ragged nesting
        raise InvalidTypeError(f"{name} must be {want}; got {brief(value)}") from err
    if arr.dtype.kind not in "iuf":
        raise InvalidTypeError(f"{name} must be {want}; got {arr.dtype} {brief(value)}")
    if arr.shape != shape:
        raise InvalidArgumentError(f"{name} must be {want}; got shape {arr.shape}: {brief(value)}")
    return arr.astype(np.float64, copy=False)


def finite_array(
    name: str, value: object, shape: tuple[int | None, ...], *, copy: bool = False
) -> NDArray[np.float64]:
    """``value`` as a finite float64 array whose shape fits ``shape`` (None: any length); a copy
    with ``copy``, else the same object if it already is one. InvalidTypeError unless it holds
    real numbers, InvalidArgumentError for another shape or a NaN or inf."""
    try:
        arr = np.asarray(value)  # type: ignore[call-overload]  # any value: a bad one is refused here
    except (TypeError, ValueError) as err:  # ragged nesting
        raise InvalidTypeError(f"{name} must be an array of real numbers; got {brief(value)}") from err
    if arr.dtype.kind not in "iuf":
        raise InvalidTypeError(f"{name} must be an array of real numbers; got dtype {arr.dtype}")
    if arr.ndim != len(shape) or any(s not in (None, a) for s, a in zip(shape, arr.shape, strict=True)):
        want = (
            "("
            + ", ".join("n" if s is None else str(s) for s in shape)
            + ("," if len(shape) == 1 else "")
            + ")"
        )
        raise InvalidArgumentError(f"{name} must have shape {want}; got {arr.shape}")
    arr = arr.astype(np.float64, copy=copy)
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite; it holds NaN or inf")
    return arr
