"""An evaluation's summary from its trial rows: strict JSON, per operator and pooled.

Rows are dicts as ``csv.DictReader`` gives them (strings) or with native values; one row per
trial, every (split, scene, operator) run in every mode. Per operator and pooled (``"all"``),
each mode is summarised and each non-baseline mode is compared with the baseline pair by pair
(McNemar on grasp success; Wilcoxon and a bootstrap CI of the median difference on time to
success, position error and key presses), Holm-corrected over every test of one group.
``eval_report`` writes it as ``report.md``, ``eval_plots`` draws it.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment import stats
from mjassist.experiment.outcomes import outcome_counts, outcomes
from mjassist.outputs import strict
from mjassist.provenance import row_versions, versions

__all__ = ["FORMAT", "POOLED", "mode_stats", "parse_rows", "shown_groups", "summarize"]

POOLED = "all"  # the group of every operator's rows
FORMAT = "mjassist-evaluation-summary"
REQUIRED = ("scene", "operator", "mode", "grasp_success", "time_to_success_s")
KINDS: dict[str, str] = {
    "scene": "int", "seed": "int", "split": "str", "operator": "str", "mode": "str",
    "grasp_success": "bool", "object_success": "bool", "lenient_success": "bool", "closed": "bool",
    "position_error_mm": "float", "orientation_error_deg": "float", "time_to_success_s": "float",
    "timeout_s": "float", "execution_time_s": "float", "key_presses": "float", "input_effort_m": "float",
    "intent_switches": "float", "max_displacement_mm": "float", "max_rotation_deg": "float",
}  # fmt: skip
# Paired metrics compared with the Wilcoxon test: column, what pairs count. Lower is better.
WILCOXON_METRICS = ("time_to_success_s", "position_error_mm", "key_presses")
METHODS = {
    "pairing": "by (split, scene, operator): the same scene and operator in both modes",
    "grasp_success": "McNemar exact test (two-sided binomial on discordant pairs); odds ratio n01/n10, "
    "0.5 added to both when one is 0",
    "wilcoxon": f"Wilcoxon signed-rank, zero_method={stats.ZERO_METHOD!r} (ties at the timeout kept); "
    "effect size: matched-pairs rank-biserial; p by scipy: exact without ties (up to 50 pairs), all sign "
    f"flips with ties up to {stats.MAX_TIED_PERMUTATION_PAIRS} pairs, else tie-corrected normal; "
    f"p = 1 under {stats.MIN_PAIRS} pairs or all differences 0",
    "time_to_success_s": "failures count at the timeout (censored; a failure's missing time is set to "
    "its timeout_s); all pairs",
    "position_error_mm": "pairs where both trials closed",
    "ci": f"95 % {stats.CI_METHOD} bootstrap (scipy.stats.bootstrap, 9999 resamples) of the median paired "
    "difference",
    "holm": "Holm-Bonferroni over every test (success, time, error, keys) of all comparisons of one "
    "operator group; each group separately",
    "difference": "mode minus reference; ratio_of_medians is mode / reference over the pairs",
    "favours": "the direction of the point estimate (higher success, lower time/error/keys), not a claim",
}


# ---- rows ---------------------------------------------------------------------------------------


def _value(kind: str, name: str, raw: object, line: int) -> object:
    where = f"row {line}: {name}"
    if kind == "str":
        text = str(raw).strip()
        if not text and name != "split":
            raise InvalidArgumentError(f"{where} must be a non-empty name; got {raw!r}")
        return text
    if kind == "bool":
        if isinstance(raw, bool | np.bool_):
            return bool(raw)
        text = str(raw).strip().lower()
        if text in ("true", "1"):
            return True
        if text in ("false", "0"):
            return False
        raise InvalidArgumentError(f"{where} must be True or False; got {raw!r:.40}")
    if isinstance(raw, bool | np.bool_):
        raise InvalidTypeError(f"{where} must be a number; got the bool {raw}")
    try:
        v = math.nan if isinstance(raw, str) and not raw.strip() else float(raw)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{where} must be a number (or nan); got {raw!r:.40}") from None
    if math.isinf(v) or (kind == "int" and not (math.isfinite(v) and v == int(v))):
        raise InvalidArgumentError(
            f"{where} must be {'an integer' if kind == 'int' else 'finite or nan'}; got {raw!r:.40}"
        )
    return int(v) if kind == "int" else v


def parse_rows(rows: Sequence[Mapping[str, object]]) -> dict[str, np.ndarray]:
    """The rows as columns: ``{name: (n,) array}`` for every known column present in all rows
    (bools as bool, numbers as float64 with NaN, names as str; ``split`` "" when absent; a
    failure's NaN ``time_to_success_s`` becomes its ``timeout_s``), and each trial's ``outcome``
    (``outcomes.outcomes``) when the columns it needs are there. Raises InvalidArgumentError
    for a missing required column, a value that does not parse, or a trial that appears twice."""
    if isinstance(rows, str | bytes | Mapping) or not isinstance(rows, Sequence):
        raise InvalidTypeError(f"rows must be a list of row dicts; got {type(rows).__name__}")
    if not rows:
        raise InvalidArgumentError("rows must hold at least one trial; got none")
    if not all(isinstance(r, Mapping) for r in rows):
        raise InvalidTypeError("rows must be a list of row dicts (csv.DictReader rows); got another item")
    present = [c for c in KINDS if all(c in r for r in rows)]
    partial = [c for c in KINDS if c not in present and any(c in r for r in rows)]
    if partial:
        raise InvalidArgumentError(
            f"column(s) {partial} are in some rows but not all; give every row the same columns"
        )
    missing = [c for c in REQUIRED if c not in present]
    if missing:
        raise InvalidArgumentError(
            f"rows lack required column(s) {missing}; every row needs {list(REQUIRED)}"
        )
    table: dict[str, np.ndarray] = {}
    for c in present:
        values = [_value(KINDS[c], c, r[c], i + 1) for i, r in enumerate(rows)]
        dtype = {"str": str, "bool": bool, "int": np.int64, "float": np.float64}[KINDS[c]]
        table[c] = np.array(values, dtype=dtype)
    if "split" not in table:
        table["split"] = np.full(len(rows), "", dtype=str)
    kinds = outcomes(table)
    if kinds is not None:
        table["outcome"] = kinds
    if "timeout_s" in table:  # failures count at the timeout, even where a writer left the time out
        t = table["time_to_success_s"]
        table["time_to_success_s"] = np.where(~table["grasp_success"] & np.isnan(t), table["timeout_s"], t)
    seen: dict[tuple[str, int, str, str], int] = {}
    seeds: dict[tuple[str, int, str], int] = {}
    for i, key in enumerate(_keys(table)):
        trial = (*key, str(table["mode"][i]))
        if trial in seen:
            raise InvalidArgumentError(
                f"rows {seen[trial] + 1} and {i + 1} are the same trial {trial}; give each once"
            )
        seen[trial] = i
        if "seed" in table and seeds.setdefault(key, int(table["seed"][i])) != int(table["seed"][i]):
            raise InvalidArgumentError(
                f"row {i + 1}: scene {key} has seed {table['seed'][i]} here, {seeds[key]} in another mode; "
                "pairs must share their scene"
            )
    return table


def _keys(table: Mapping[str, np.ndarray]) -> list[tuple[str, int, str]]:
    """Each row's pairing key (split, scene, operator)."""
    return [
        (str(s), int(c), str(o))
        for s, c, o in zip(table["split"], table["scene"], table["operator"], strict=True)
    ]


def _unique(values: np.ndarray) -> list[str]:
    """Distinct values in order of first appearance."""
    return list(dict.fromkeys(str(v) for v in values))


# ---- summary ------------------------------------------------------------------------------------


def _f(x: float | np.floating) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def _stat(
    table: Mapping[str, np.ndarray], name: str, idx: np.ndarray, how: Callable[..., Any]
) -> float | None:
    if name not in table:
        return None
    v = table[name][idx].astype(np.float64)
    v = v[np.isfinite(v)]
    return _f(how(v)) if len(v) else None


def mode_stats(table: Mapping[str, np.ndarray], idx: np.ndarray) -> dict[str, object]:
    ok = idx[table["grasp_success"][idx]]
    closed = idx[table["closed"][idx]] if "closed" in table else idx
    return {
        "n": len(idx),
        "n_closed": len(closed) if "closed" in table else None,
        "grasp_success_rate": _stat(table, "grasp_success", idx, np.mean),
        "object_success_rate": _stat(table, "object_success", idx, np.mean),
        "lenient_success_rate": _stat(table, "lenient_success", idx, np.mean),
        "median_time_to_success_s": _stat(table, "time_to_success_s", idx, np.median),
        "median_success_time_s": _stat(table, "time_to_success_s", ok, np.median),
        "median_execution_time_s": _stat(table, "execution_time_s", closed, np.median),
        "median_position_error_mm": _stat(table, "position_error_mm", closed, np.median),
        "median_orientation_error_deg": _stat(table, "orientation_error_deg", closed, np.median),
        "mean_key_presses": _stat(table, "key_presses", idx, np.mean),
        "mean_input_effort_m": _stat(table, "input_effort_m", idx, np.mean),
        "mean_intent_switches": _stat(table, "intent_switches", idx, np.mean),
        "mean_max_displacement_mm": _stat(table, "max_displacement_mm", idx, np.mean),
        "mean_max_rotation_deg": _stat(table, "max_rotation_deg", idx, np.mean),
        "outcomes": outcome_counts(table.get("outcome"), idx),
    }


def _favours(sign: float, mode: str, reference: str) -> str | None:
    return None if not math.isfinite(sign) or sign == 0 else (mode if sign > 0 else reference)


def _paired(
    table: Mapping[str, np.ndarray],
    ia: np.ndarray,
    ib: np.ndarray,
    mode: str,
    reference: str,
    rng_seed: list[int],
) -> dict[str, dict[str, Any]]:
    """The tests of ``mode`` (rows ib) against ``reference`` (rows ia), pair by pair."""
    mc = stats.mcnemar_exact(table["grasp_success"][ia], table["grasp_success"][ib])
    out: dict[str, dict[str, Any]] = {
        "grasp_success": {
            "test": "mcnemar_exact", "n_pairs": mc.n_pairs, "n01": mc.n01, "n10": mc.n10,
            "rate_difference": _f(mc.rate_difference), "odds_ratio": _f(mc.odds_ratio), "p": mc.p,
            "favours": _favours(mc.rate_difference, mode, reference),
        }
    }  # fmt: skip
    for k, name in enumerate(WILCOXON_METRICS):
        if name not in table:
            continue
        x, y = table[name][ia].astype(np.float64), table[name][ib].astype(np.float64)
        if name == "position_error_mm" and "closed" in table:
            both = table["closed"][ia] & table["closed"][ib]
            x, y = np.where(both, x, math.nan), np.where(both, y, math.nan)
        w = stats.wilcoxon_paired(x, y)
        ci = stats.median_difference_ci(x, y, np.random.default_rng([*rng_seed, k]))
        entry: dict[str, Any] = {
            "test": "wilcoxon", "n_pairs": w.n_used, "median_difference": _f(w.median_difference),
            "ci_low": _f(ci.low), "ci_high": _f(ci.high), "rank_biserial": _f(w.rank_biserial), "p": w.p,
            "favours": _favours(-w.rank_biserial, mode, reference),
        }  # fmt: skip
        if name == "time_to_success_s":
            keep = np.isfinite(x) & np.isfinite(y)
            mx, my = (float(np.median(v[keep])) if keep.any() else math.nan for v in (x, y))
            entry.update(
                median_reference=_f(mx), median_mode=_f(my), ratio_of_medians=_f(my / mx) if mx > 0 else None
            )
        out[name] = entry
    return out


def _best_assisted(modes: dict[str, dict[str, Any]], baseline: str) -> str | None:
    """The assisted mode (not the baseline, the paper's rule or an ablation ``x+y``) with the
    highest grasp success rate (the primary outcome), then the lowest median time to success."""
    candidates = [m for m in modes if m not in (baseline, "paper") and "+" not in m]

    def rank(m: str) -> tuple[float, float]:
        time, rate = modes[m]["median_time_to_success_s"], modes[m]["grasp_success_rate"]
        return (-(0.0 if rate is None else rate), math.inf if time is None else time)

    return min(candidates, key=rank, default=None)


def _group(
    table: Mapping[str, np.ndarray], rows: np.ndarray, name: str, baseline: str, seed: int
) -> dict[str, Any]:
    keys = _keys(table)
    modes = [m for m in _unique(table["mode"][rows]) if m != baseline]
    by_mode = {m: rows[table["mode"][rows] == m] for m in [baseline, *modes]}
    summary_modes = {m: mode_stats(table, idx) for m, idx in by_mode.items()}
    best = _best_assisted(summary_modes, baseline)
    plan = [(m, baseline) for m in modes if len(by_mode[baseline])]
    if "paper" in modes and best is not None:
        plan.append(("paper", best))
    comparisons: list[dict[str, Any]] = []
    for mode, reference in plan:
        index_ref = {keys[i]: i for i in by_mode[reference]}
        shared = sorted(k for k in (keys[i] for i in by_mode[mode]) if k in index_ref)
        index_mode = {keys[i]: i for i in by_mode[mode]}
        ia = np.array([index_ref[k] for k in shared], dtype=np.int64)
        ib = np.array([index_mode[k] for k in shared], dtype=np.int64)
        rng_seed = [seed, zlib.crc32(f"{name}|{mode}|{reference}".encode())]
        comparisons.append(
            {
                "mode": mode,
                "reference": reference,
                "difference": f"{mode} minus {reference}",
                "n_pairs": len(shared),
                **_paired(table, ia, ib, mode, reference, rng_seed),
            }
        )
    tests = [c[t] for c in comparisons for t in ("grasp_success", *WILCOXON_METRICS) if t in c]
    for test, p in zip(tests, stats.holm([t["p"] for t in tests]), strict=True):
        test["p_holm"] = _f(p)
    return {
        "n_trials": len(rows),
        "n_scenes": len({keys[i][:2] for i in rows}),
        "holm_family_size": len(tests),
        "best_assisted": best,
        "modes": summary_modes,
        "comparisons": comparisons,
    }


def summarize(
    rows: Sequence[Mapping[str, object]], *, baseline: str = "manual", seed: int = 0
) -> dict[str, Any]:
    """The evaluation's summary (strict JSON: ``None`` for undefined numbers): ``splits``,
    counts, ``methods`` in words, and ``groups`` per operator and pooled (``"all"``), each with
    per-mode ``modes`` and paired ``comparisons`` against ``baseline``. ``seed`` seeds the
    bootstrap (each comparison from its own stream, so adding a mode changes no other CI)."""
    table = parse_rows(rows)
    if baseline not in set(table["mode"]):
        raise InvalidArgumentError(
            f"baseline {baseline!r} has no rows; choose one of {_unique(table['mode'])}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidArgumentError(f"seed must be an integer >= 0; got {seed!r}")
    operators = _unique(table["operator"])
    if POOLED in operators:
        raise InvalidArgumentError(f"operator name {POOLED!r} is reserved for the pooled group; rename it")
    everything = np.arange(len(table["mode"]))
    groups = {op: _group(table, everything[table["operator"] == op], op, baseline, seed) for op in operators}
    groups[POOLED] = _group(table, everything, POOLED, baseline, seed)
    keys = _keys(table)
    splits = {}
    for split in _unique(table["split"]):
        mine = everything[table["split"] == split]
        seeds = table["seed"][mine] if "seed" in table else np.array([], dtype=np.int64)
        splits[split or "unspecified"] = {
            "trials": len(mine),
            "scenes": len({keys[i][1] for i in mine}),
            "seed_range": [int(seeds.min()), int(seeds.max())] if len(seeds) else None,
        }
    timeouts = np.unique(table["timeout_s"]) if "timeout_s" in table else np.array([])
    summary = {
        "kind": FORMAT,
        "baseline": baseline,
        "splits": splits,
        "n_trials": len(everything),
        "n_scenes": len({k[:2] for k in keys}),
        "operators": operators,
        "modes": [baseline, *(m for m in _unique(table["mode"]) if m != baseline)],
        "timeout_s": [float(t) for t in timeouts if math.isfinite(t)],
        "bootstrap_seed": seed,
        "methods": METHODS,
        "groups": groups,
        "versions": versions(),
        "row_versions": row_versions(rows),  # more than one: rows from a mixed cluster
    }
    return strict(summary)  # type: ignore[no-any-return]


def shown_groups(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The groups to show: the pooled one only when it pools more than one operator."""
    groups: dict[str, Any] = summary["groups"]
    return groups if len(summary["operators"]) > 1 else {k: v for k, v in groups.items() if k != POOLED}
