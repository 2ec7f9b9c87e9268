"""A session study's ``report.md``: the plan, the participants, the participant-level tests of
performance and of the questionnaires, then evaluate's trial tables (headings one level down)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from mjassist.experiment.eval_report import number, stars

if TYPE_CHECKING:
    from mjassist.protocol.report import StudyData

TITLES = {
    "grasp_success_rate": ("grasp success rate", ".2f"),
    "median_time_to_success_s": ("median time to success, s", ".2f"),
    "mean_key_presses": ("key presses (mean)", ".1f"),
    "raw_tlx": ("raw TLX", ".1f"),
    "tlx_mental": ("mental demand", ".1f"),
    "tlx_physical": ("physical demand", ".1f"),
    "tlx_temporal": ("temporal demand", ".1f"),
    "tlx_performance": ("performance (0 perfect)", ".1f"),
    "tlx_effort": ("effort", ".1f"),
    "tlx_frustration": ("frustration", ".1f"),
    "sus": ("SUS score", ".1f"),
}

HOW_TO_READ = """\
**How to read.** The participant is the unit: each cell is the mean ± SD (n participants) of one
value per participant and mode (their questionnaire answer or score; their rate, median or mean
over their measured trials). Friedman's test compares all modes over the participants who have
every mode; each pair is a Wilcoxon signed-rank test, Δ the median paired difference (the later
mode minus the earlier) with the rank-biserial r, p (Holm over the pairs of the measure), * < 0.05,
** < 0.01, *** < 0.001 after Holm. Lower TLX is less workload (its performance scale runs from 0
perfect to 100 failure); higher SUS is more usable. The trial tables further down pair trials
(same scene, same participant) and treat the trials of one participant as independent pairs.
"""


def _cell(d: Mapping[str, Any], fmt: str) -> str:
    if not d["n"]:
        return "-"
    return f"{number(d['mean'], fmt)} ± {number(d['sd'], fmt)} ({d['n']})"


def comparison_tables(results: Mapping[str, Mapping[str, Any]], modes: Sequence[str]) -> list[str]:
    """Two Markdown tables of ``analysis.compare_modes`` results by measure: per mode, then pairs."""
    lines = [
        "| measure | " + " | ".join(modes) + " | Friedman χ² (df), p |",
        "|---|" + "---:|" * (len(modes) + 1),
    ]
    for measure, r in results.items():
        title, fmt = TITLES.get(measure, (measure, ".2f"))
        f = r["friedman"]
        test = "-" if f is None else f"{f['statistic']:.2f} ({f['df']}), {number(f['p'], '.3g')}"
        lines.append(f"| {title} | " + " | ".join(_cell(r["modes"][m], fmt) for m in modes) + f" | {test} |")
    lines += ["", "| measure | difference | n | Δ (median) | r | p (Holm) |", "|---|---|---:|---:|---:|---:|"]
    for measure, r in results.items():
        title, fmt = TITLES.get(measure, (measure, ".2f"))
        for q in r["pairwise"]:
            p = f"{number(q['p'], '.3g')} ({number(q['p_holm'], '.3g')}){stars(q['p_holm'])}"
            lines.append(
                f"| {title} | {q['difference']} | {q['n']} | {number(q['median_difference'], '+' + fmt)} | "
                f"{number(q['rank_biserial'], '+.2f')} | {p} |"
            )
    return [*lines, ""]


def _participants(data: StudyData) -> list[str]:
    lines = [
        "| participant | order (A, B, ...) | trials (practice included) | questionnaires | status |",
        "|---|---|---:|---:|---|",
    ]
    for pid, s in data.progress.items():
        order = ", ".join(data.schedule.participant(pid).order)
        status = "complete" if s.completed else f"next: {s.next_step}"
        lines.append(
            f"| {pid} | {order} | {s.trials_done} / {s.trials_total} | "
            f"{s.questionnaires_done} / {s.questionnaires_total} | {status} |"
        )
    return [*lines, ""]


def session_markdown(
    data: StudyData, questionnaires: Mapping[str, Any], performance: Mapping[str, Any], trials_md: str
) -> str:
    """The whole report.md; ``trials_md`` is evaluate's report of the measured trials."""
    s, c = data.schedule, data.schedule.config
    modes = list(c.modes)
    full = -(-c.participants // c.latin_rows) * c.latin_rows  # the next multiple of the rows
    balance = "a multiple: every order equally often" if c.balanced else f"not a multiple: balanced at {full}"
    lines = [
        "# Session study",
        "",
        f"- plan: {c.participants} participants ({len(data.progress)} with data), modes {', '.join(modes)} "
        f"(baseline {c.baseline}), {c.world} world; {c.trials_per_block} held-out scenes per block "
        f"(evaluate's test scenes 0-{c.trials_per_block - 1}), {c.practice_trials} practice "
        f"trial{'' if c.practice_trials == 1 else 's'} per block "
        f"on development scenes, timeout {c.timeout_s:g} s; plan seed {c.seed}, sha256 {s.sha256[:12]}",
        f"- counterbalancing: a Williams Latin square of {c.latin_rows} rows; {c.participants} participants "
        f"is {balance}",
        f"- measured trials: {len(data.rows)} (practice trials left out: {data.practice_rows}); SUS "
        + ("after every block" if c.sus_per_block else "once at the end"),
        "",
        "## Participants",
        "",
        *_participants(data),
        HOW_TO_READ,
        "## Performance per participant",
        "",
        *comparison_tables({k: v for k, v in performance.items() if k != "methods"}, modes),
        "## Questionnaires",
        "",
        *comparison_tables(questionnaires["per_block"], modes),
    ]
    end = questionnaires["sus_end"]
    if end is not None:
        lines += [
            f"SUS at the end of the session (all blocks): {_cell(end, '.1f')}, median "
            f"{number(end['median'], '.1f')}.",
            "",
        ]
    pref = questionnaires["preference"]
    lines += [f"Preferred mode ({pref['n']} participants): "
              + ", ".join(f"{m} {n}" for m, n in pref["by_mode"].items())
              + "; by block position: "
              + (", ".join(f"{k} {v}" for k, v in sorted(pref["by_block_position"].items())) or "-")
              + ".", ""]  # fmt: skip
    # evaluate's report, one level down under a title that says what its groups are here
    title, _, rest = trials_md.partition("\n")
    demoted = [f"#{title} (trial level: evaluate's tables, per participant and pooled)"]
    demoted += ["#" + line if line.startswith("#") else line for line in rest.splitlines()]
    return "\n".join([*lines, *demoted, ""])
