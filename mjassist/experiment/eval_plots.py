"""An evaluation's plots: box plots of time to success and position error per mode and operator
(n, success rate and significance marks against the baseline) and survival curves of time to
success; each as PDF and PNG."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError
from mjassist.experiment import stats
from mjassist.experiment.eval_report import number, stars
from mjassist.experiment.eval_summary import FORMAT, POOLED, parse_rows, shown_groups
from mjassist.outputs import atomic_path, check_out_dir

__all__ = ["caption", "panels", "plot", "save_figure"]


def _versus(g: Mapping[str, Any], mode: str, baseline: str) -> dict[str, Any] | None:
    for c in g["comparisons"]:
        if c["mode"] == mode and c["reference"] == baseline:
            return c  # type: ignore[no-any-return]
    return None


def save_figure(fig: Any, out: Path, stem: str) -> list[Path]:
    paths = []
    for ext in ("pdf", "png"):
        path = out / f"{stem}.{ext}"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=ext, dpi=130)
        paths.append(path)
    return paths


def caption(fig: Any, text: str) -> None:
    """``text`` as the figure's title, wrapped to its width (about 15 characters an inch at 8 pt)."""
    fig.suptitle(textwrap.fill(text, width=int(15 * fig.get_figwidth())), fontsize=8)


def panels(n: int, width: float, height: float) -> tuple[Any, list[Any]]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(width * n, 6.0), height), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    return fig, list(axes)


def _mark(ax: Any, x: float, y: float, test: Mapping[str, Any] | None, baseline: str, text: str = "") -> None:
    """``text`` and the test's Holm marks at (x, y) in data units; red when the mode is worse."""
    marks = stars(test["p_holm"]) if test else ""
    worse = bool(marks) and test is not None and test["favours"] == baseline
    if text or marks:
        ax.text(
            x, y, text + marks, ha="center", va="center", fontsize=7, color="tab:red" if worse else "black"
        )


def _boxes(
    table: dict[str, np.ndarray], summary: Mapping[str, Any], out: Path, column: str, label: str
) -> list[Path]:
    groups, modes, baseline = shown_groups(summary), summary["modes"], summary["baseline"]
    fig, axes = panels(len(groups), 0.9 + 0.75 * len(modes), 3.6)
    timeout = max(summary["timeout_s"], default=None)
    for ax, (name, g) in zip(axes, groups.items(), strict=True):
        mine = np.ones(len(table["mode"]), bool) if name == POOLED else table["operator"] == name
        if column == "position_error_mm" and "closed" in table:
            mine = mine & table["closed"]
        data = [table[column][mine & (table["mode"] == m)] for m in modes]
        data = [v[np.isfinite(v)] for v in data]
        ticks = [f"{m}\nn={g['modes'][m]['n'] if m in g['modes'] else 0}" for m in modes]
        ax.boxplot([d if len(d) else [math.nan] for d in data], tick_labels=ticks, widths=0.6)
        top = max((float(d.max()) for d in data if len(d)), default=1.0) or 1.0
        for i, m in enumerate(modes, start=1):
            c = _versus(g, m, baseline)
            rate = g["modes"][m]["grasp_success_rate"] if m in g["modes"] else None
            _mark(ax, i, -0.07 * top, c["grasp_success"] if c else None, baseline, number(rate, ".0%"))
            _mark(ax, i, 1.07 * top, c.get(column) if c else None, baseline)
        if column == "time_to_success_s" and timeout:
            ax.axhline(timeout, color="0.6", lw=0.8, ls="--")
        ax.axhline(0, color="0.85", lw=0.6)
        ax.set_ylim(-0.13 * top, 1.15 * top)
        ax.set_title("pooled" if name == POOLED else name, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.set_ylabel(label, fontsize=8)
    what = "failures at the timeout, dashed" if column == "time_to_success_s" else "trials that closed"
    caption(
        fig,
        f"{label} per mode ({what}); at the bottom the grasp success rate. Marks vs {baseline}, "
        "Holm-adjusted (* <.05 ** <.01 *** <.001; red: worse): top Wilcoxon on this metric, bottom McNemar",
    )
    return save_figure(fig, out, column)


def _survival(table: dict[str, np.ndarray], summary: Mapping[str, Any], out: Path) -> list[Path]:
    groups, modes = shown_groups(summary), summary["modes"]
    fig, axes = panels(len(groups), 3.4, 3.2)
    colours = {m: f"C{i % 10}" for i, m in enumerate(modes)}
    times = table["time_to_success_s"]
    limit = table.get("timeout_s")
    if limit is None or not np.all(np.isfinite(limit)):
        limit = np.full(len(times), float(np.nanmax(times)) if np.isfinite(times).any() else 1.0)
    for ax, name in zip(axes, groups, strict=True):
        mine = np.ones(len(times), bool) if name == POOLED else table["operator"] == name
        for m in modes:
            sel = mine & (table["mode"] == m)
            if not sel.any():
                continue
            t = np.where(table["grasp_success"][sel], times[sel], limit[sel])
            curve = stats.survival_curve(t, table["grasp_success"][sel], limit[sel])
            ax.step(curve.time_s, curve.remaining, where="post", color=colours[m], lw=1.2, label=m)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("time since first input (s)", fontsize=8)
        ax.set_ylabel("fraction not yet succeeded", fontsize=8)
        ax.set_title("pooled" if name == POOLED else name, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7, frameon=False)
    caption(fig, "time to grasp success (Kaplan-Meier; failures censored at the timeout)")
    return save_figure(fig, out, "survival")


def plot(rows: Sequence[Mapping[str, object]], summary: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """Box plots of time to success and position error per mode (one panel per operator and
    pooled) and survival curves of time to success, each as PDF and PNG in ``out_dir``; return
    the paths written. ``summary`` is ``summarize(rows)``: its Holm-adjusted p mark the boxes."""
    if not isinstance(summary, Mapping) or summary.get("kind") != FORMAT:
        raise InvalidArgumentError(f"summary must be the dict summarize() returns (kind {FORMAT!r})")
    table = parse_rows(rows)
    out = check_out_dir(out_dir)
    paths = _boxes(table, summary, out, "time_to_success_s", "time to success (s)")
    if "position_error_mm" in table:
        paths += _boxes(table, summary, out, "position_error_mm", "position error (mm)")
    return paths + _survival(table, summary, out)
