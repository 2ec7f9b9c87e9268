"""An evaluation's ``report.md``: its summary (``eval_summary``) as Markdown tables per operator
and pooled, with the tests, their Holm-adjusted p-values and a note on how to read them."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mjassist.errors import InvalidArgumentError
from mjassist.experiment.eval_summary import FORMAT, POOLED, shown_groups
from mjassist.experiment.outcomes import OUTCOMES
from mjassist.outputs import atomic_path, check_out_dir

__all__ = ["number", "stars", "write_report"]


def number(v: object, fmt: str, scale: float = 1.0) -> str:
    """``v`` (times ``scale``) formatted with ``fmt``; "-" for an undefined value (None)."""
    return "-" if v is None else format(float(v) * scale, fmt)  # type: ignore[arg-type]


def _p(t: Mapping[str, Any] | None) -> str:
    if t is None:
        return "-"
    return f"{number(t['p'], '.3g')} ({number(t.get('p_holm'), '.3g')}){stars(t.get('p_holm'))}"


def stars(p: float | None) -> str:
    """Significance marks of a p-value: * < 0.05, ** < 0.01, *** < 0.001."""
    if p is None:
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else ""


def _delta(t: Mapping[str, Any] | None, fmt: str) -> str:
    if t is None or t["median_difference"] is None:
        return "-"
    ci = f" [{number(t['ci_low'], fmt)}, {number(t['ci_high'], fmt)}]"
    return f"{number(t['median_difference'], '+' + fmt)}{ci}"


# The per-mode table of report.md: column title, summary key, format.
MODE_COLUMNS = (
    ("grasp", "grasp_success_rate", ".0%"),
    ("object", "object_success_rate", ".0%"),
    ("lenient", "lenient_success_rate", ".0%"),
    ("time s", "median_time_to_success_s", ".2f"),
    ("success time s", "median_success_time_s", ".2f"),
    ("pos err mm", "median_position_error_mm", ".1f"),
    ("ori err °", "median_orientation_error_deg", ".1f"),
    ("keys", "mean_key_presses", ".1f"),
    ("effort m", "mean_input_effort_m", ".3f"),
    ("switches", "mean_intent_switches", ".2f"),
    ("displ mm", "mean_max_displacement_mm", ".1f"),
)


def _group_md(name: str, g: Mapping[str, Any]) -> list[str]:
    title = "Pooled (all operators)" if name == POOLED else f"Operator: {name}"
    lines = [f"## {title}", "", f"{g['n_trials']} trials on {g['n_scenes']} scenes.", ""]
    lines += [
        "| mode | n | " + " | ".join(title for title, _, _ in MODE_COLUMNS) + " |",
        "|---|---:|" + "---:|" * len(MODE_COLUMNS),
    ]
    for mode, s in g["modes"].items():
        cells = " | ".join(number(s[key], fmt) for _, key, fmt in MODE_COLUMNS)
        lines.append(f"| {mode} | {s['n']} | {cells} |")
    lines += _outcomes_md(g["modes"])
    if not g["comparisons"]:
        return [*lines, ""]
    lines += [
        "",
        "| difference | pairs | grasp Δ (n01/n10) | p (Holm) | time Δ s [95 % CI] | ratio | p (Holm) | "
        "pos err Δ mm [95 % CI] (pairs) | p (Holm) | keys Δ [95 % CI] | p (Holm) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in g["comparisons"]:
        s, t = c["grasp_success"], c.get("time_to_success_s")
        e, k = c.get("position_error_mm"), c.get("key_presses")
        lines.append(
            f"| {c['difference']} | {c['n_pairs']} | {number(s['rate_difference'], '+.0f', 100)} pts "
            f"({s['n01']}/{s['n10']}) | {_p(s)} | {_delta(t, '.2f')} | "
            f"{number(t and t.get('ratio_of_medians'), '.2f')}x | {_p(t)} | "
            f"{_delta(e, '.1f')} ({e['n_pairs'] if e else 0}) | {_p(e)} | {_delta(k, '.1f')} | {_p(k)} |"
        )
    return [*lines, ""]


def _outcomes_md(modes: Mapping[str, Any]) -> list[str]:
    """Where each mode's trials ended (``outcomes``), as counts; nothing for older summaries."""
    counted = {m: s["outcomes"] for m, s in modes.items() if s.get("outcomes")}
    if not counted:
        return []
    lines = [
        "",
        "Where the trials ended (counts; see *How to read*):",
        "",
        "| mode | " + " | ".join(k.replace("_", " ") for k in OUTCOMES) + " |",
        "|---|" + "---:|" * len(OUTCOMES),
    ]
    for mode, c in counted.items():
        lines.append(f"| {mode} | " + " | ".join(str(c.get(k, 0)) for k in OUTCOMES) + " |")
    return lines


HOW_TO_READ = """\
**How to read.** Rates are over all trials of a mode. *time s* is the median time to success with
failures counted at the timeout; *success time s* is over grasp successes only; errors are medians
over trials that closed. Each difference row is *mode minus reference*, over the pairs (same scene,
same operator) both modes ran: Δ is the median paired difference with its bootstrap 95 % CI, *ratio*
the mode's median time over the reference's, *grasp Δ* the difference in success rate in points with
the discordant pairs n01 (reference failed, mode succeeded) / n10. p is McNemar's exact test for
success and the Wilcoxon signed-rank test otherwise; (Holm) is adjusted over every test of the
group; * < 0.05, ** < 0.01, *** < 0.001 after Holm. Negative Δ time, error and keys favour the mode.
Each trial ends in one outcome, checked in this order: *grasp* (a grasp success), *no close* (the
fingers never closed), *disturbed* (another object moved over 10 mm or 10° before the close), *not
held* (the target was not lifted and held 1 s), *off position* (held, the close over 1 cm from the
intended grasp), *off tilt* (held within 1 cm of the intended grasp, over 15° from its orientation:
the intended place in another orientation, which position-only input cannot ask for).
"""


def write_report(summary: Mapping[str, Any], out_dir: str | Path) -> Path:
    """Write ``report.md`` (Markdown tables per operator and pooled) into ``out_dir``,
    atomically; return its path."""
    if not isinstance(summary, Mapping) or summary.get("kind") != FORMAT:
        raise InvalidArgumentError(f"summary must be the dict summarize() returns (kind {FORMAT!r})")
    out = check_out_dir(out_dir)
    splits = ", ".join(
        f"{k} ({v['trials']} trials, {v['scenes']} scenes"
        + (f", seeds {v['seed_range'][0]}-{v['seed_range'][1]})" if v["seed_range"] else ")")
        for k, v in summary["splits"].items()
    )
    ver = summary["versions"]
    lines = [
        f"# Evaluation against {summary['baseline']}",
        "",
        f"- split: {splits}",
        f"- scenes: {summary['n_scenes']}, trials: {summary['n_trials']}, operators: "
        f"{', '.join(summary['operators'])}, modes: {', '.join(summary['modes'])}",
        f"- timeout: {', '.join(f'{t:g} s' for t in summary['timeout_s']) or 'unknown'}; bootstrap seed "
        f"{summary['bootstrap_seed']}; mjassist {ver.get('mjassist')}, mujoco {ver.get('mujoco')}, "
        f"scipy {ver.get('scipy')}",
        f"- Holm correction: {summary['methods']['holm']}",
        "",
        HOW_TO_READ,
    ]
    for name, g in shown_groups(summary).items():
        lines += _group_md(name, g)
    if summary.get("place"):  # a pick-and-place evaluation: the tables above are its grasps'
        from mjassist.experiment.place_summary import place_tables_md

        lines += place_tables_md(summary["place"])
    path = out / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines))
    return path
