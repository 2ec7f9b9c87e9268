"""The study's outputs from its rows: ``summary.json``, box plots like the paper's figures 5 and 6
(``accuracy.png``: position error, ``time.png``: execution time) and a printable table.

Error and time are summarised over successful trials (a failed grasp has no execution time, and
its error says more about the failure than about accuracy); the success rate counts them all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import combinations
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mjassist.outputs import atomic_path, write_json
from mjassist.provenance import row_versions, versions

if TYPE_CHECKING:
    from mjassist.experiment.study import StudyConfig


def _stats(values: list[float]) -> dict[str, float]:
    v = np.array([x for x in values if math.isfinite(x)])
    if len(v) == 0:
        return {"mean": math.nan, "sd": math.nan, "median": math.nan}
    return {
        "mean": float(v.mean()),
        "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
        "median": float(np.median(v)),
    }


def summarise(config: StudyConfig, rows: list[dict[str, str]]) -> dict[str, object]:
    per_mode: dict[str, object] = {}
    for mode in config.modes:
        mine = [r for r in rows if r["mode"] == mode]
        ok = [r for r in mine if r["success"] == "True"]
        per_mode[mode] = {
            "n": len(mine),
            "success_rate": len(ok) / len(mine) if mine else math.nan,
            "position_error_mm": _stats([float(r["position_error_mm"]) for r in ok]),
            "orientation_error_deg": _stats([float(r["orientation_error_deg"]) for r in ok]),
            "execution_time_s": _stats([float(r["execution_time_s"]) for r in ok]),
            "correct_intent_fraction": _stats([float(r["correct_intent_fraction"]) for r in mine]),
            "intent_switches": _stats([float(r["intent_switches"]) for r in mine]),
        }
    return {
        "config": config.as_dict(),
        "versions": versions(),
        "row_versions": row_versions(rows),  # more than one: rows from a mixed cluster
        "modes": per_mode,
        "paired_tests": paired_tests(rows, config.modes),
    }


def _box(path: Path, config: StudyConfig, rows: list[dict[str, str]], column: str, label: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = [
        [
            float(r[column])
            for r in rows
            if r["mode"] == m and r["success"] == "True" and math.isfinite(float(r[column]))
        ]
        for m in config.modes
    ]
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(config.modes), 3.6), dpi=120)
    ax.boxplot([d if d else [math.nan] for d in data], tick_labels=list(config.modes))
    ax.set_ylabel(label)
    ax.set_title(f"{label} per mode ({config.participants} participants x {config.trials} trials, successes)")
    ax.title.set_fontsize(9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp)
    plt.close(fig)


def write_report(config: StudyConfig, rows: list[dict[str, str]], out: Path) -> dict[str, object]:
    """Write ``summary.json`` (strict JSON: ``null`` for NaN), ``accuracy.png`` and ``time.png``
    into ``out``, each atomically; return the summary."""
    summary = summarise(config, rows)
    write_json(out / "summary.json", summary)
    _box(out / "accuracy.png", config, rows, "position_error_mm", "position error (mm)")
    _box(out / "time.png", config, rows, "execution_time_s", "execution time (s)")
    return summary


def format_table(summary: dict[str, object]) -> str:
    """One line per mode: n, success rate, error and time (mean +- sd, median)."""
    lines = [
        f"{'mode':<8} {'n':>4} {'success':>8} {'error mm (mean±sd, median)':>30} "
        f"{'time s (mean±sd, median)':>28}"
    ]
    for mode, s in summary["modes"].items():  # type: ignore[attr-defined]
        e, t = s["position_error_mm"], s["execution_time_s"]
        lines.append(
            f"{mode:<8} {s['n']:>4} {100 * s['success_rate']:>7.0f}% "
            f"{e['mean']:>12.1f} ± {e['sd']:<5.1f} {e['median']:>8.1f}  "
            f"{t['mean']:>10.2f} ± {t['sd']:<5.2f} {t['median']:>8.2f}"
        )
    for test in summary["paired_tests"]:  # type: ignore[attr-defined]
        if "wilcoxon_p" in test:
            lines.append(
                f"  {test['a']} minus {test['b']} {test['metric']}: mean {test['mean_difference']:+.2f} "
                f"over {test['n_pairs']} pairs, Wilcoxon p = {test['wilcoxon_p']:.3g}"
            )
    return "\n".join(lines)


def paired_tests(rows: list[dict[str, str]], modes: Sequence[str]) -> list[dict[str, object]]:
    """Wilcoxon signed-rank and paired t tests of error and time between every pair of modes,
    over the (participant, trial) pairs where both succeeded. ``mean_difference`` is a minus b
    (``difference`` says so in words)."""
    from scipy import stats

    by = {(r["participant"], r["trial"], r["mode"]): r for r in rows}
    keys = sorted({(r["participant"], r["trial"]) for r in rows})
    out = []
    for a, b in combinations(modes, 2):
        for column in ("position_error_mm", "execution_time_s"):
            pairs = [
                (float(by[(*k, a)][column]), float(by[(*k, b)][column]))
                for k in keys
                if (*k, a) in by
                and (*k, b) in by
                and by[(*k, a)]["success"] == "True"
                and by[(*k, b)]["success"] == "True"
            ]
            entry: dict[str, object] = {
                "a": a,
                "b": b,
                "metric": column,
                "difference": f"{a} minus {b}",
                "n_pairs": len(pairs),
            }
            if len(pairs) >= 3:
                x, y = np.array(pairs).T
                entry["mean_difference"] = float(np.mean(x - y))
                entry["wilcoxon_p"] = float(stats.wilcoxon(x, y).pvalue) if np.any(x != y) else 1.0
                entry["ttest_rel_p"] = float(stats.ttest_rel(x, y).pvalue) if np.std(x - y) > 0 else 1.0
            out.append(entry)
    return out
