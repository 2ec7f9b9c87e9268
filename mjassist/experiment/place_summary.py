"""The place stage's numbers of a pick-and-place evaluation: per operator and mode, from the rows.

- ``pick_place_success``: the grasp a grasp success (``strict``) and the object then at rest
  inside the intended region; ``place_success`` the latter alone (whatever the grasp);
- ``place_success_given_grasp``: of the trials whose grasp held (object success), the share
  placed;
- ``place_error_mm`` (median over released objects): the object's centre to the region's;
- ``place_time_s`` (median over placed objects): from the carry's start to the release;
- ``total_time_s``: first input to the release for a pick-and-place success, the two timeouts'
  sum (censored) for any other trial; the median;
- ``place_key_presses`` (mean over trials that carried), ``place_switches`` (mean).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mjassist.experiment.pick_place import PLACE_TIMEOUT_S

COLUMNS = (
    ("pick & place success", "pick_place_success", "{:.0%}"),
    ("place success", "place_success", "{:.0%}"),
    ("placed, of grasps held", "place_success_given_grasp", "{:.0%}"),
    ("place error, mm (median)", "place_error_mm", "{:.1f}"),
    ("place time, s (median)", "place_time_s", "{:.2f}"),
    ("total time, s (median)", "total_time_s", "{:.2f}"),
    ("place key presses (mean)", "place_key_presses", "{:.1f}"),
    ("place switches (mean)", "place_switches", "{:.1f}"),
)


def _true(v: object) -> bool:
    return str(v) == "True"


def _num(v: object) -> float:
    try:
        return float(v)  # type: ignore[arg-type]  # a CSV cell
    except (TypeError, ValueError):
        return math.nan


def _median(values: list[float]) -> float | None:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else None


def _mean(values: list[float]) -> float | None:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def _group(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    held = [r for r in rows if _true(r["object_success"])]
    carried = [r for r in rows if math.isfinite(_num(r["place_time_s"]))]
    both = [_true(r["grasp_success"]) and _true(r["place_success"]) for r in rows]
    censored = [_num(r["timeout_s"]) + PLACE_TIMEOUT_S for r in rows]
    total = [_num(r["total_time_s"]) if ok else c for r, ok, c in zip(rows, both, censored, strict=True)]
    return {
        "n_trials": n,
        "pick_place_success": sum(both) / n if n else None,
        "place_success": sum(_true(r["place_success"]) for r in rows) / n if n else None,
        "place_success_given_grasp": (
            sum(_true(r["place_success"]) for r in held) / len(held) if held else None
        ),
        "place_error_mm": _median([_num(r["place_error_mm"]) for r in rows if _true(r["released"])]),
        "place_time_s": _median([_num(r["place_time_s"]) for r in rows if _true(r["place_success"])]),
        "total_time_s": _median(total),
        "place_key_presses": _mean([_num(r["place_key_presses"]) for r in carried]),
        "place_switches": _mean([_num(r["place_switches"]) for r in carried]),
    }


def place_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """{operator: {mode: numbers}} of a pick-and-place evaluation's rows (see the module)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for op in sorted({str(r["operator"]) for r in rows}):
        mine = [r for r in rows if r["operator"] == op]
        modes = list(dict.fromkeys(str(r["mode"]) for r in mine))
        out[op] = {m: _group([r for r in mine if r["mode"] == m]) for m in modes}
    return out


def place_tables_md(summary: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[str]:
    """Markdown lines: one table per operator of the place stage's numbers."""
    lines = ["## The place stage", ""]
    for op, modes in summary.items():
        n = max((g["n_trials"] for g in modes.values()), default=0)
        lines += [f"**{op}** ({n} trials per mode)", ""]
        lines.append("| mode | " + " | ".join(title for title, _, _ in COLUMNS) + " |")
        lines.append("|---|" + "---:|" * len(COLUMNS))
        for mode, g in modes.items():
            cells = ["-" if g[key] is None else fmt.format(g[key]) for _, key, fmt in COLUMNS]
            lines.append(f"| {mode} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines
