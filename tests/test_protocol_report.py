"""The session report read back from constructed sessions with known answers: evaluate's rows
and summary, the questionnaires' statistics against scipy and Holm by hand, and the command."""

from __future__ import annotations

import csv
import functools
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps
from test_protocol_runner import FakeFrontEnd, base_log, read_rows

from mjassist.errors import InvalidArgumentError, StudyFileError
from mjassist.experiment.stats import holm
from mjassist.protocol import analysis
from mjassist.protocol import schedule as schedule_module
from mjassist.protocol.command import main
from mjassist.protocol.participant_files import COLUMNS
from mjassist.protocol.questionnaires import SUS, TLX_SUBSCALES, Questionnaire
from mjassist.protocol.report import report
from mjassist.protocol.runner import run_participant
from mjassist.protocol.schedule import Schedule, plan_schedule

MODES = ("manual", "bayes", "greedy")
BASE_TLX = {"manual": 60, "bayes": 30, "greedy": 40}  # lower is less workload
MANUAL_FAILS = ("manual", 1, False)  # (mode, scene, practice): fails for everyone; the rest succeed
PREFERRED_LABEL = {"P01": "A", "P02": "B", "P03": "A", "P04": "C"}


def tlx_value(participant: str, mode: str, item: int) -> int:
    """Known answers: the mode's base, 3 per participant number, the item's index; P02 rates
    greedy like manual so that the pairs are not all of one sign."""
    p = int(participant[1:])
    base = BASE_TLX["manual"] if (participant, mode) == ("P02", "greedy") else BASE_TLX[mode]
    return base + 3 * p + item


@functools.cache
def study_schedule() -> Schedule:
    target = base_log().target_object
    return plan_schedule(4, MODES, 2, 11, practice_trials=1, resolve=lambda seed: (seed, target))


def run_study(out: Path, participants: tuple[str, ...] = ("P01", "P02", "P03", "P04")) -> Schedule:
    s = study_schedule()
    s.save(out / "schedule.json")
    for pid in participants:
        modes = {b.number: b.mode for b in s.participant(pid).blocks}

        def answers(q: Questionnaire, block: int, pid: str = pid, modes: dict = modes) -> dict[str, object]:
            if q.name == "tlx":
                return {k: tlx_value(pid, modes[block], i) for i, k in enumerate(TLX_SUBSCALES)}
            if q.name == "sus":  # P01 the best possible, the others neutral
                best = {i.key: 5 if n % 2 == 0 else 1 for n, i in enumerate(SUS.items)}
                return best if pid == "P01" else dict.fromkeys(best, 3)
            return {"preference": PREFERRED_LABEL[pid]}

        front = FakeFrontEnd(
            lambda spec: "timeout" if (spec.mode, spec.scene, spec.practice) == MANUAL_FAILS else "success",
            answers=answers,
        )
        front.run(s, pid, out)
    return s


def test_the_report_reads_every_participant_back(tmp_path: Path) -> None:
    s = run_study(tmp_path)
    done = report(tmp_path)
    out = tmp_path / "report"
    rows = read_rows(out / "trials.csv")
    with (out / "trials.csv").open(newline="") as f:
        assert next(csv.reader(f)) == COLUMNS
    assert len(rows) == 4 * 3 * 2 and all(r["practice"] == "False" for r in rows)  # practice left out
    assert {r["operator"] for r in rows} == {"P01", "P02", "P03", "P04"}
    assert all(r["operator"] == r["participant"] for r in rows)

    summary = json.loads((out / "summary.json").read_text())
    assert summary == json.loads(json.dumps(done["summary"]))
    assert summary["n_trials"] == 24 and summary["baseline"] == "manual" and summary["n_scenes"] == 2
    pooled = summary["groups"]["all"]
    assert pooled["modes"]["manual"]["grasp_success_rate"] == 0.5
    assert pooled["modes"]["bayes"]["grasp_success_rate"] == 1.0
    versus = {c["mode"]: c for c in pooled["comparisons"] if c["reference"] == "manual"}
    assert versus["bayes"]["n_pairs"] == 8  # paired by (scene, participant)
    assert (versus["bayes"]["grasp_success"]["n01"], versus["bayes"]["grasp_success"]["n10"]) == (4, 0)
    assert summary["groups"]["P03"]["n_trials"] == 6

    for name in ("time_to_success_s", "position_error_mm", "survival"):
        assert (out / f"{name}.png").stat().st_size > 1000 and (out / f"{name}.pdf").exists()
    text = (out / "report.md").read_text()
    for heading in (
        "# Session study",
        "## Participants",
        "## Performance per participant",
        "## Questionnaires",
    ):
        assert heading in text
    assert "## Evaluation against manual (trial level" in text and "### Operator: P01" in text
    assert "| P01 | " + ", ".join(s.participant("P01").order) + " | 9 / 9 | 5 / 5 | complete |" in text


def test_the_questionnaire_statistics_are_scipys(tmp_path: Path) -> None:
    s = run_study(tmp_path)
    q = report(tmp_path)["questionnaires"]
    stored = json.loads((tmp_path / "report" / "questionnaires.json").read_text())
    assert stored["per_block"] == json.loads(json.dumps(q["per_block"]))
    ids = ["P01", "P02", "P03", "P04"]
    raw = np.array([[np.mean([tlx_value(p, m, i) for i in range(6)]) for m in MODES] for p in ids])
    tlx = q["per_block"]["raw_tlx"]
    for j, m in enumerate(MODES):
        assert tlx["modes"][m]["mean"] == pytest.approx(raw[:, j].mean())
        assert tlx["modes"][m]["sd"] == pytest.approx(raw[:, j].std(ddof=1))
        assert tlx["modes"][m]["n"] == 4
    f = sps.friedmanchisquare(*raw.T)
    assert tlx["friedman"]["statistic"] == pytest.approx(f.statistic) and tlx["friedman"]["df"] == 2
    assert tlx["friedman"]["p"] == pytest.approx(f.pvalue)
    pairs = list(itertools.combinations(range(3), 2))
    p_raw = []
    for pair, (a, b) in zip(tlx["pairwise"], pairs, strict=True):
        assert pair["difference"] == f"{MODES[b]} minus {MODES[a]}"
        d = raw[:, b] - raw[:, a]
        expected = 1.0 if not np.any(d) else sps.wilcoxon(d, zero_method="zsplit").pvalue
        assert pair["p"] == pytest.approx(expected) and pair["median_difference"] == pytest.approx(
            np.median(d)
        )
        p_raw.append(pair["p"])
    # Holm by hand: the i-th smallest of m p-values times (m - i + 1), monotone, capped at 1
    order = np.argsort(p_raw)
    by_hand = np.empty(3)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (3 - rank) * p_raw[i]))
        by_hand[i] = running
    assert [pair["p_holm"] for pair in tlx["pairwise"]] == pytest.approx(by_hand)
    # Each subscale too: mental demand = base + 3 p, its own Friedman
    mental = np.array([[tlx_value(p, m, 0) for m in MODES] for p in ids], dtype=float)
    assert q["per_block"]["tlx_mental"]["friedman"]["p"] == pytest.approx(
        sps.friedmanchisquare(*mental.T).pvalue
    )

    assert q["sus_end"]["mean"] == pytest.approx(62.5) and q["sus_end"]["sd"] == pytest.approx(25.0)
    labels = {p: {b.label: b.mode for b in s.participant(p).blocks} for p in ids}
    preferred = [labels[p][PREFERRED_LABEL[p]] for p in ids]
    assert q["preference"]["by_mode"] == {m: preferred.count(m) for m in MODES}
    assert q["preference"]["by_block_position"] == {"A": 2, "B": 1, "C": 1}

    with (tmp_path / "report" / "questionnaires.csv").open(newline="") as f:
        answers = list(csv.DictReader(f))
    assert len(answers) == 4 * (3 * (6 + 1) + (10 + 1) + 1)  # every item and every score
    mental_row = next(
        r for r in answers if r["participant"] == "P03" and r["item"] == "mental" and r["block"] == "2"
    )
    assert int(mental_row["value"]) == tlx_value("P03", mental_row["mode"], 0)

    perf = report(tmp_path)["performance"]["grasp_success_rate"]
    assert perf["modes"]["manual"]["mean"] == 0.5 and perf["modes"]["bayes"]["mean"] == 1.0
    assert perf["values"]["P02"] == {"manual": 0.5, "bayes": 1.0, "greedy": 1.0}


def test_compare_modes_uses_complete_cases_and_no_friedman_for_two_modes() -> None:
    values = {
        "P01": {"a": 1.0, "b": 3.0},
        "P02": {"a": 2.0, "b": 5.0},
        "P03": {"a": 4.0},
        "P04": {"a": 1.5, "b": 4.0},
    }
    r = analysis.compare_modes(values, ["a", "b"])
    assert r["friedman"] is None and r["n_complete"] == 3
    assert r["modes"]["a"]["n"] == 4 and r["modes"]["b"]["n"] == 3  # described over all who have it
    assert r["pairwise"][0]["n"] == 3 and r["pairwise"][0]["median_difference"] == pytest.approx(2.5)
    assert r["pairwise"][0]["p"] == pytest.approx(sps.wilcoxon([2.0, 3.0, 2.5]).pvalue)
    same = analysis.compare_modes({p: dict.fromkeys("xyz", 2.0) for p in ("P1", "P2")}, list("xyz"))
    assert same["friedman"]["p"] == 1.0 and all(q["p"] == 1.0 for q in same["pairwise"])
    assert analysis.describe([math.nan])["mean"] is None
    assert list(holm([0.01, 0.04, 0.03])) == pytest.approx([0.03, 0.06, 0.06])


def test_report_refuses_folders_without_data(tmp_path: Path) -> None:
    s = study_schedule()
    s.save(tmp_path / "schedule.json")
    with pytest.raises(InvalidArgumentError, match="no participant's session yet"):
        report(tmp_path)
    # Only practice so far, then a baseline not yet run.
    FakeFrontEnd(lambda spec: "stop" if not spec.practice else "success").run(s, "P01", tmp_path)
    with pytest.raises(InvalidArgumentError, match="no measured trial yet"):
        report(tmp_path)
    order = s.participant("P02").order
    assert order[0] != "manual"
    FakeFrontEnd(lambda spec: "stop" if spec.block > 1 else "success").run(s, "P02", tmp_path)
    with pytest.raises(InvalidArgumentError, match="no measured trial in the baseline mode 'manual'"):
        report(tmp_path)
    # A participant folder of another plan is refused, naming it.
    other = plan_schedule(4, MODES, 3, 11, resolve=lambda seed: (seed, base_log().target_object))
    FakeFrontEnd(lambda spec: "stop").run(other, "P03", tmp_path / "elsewhere")
    (tmp_path / "elsewhere" / "P03").rename(tmp_path / "P03")
    with pytest.raises(StudyFileError, match="P03's session of another plan"):
        report(tmp_path)


def test_the_command_plans_runs_and_reports(tmp_path: Path, monkeypatch, capsys) -> None:
    target = base_log().target_object
    monkeypatch.setattr(schedule_module, "setup_resolver", lambda world, n: lambda seed: (seed, target))
    study = tmp_path / "study"
    args = ["session", "plan", "--participants", "2", "--modes", "manual", "bayes", "--trials-per-block", "2"]
    assert main([*args, "--seed", "1", "--practice-trials", "1", "--quiet", "--out", str(study)]) == 0
    assert "P01: manual, bayes" in capsys.readouterr().out
    assert main([*args, "--seed", "1", "--quiet", "--out", str(study)]) == 2  # a plan is never replaced
    assert "is never replaced" in capsys.readouterr().err

    calls = []

    def run_in_viewer(schedule: Schedule, participant: str, study_dir: Path, *, answers: str, video: bool):
        calls.append((participant, answers, video))
        front = FakeFrontEnd()
        front.participant = participant
        return run_participant(schedule, participant, study_dir, front.run_trial, front.ask, front.show)

    for pid, extra in (("P01", []), ("P02", ["--no-video"])):
        argv = ["session", "run", "--participant", pid, "--out", str(study), "--answers", "terminal", *extra]
        code = main(argv, run_in_viewer=run_in_viewer)
        assert code == 0
    assert calls == [("P01", "terminal", True), ("P02", "terminal", False)]
    assert "P02: complete (6/6 trials, 4/4 questionnaires)" in capsys.readouterr().out
    assert (
        main(["session", "run", "--participant", "P03", "--out", str(study)], run_in_viewer=run_in_viewer)
        == 2
    )
    err = capsys.readouterr().err
    assert err == "mjassist session run: error: unknown participant 'P03'; the schedule has P01..P02\n"
    assert main(["session", "run", "--participant", "Alice", "--out", str(study)]) == 2
    assert "is not a participant ID" in capsys.readouterr().err

    assert main(["session", "report", str(study), "--out", str(tmp_path / "paper")]) == 0
    assert (tmp_path / "paper" / "questionnaires.json").exists() and (
        tmp_path / "paper" / "report.md"
    ).exists()
    assert "8 measured trials of 2 participants on 2 scenes" in capsys.readouterr().out
    assert main(["session", "report", str(tmp_path / "nothing")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
