"""A sweep's outputs: a summary per point (``summary.json``, ``points.csv``, ``report.md``) and plots
of grasp success and time to success against each swept parameter, with 95 % intervals.

Per point, operator (and pooled over operators, ``all``) and mode: the grasp success rate with
its Wilson score interval (``scipy.stats.binomtest``), and the median time to success (failures
count at their timeout, as in the evaluation) with a percentile-bootstrap interval
(``scipy.stats.bootstrap``, seeded per point, group and mode).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mjassist.experiment import stats
from mjassist.experiment.eval_summary import POOLED, mode_stats, parse_rows
from mjassist.names import SWEEP_PARAMETERS
from mjassist.outputs import atomic_path, strict, write_json
from mjassist.provenance import row_versions, versions

if TYPE_CHECKING:
    from mjassist.experiment.sweep import SweepConfig

FORMAT = "mjassist-sweep-summary"
CONFIDENCE = 0.95
N_RESAMPLES = 2000
METHODS = {
    "grasp_success_ci95": "Wilson score interval (scipy.stats.binomtest(...).proportion_ci)",
    "time_to_success_ci95": f"percentile bootstrap of the median, {N_RESAMPLES} resamples (scipy.stats."
    "bootstrap), seeded by (setting, group, mode); failures count at their timeout",
}
POINT_COLUMNS = [
    "setting",
    "group",
    "mode",
    "n",
    "grasp_successes",
    "grasp_success_rate",
    "grasp_success_ci_low",
    "grasp_success_ci_high",
    "median_time_to_success_s",
    "time_ci_low_s",
    "time_ci_high_s",
    "lenient_success_rate",
    "median_position_error_mm",
]


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of ``successes`` out of ``n`` (NaNs for n = 0)."""
    if n == 0:
        return math.nan, math.nan
    from scipy.stats import binomtest

    ci = binomtest(successes, n).proportion_ci(confidence_level=CONFIDENCE, method="wilson")
    return float(ci.low), float(ci.high)


def _cell(table: Mapping[str, np.ndarray], idx: np.ndarray, rng: np.random.Generator) -> dict[str, Any]:
    base = mode_stats(table, idx)
    ok = int(table["grasp_success"][idx].sum())
    lo, hi = wilson(ok, len(idx))
    _, t_lo, t_hi = stats.median_ci(
        table["time_to_success_s"][idx], rng, confidence_level=CONFIDENCE, n_resamples=N_RESAMPLES
    )
    return {
        "n": len(idx),
        "grasp_successes": ok,
        "grasp_success_rate": base["grasp_success_rate"],
        "grasp_success_ci95": [lo, hi],
        "median_time_to_success_s": base["median_time_to_success_s"],
        "time_to_success_ci95": [t_lo, t_hi],
        "lenient_success_rate": base["lenient_success_rate"],
        "median_position_error_mm": base["median_position_error_mm"],
    }


def summarize(config: SweepConfig, rows: Sequence[Mapping[str, str]], *, seed: int = 0) -> dict[str, Any]:
    """The sweep's summary (strict JSON): per point, its ``values`` and for each operator and
    pooled (``all``) and each mode the cell statistics above; points with no rows yet (an
    interrupted sweep) are listed with empty groups."""
    by_point: dict[int, list[Mapping[str, str]]] = {}
    for r in rows:
        by_point.setdefault(int(r["setting"]), []).append(r)
    points = []
    for s, values in enumerate(config.settings):
        mine = by_point.get(s, [])
        groups: dict[str, dict[str, Any]] = {}
        if mine:
            table = parse_rows(mine)
            everything = np.arange(len(mine))
            names = [*config.operators, POOLED]
            for g, name in enumerate(names):
                in_group = everything if name == POOLED else everything[table["operator"] == name]
                cells = {}
                for m, mode in enumerate(config.modes):
                    idx = in_group[table["mode"][in_group] == mode]
                    if len(idx):
                        cells[mode] = _cell(table, idx, np.random.default_rng([seed, s, g, m]))
                if cells:
                    groups[name] = cells
        points.append({"setting": s, "values": values, "n_trials": len(mine), "groups": groups})
    summary = {
        "kind": FORMAT,
        "split": config.split,
        "scenes": config.scenes,
        "design": "grid" if config.samples is None else "random",
        "parameters": [a.name for a in config.axes],
        "n_points": len(config.settings),
        "n_trials": len(rows),
        "bootstrap_seed": seed,
        "methods": METHODS,
        "config": config.as_dict(),
        "points": points,
        "versions": versions(),
        "row_versions": row_versions(rows),  # more than one: rows from a mixed cluster
    }
    return strict(summary)  # type: ignore[no-any-return]


def _point_rows(summary: Mapping[str, Any]) -> list[dict[str, object]]:
    out = []
    for p in summary["points"]:
        for group, cells in p["groups"].items():
            for mode, c in cells.items():
                out.append(
                    {
                        "setting": p["setting"],
                        **p["values"],
                        "group": group,
                        "mode": mode,
                        "n": c["n"],
                        "grasp_successes": c["grasp_successes"],
                        "grasp_success_rate": c["grasp_success_rate"],
                        "grasp_success_ci_low": c["grasp_success_ci95"][0],
                        "grasp_success_ci_high": c["grasp_success_ci95"][1],
                        "median_time_to_success_s": c["median_time_to_success_s"],
                        "time_ci_low_s": c["time_to_success_ci95"][0],
                        "time_ci_high_s": c["time_to_success_ci95"][1],
                        "lenient_success_rate": c["lenient_success_rate"],
                        "median_position_error_mm": c["median_position_error_mm"],
                    }
                )
    return out


def write_points(summary: Mapping[str, Any], path: Path, parameters: Sequence[str]) -> Path:
    """``points.csv``: one row per point, group and mode (empty fields for undefined numbers)."""
    columns = [POINT_COLUMNS[0], *parameters, *POINT_COLUMNS[1:]]
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in _point_rows(summary):
            writer.writerow({k: "" if row[k] is None else row[k] for k in columns})
    return path


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.0f}"


def _s(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def write_report(summary: Mapping[str, Any], path: Path) -> Path:
    """``report.md``: the design, then a table of every point pooled over operators."""
    swept = summary["parameters"]
    split = "held-out test" if summary["split"] == "test" else "development"
    lines = [
        "# Sweep",
        "",
        f"{summary['n_points']} points ({summary['design']} design over {', '.join(swept)}), "
        f"each on the same {summary['scenes']} {split} scenes; {summary['n_trials']} trials. "
        "Grasp success with its 95 % Wilson interval; median time to success (failures at the "
        "timeout) with its 95 % bootstrap interval.",
    ]
    if summary["split"] == "test":
        lines += ["", "On held-out scenes this reports sensitivity: choose settings on `--split dev`."]
    if len(summary["row_versions"]) > 1:
        lines += ["", f"**Rows come from {len(summary['row_versions'])} version sets** (a mixed cluster)."]
    header = ["point", *swept, "mode", "n", "grasp success %", "95 % CI", "median time s", "95 % CI"]
    lines += ["", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for p in summary["points"]:
        for mode, c in p["groups"].get(POOLED, {}).items():
            lo, hi = c["grasp_success_ci95"]
            t_lo, t_hi = c["time_to_success_ci95"]
            cells = [
                str(p["setting"]),
                *(f"{p['values'][k]:.4g}" for k in swept),
                mode,
                str(c["n"]),
                _pct(c["grasp_success_rate"]),
                f"{_pct(lo)} to {_pct(hi)}",
                _s(c["median_time_to_success_s"]),
                f"{_s(t_lo)} to {_s(t_hi)}",
            ]
            lines.append("| " + " | ".join(cells) + " |")
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path


MAX_LINES = 6  # beyond this many combinations of the other parameters, points are not joined


def _series(summary: Mapping[str, Any], name: str, mode: str) -> list[tuple[str, list[tuple[float, Any]]]]:
    """A grid's points of ``mode`` by the values of the other swept parameters (each a line
    against ``name``), or all points as one unjoined series (a random design, or too many)."""
    others = [k for k in summary["parameters"] if k != name]
    pts = [p for p in summary["points"] if mode in p["groups"].get(POOLED, {})]
    groups: dict[tuple[float, ...], list[tuple[float, Any]]] = {}
    for p in pts:
        key = tuple(p["values"][k] for k in others)
        groups.setdefault(key, []).append((p["values"][name], p["groups"][POOLED][mode]))
    if summary["design"] != "grid" or not others or len(groups) > MAX_LINES:
        return [("", [(p["values"][name], p["groups"][POOLED][mode]) for p in pts])]
    return [
        (", ".join(f"{k}={v:.3g}" for k, v in zip(others, key, strict=True)), sorted(g, key=lambda t: t[0]))
        for key, g in groups.items()
    ]


def plot(summary: Mapping[str, Any], out: Path) -> list[Path]:
    """``sweep_<parameter>.png/.pdf`` for each swept parameter: grasp success and median time to
    success of every point against the parameter, pooled over operators, one colour per mode (a
    grid's points joined along the parameter, one line style per value of the others), with the
    95 % intervals as error bars."""
    from mjassist.experiment.eval_plots import caption, panels, save_figure

    paths = []
    modes = list(summary["config"]["modes"])
    styles = ("-", "--", ":", "-.", (0, (5, 1)), (0, (1, 3)))
    for name in summary["parameters"]:
        fig, (ax_ok, ax_t) = panels(2, 4.2, 3.6)
        xs = sorted({p["values"][name] for p in summary["points"]})
        span = (xs[-1] - xs[0]) if len(xs) > 1 else 1.0
        all_series = [
            (m, mode, j, *ser)
            for m, mode in enumerate(modes)
            for j, ser in enumerate(_series(summary, name, mode))
        ]
        for n, (m, mode, j, label, pts) in enumerate(all_series):
            if not pts:
                continue
            shift = (n - (len(all_series) - 1) / 2) * 0.012 * span  # side by side at one value
            x = np.array([v for v, _ in pts]) + shift
            style = styles[j % len(styles)] if summary["design"] == "grid" else "none"
            for ax, key, ci, scale in (
                (ax_ok, "grasp_success_rate", "grasp_success_ci95", 100.0),
                (ax_t, "median_time_to_success_s", "time_to_success_ci95", 1.0),
            ):
                y = np.array([np.nan if c[key] is None else c[key] * scale for _, c in pts])
                lo = np.array([np.nan if c[ci][0] is None else c[ci][0] * scale for _, c in pts])
                hi = np.array([np.nan if c[ci][1] is None else c[ci][1] * scale for _, c in pts])
                err = np.vstack([np.clip(y - lo, 0, None), np.clip(hi - y, 0, None)])
                ax.errorbar(
                    x,
                    y,
                    yerr=err,
                    fmt="o",
                    ms=4,
                    capsize=3,
                    color=f"C{m}",
                    linestyle=style,
                    lw=1,
                    label=f"{mode}, {label}" if label else mode,
                )
        unit = SWEEP_PARAMETERS[name][3]
        label = f"{name} ({unit})" if unit else name
        ax_ok.set(xlabel=label, ylabel="grasp success (%)", ylim=(-2, 102))
        ax_t.set(xlabel=label, ylabel="median time to success (s)")
        ax_t.set_ylim(bottom=0)
        for ax in (ax_ok, ax_t):
            ax.grid(alpha=0.3)
        ax_ok.legend(fontsize=6, loc="lower left")
        split = "held-out test" if summary["split"] == "test" else "development"
        caption(
            fig,
            f"{name}: {summary['n_points']} points, {summary['scenes']} {split} scenes each, pooled over "
            f"{', '.join(summary['config']['operators'])}; bars: 95 % intervals",
        )
        paths += save_figure(fig, out, f"sweep_{name}")
    return paths


def write_outputs(config: SweepConfig, rows: Sequence[Mapping[str, str]], out: Path) -> dict[str, Any]:
    """summary.json, points.csv, report.md and the plots of a sweep's rows, in ``out``."""
    summary = summarize(config, rows)
    write_json(out / "summary.json", summary)
    write_points(summary, out / "points.csv", [a.name for a in config.axes])
    write_report(summary, out / "report.md")
    if rows:
        plot(summary, out)
    return summary
