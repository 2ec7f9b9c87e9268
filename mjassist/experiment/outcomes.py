"""Where each trial of an evaluation ended, under the strict protocol: one outcome per trial,
from the columns of its row (``strict.StrictMetrics``), in the order the protocol checks them.

- ``grasp``: a grasp success.
- ``no_close``: the fingers never closed (the timeout, or the user gave up).
- ``disturbed``: closed, but another object had moved more than 10 mm or turned more than 10
  degrees before the close.
- ``not_held``: closed without disturbing, but the target was not lifted and held for 1 s (the
  hand closed on air, on another object, or lost the target).
- ``off_position``: an object success, the close more than 1 cm from the intended grasp (another
  place on the target).
- ``off_tilt``: an object success within 1 cm of the intended grasp but more than 15 degrees from
  its orientation: the target held at the intended place in another orientation, which a user who
  drives only position cannot ask for when one place has grasps at several tilts.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from mjassist.experiment.strict import DISPLACEMENT_LIMIT_M, GRASP_POSITION_TOL_M, ROTATION_LIMIT_RAD

__all__ = ["FAILURES", "NEEDS", "OUTCOMES", "outcome_counts", "outcomes"]

OUTCOMES = ("grasp", "no_close", "disturbed", "not_held", "off_position", "off_tilt")
FAILURES = OUTCOMES[1:]
NEEDS = (
    "closed",
    "object_success",
    "grasp_success",
    "max_displacement_mm",
    "max_rotation_deg",
    "position_error_mm",
)


def outcomes(table: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """(n,) str: each row's outcome (``OUTCOMES``), from parsed columns (``eval_summary.parse_rows``);
    None when a column of ``NEEDS`` is missing (an older or partial results file)."""
    if any(c not in table for c in NEEDS):
        return None
    closed, held, grasped = (table[c].astype(bool) for c in ("closed", "object_success", "grasp_success"))
    moved = table["max_displacement_mm"] > 1e3 * DISPLACEMENT_LIMIT_M
    turned = table["max_rotation_deg"] > np.degrees(ROTATION_LIMIT_RAD)
    far = table["position_error_mm"] > 1e3 * GRASP_POSITION_TOL_M
    return np.select(
        [grasped, ~closed, ~held & (moved | turned), ~held, far],
        ["grasp", "no_close", "disturbed", "not_held", "off_position"],
        default="off_tilt",
    )


def outcome_counts(kinds: np.ndarray | None, idx: np.ndarray) -> dict[str, int] | None:
    """How many of the rows ``idx`` ended in each outcome (every one of ``OUTCOMES`` present)."""
    if kinds is None:
        return None
    chosen = kinds[idx]
    return {k: int(np.sum(chosen == k)) for k in OUTCOMES}
