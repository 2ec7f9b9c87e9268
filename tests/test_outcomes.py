"""Where trials ended (``experiment.outcomes``) on constructed rows whose outcome is known, at the
protocol's limits, and as the summary and report carry them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjassist.experiment.eval_report import write_report
from mjassist.experiment.eval_summary import parse_rows, summarize
from mjassist.experiment.outcomes import OUTCOMES, outcomes

T, F = True, False
NAN = float("nan")


def row(scene: int, mode: str, *, closed: bool, obj: bool, grasp: bool, moved: float = 0.0,
        turned: float = 0.0, pos: float = NAN) -> dict[str, object]:  # fmt: skip
    return {
        "scene": scene, "operator": "op", "mode": mode, "closed": closed, "object_success": obj,
        "grasp_success": grasp, "lenient_success": obj, "max_displacement_mm": moved,
        "max_rotation_deg": turned, "position_error_mm": pos, "orientation_error_deg": NAN,
        "time_to_success_s": 3.0 if grasp else 20.0, "timeout_s": 20.0, "key_presses": 4,
    }  # fmt: skip


# One row per outcome (and the limits: 10 mm and 10 degrees still tidy, 1 cm still in place),
# with what it must be called.
KNOWN = [
    (row(0, "bayes", closed=T, obj=T, grasp=T, moved=10.0, turned=10.0, pos=10.0), "grasp"),
    (row(1, "bayes", closed=F, obj=F, grasp=F, moved=40.0), "no_close"),
    (row(2, "bayes", closed=T, obj=F, grasp=F, moved=10.5, pos=2.0), "disturbed"),
    (row(3, "bayes", closed=T, obj=F, grasp=F, turned=12.0, pos=2.0), "disturbed"),
    (row(4, "bayes", closed=T, obj=F, grasp=F, moved=10.0, turned=10.0, pos=2.0), "not_held"),
    (row(5, "bayes", closed=T, obj=T, grasp=F, pos=16.0), "off_position"),
    (row(6, "bayes", closed=T, obj=T, grasp=F, pos=10.0), "off_tilt"),
]


def test_each_trial_gets_the_outcome_the_protocol_checks_first() -> None:
    table = parse_rows([r for r, _ in KNOWN])
    assert list(table["outcome"]) == [want for _, want in KNOWN]
    assert set(table["outcome"]) == set(OUTCOMES)


def test_rows_without_the_needed_columns_have_no_outcome() -> None:
    bare = [{k: v for k, v in r.items() if k != "max_rotation_deg"} for r, _ in KNOWN]
    table = parse_rows(bare)
    assert "outcome" not in table and outcomes(table) is None


def test_summary_counts_every_trial_once_and_the_report_shows_them(tmp_path: Path) -> None:
    rows = [r for r, _ in KNOWN]
    rows += [row(k, "manual", closed=F, obj=F, grasp=F) for k in range(len(KNOWN))]
    summary = summarize(rows)
    modes = summary["groups"]["op"]["modes"]
    assert modes["bayes"]["outcomes"] == {k: (2 if k == "disturbed" else 1) for k in OUTCOMES}
    assert modes["manual"]["outcomes"] == {k: (7 if k == "no_close" else 0) for k in OUTCOMES}
    for s in modes.values():
        assert sum(s["outcomes"].values()) == s["n"]
        assert s["outcomes"]["grasp"] == round(s["grasp_success_rate"] * s["n"])
    text = write_report(summary, tmp_path).read_text()
    assert "| mode | grasp | no close | disturbed | not held | off position | off tilt |" in text
    assert "| bayes | 1 | 1 | 2 | 1 | 1 | 1 |" in text and "| manual | 0 | 7 | 0 | 0 | 0 | 0 |" in text
    assert np.isclose(modes["bayes"]["grasp_success_rate"], 1 / 7)
