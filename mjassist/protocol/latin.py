"""Counterbalancing: the balanced Latin square of mode orders, participant IDs and block labels."""

from __future__ import annotations

from mjassist.errors import InvalidArgumentError


def williams_square(n: int) -> list[list[int]]:
    """A balanced Latin square of ``n`` conditions (Williams 1949): n rows for even n, 2n for odd
    n (the n rows and their mirror images); each row is an order of 0..n-1, each condition is in
    each position and directly follows each other condition equally often over the rows."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InvalidArgumentError(f"the number of conditions must be an integer >= 1; got {n!r}")
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:  # 0, 1, n-1, 2, n-2, ...
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    return rows if n % 2 == 0 else rows + [row[::-1] for row in rows]


def participant_ids(n: int) -> list[str]:
    """P01..PNN (zero-padded to at least two digits)."""
    width = max(2, len(str(n)))
    return [f"P{k + 1:0{width}d}" for k in range(n)]


def block_label(position: int) -> str:
    """What a participant calls the block at ``position`` (0-based): A, B, C, ... (no mode names,
    so that the participant is not told which assistance is which)."""
    return chr(ord("A") + position)
