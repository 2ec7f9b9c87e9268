"""Paired statistics of an evaluation against known truth (binomial sums, Holm by hand, scipy
itself, constructed shifts) and its summary, report and plots on a constructed table whose
rates, pairs and directions are known."""

from __future__ import annotations

import csv
import io
import json
import math
from math import comb
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import stats as sps

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment import stats
from mjassist.experiment.eval_plots import plot
from mjassist.experiment.eval_report import write_report
from mjassist.experiment.eval_summary import parse_rows, summarize

T, F = True, False


# ---- McNemar ------------------------------------------------------------------------------------


def test_mcnemar_matches_the_binomial_sum_by_hand() -> None:
    # 8 pairs where only b succeeds, 1 where only a does, 3 concordant successes, 2 failures.
    a = [F] * 8 + [T] + [T] * 3 + [F] * 2
    b = [T] * 8 + [F] + [T] * 3 + [F] * 2
    r = stats.mcnemar_exact(a, b)
    assert (r.n_pairs, r.n01, r.n10) == (14, 8, 1)
    assert r.p == pytest.approx(2 * (comb(9, 0) + comb(9, 1)) / 2**9) == pytest.approx(0.0390625)
    assert r.rate_difference == pytest.approx(7 / 14) == pytest.approx(np.mean(b) - np.mean(a))
    assert r.odds_ratio == 8.0
    swapped = stats.mcnemar_exact(b, a)
    assert (swapped.n01, swapped.n10, swapped.p) == (1, 8, r.p) and swapped.odds_ratio == 1 / 8


def test_mcnemar_without_discordant_pairs_and_the_zero_count_rule() -> None:
    same = stats.mcnemar_exact([T, F, T], [T, F, T])
    assert (same.p, same.rate_difference, same.odds_ratio) == (1.0, 0.0, 1.0)
    one_sided = stats.mcnemar_exact([F] * 4, [T] * 4)  # n01 = 4, n10 = 0: 0.5 added to both
    assert one_sided.odds_ratio == pytest.approx(4.5 / 0.5)
    assert one_sided.p == pytest.approx(2 / 2**4)
    with pytest.raises(InvalidArgumentError, match="equal lengths"):
        stats.mcnemar_exact([T, F], [T])
    with pytest.raises(InvalidTypeError, match="bools"):
        stats.mcnemar_exact([1, 0], [0, 1])  # type: ignore[list-item]


# ---- Holm ---------------------------------------------------------------------------------------


def test_holm_on_a_known_example() -> None:
    # Sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04 -> monotone 0.06.
    adjusted = stats.holm([0.01, 0.04, 0.03, 0.005])
    np.testing.assert_allclose(adjusted, [0.03, 0.06, 0.06, 0.02])
    # 0.01 * 3 = 0.03, 0.6 * 2 = 1.2 -> 1, 0.7 * 1 -> monotone 1.2 -> 1: capped, order kept.
    np.testing.assert_allclose(stats.holm([0.6, 0.7, 0.01]), [1.0, 1.0, 0.03])
    with_nan = stats.holm([0.01, math.nan, 0.04])  # NaN is no test: m = 2
    np.testing.assert_allclose(with_nan, [0.02, math.nan, 0.04])
    assert len(stats.holm([])) == 0
    with pytest.raises(InvalidArgumentError, match=r"\[0, 1\]"):
        stats.holm([0.2, 1.5])


# ---- Wilcoxon -----------------------------------------------------------------------------------


def test_wilcoxon_p_is_scipys_and_nan_pairs_are_dropped() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(5.0, 1.0, 12)
    y = x + rng.normal(0.6, 0.5, 12)
    r = stats.wilcoxon_paired(np.append(x, math.nan), np.append(y, 1.0))
    assert (r.n_pairs, r.n_used) == (13, 12)
    assert r.p == pytest.approx(sps.wilcoxon(y - x, zero_method="zsplit").pvalue)
    # Many ties at the timeout: zeros kept (zsplit), the normal approximation above 8 pairs.
    x = np.array([20.0] * 10 + list(5.0 + 0.1 * np.arange(10)))
    y = np.array([20.0] * 10 + list(4.0 + 0.13 * np.arange(10)))
    r = stats.wilcoxon_paired(x, y)
    want = sps.wilcoxon(y - x, zero_method="zsplit", method="asymptotic").pvalue
    assert r.n_used == 20 and r.p == pytest.approx(want)
    assert r.median_difference == pytest.approx(np.median(y - x))


def test_rank_biserial_on_known_cases() -> None:
    assert stats.wilcoxon_paired([1, 2, 3, 4], [2, 4, 6, 8]).rank_biserial == 1.0
    assert stats.wilcoxon_paired([2, 4, 6, 8], [1, 2, 3, 4]).rank_biserial == -1.0
    # d = 1, 2, -3, 4: R+ = 1 + 2 + 4 = 7, R- = 3 -> (7 - 3) / 10.
    assert stats.wilcoxon_paired([0, 0, 0, 0], [1, 2, -3, 4]).rank_biserial == pytest.approx(0.4)
    # d = 0, 1, 2: the zero's rank 1 splits, R+ = 0.5 + 2 + 3, R- = 0.5 -> 5 / 6.
    assert stats.wilcoxon_paired([0, 0, 0], [0, 1, 2]).rank_biserial == pytest.approx(5 / 6)


def test_wilcoxon_degenerate_cases() -> None:
    zeros = stats.wilcoxon_paired([20.0] * 6, [20.0] * 6)
    assert (zeros.p, zeros.rank_biserial, zeros.median_difference) == (1.0, 0.0, 0.0)
    few = stats.wilcoxon_paired([1.0, 2.0], [3.0, 5.0])
    assert few.p == 1.0 and few.rank_biserial == 1.0
    none = stats.wilcoxon_paired([math.nan, 1.0], [2.0, math.nan])
    assert none.n_used == 0 and none.p == 1.0 and math.isnan(none.rank_biserial)
    with pytest.raises(InvalidArgumentError, match="infinity"):
        stats.wilcoxon_paired([1.0, math.inf], [1.0, 2.0])
    with pytest.raises(InvalidArgumentError, match="equal lengths"):
        stats.wilcoxon_paired([1.0, 2.0], [1.0])


# ---- bootstrap ----------------------------------------------------------------------------------


def test_bootstrap_ci_contains_the_true_shift_and_is_reproducible() -> None:
    rng = np.random.default_rng(7)
    x = rng.normal(5.0, 1.0, 60)
    y = x - 1.5 + rng.normal(0.0, 0.2, 60)  # the median paired difference is -1.5
    ci = stats.median_difference_ci(x, y, np.random.default_rng(0))
    assert ci.low < -1.5 < ci.high and ci.high - ci.low < 0.3
    assert ci.low <= ci.median <= ci.high and ci.method == "percentile" and ci.n_used == 60
    again = stats.median_difference_ci(x, y, np.random.default_rng(0))
    assert (again.low, again.high) == (ci.low, ci.high)


def test_bootstrap_ci_of_equal_differences_is_that_value() -> None:
    ci = stats.median_difference_ci([1.0, 2.0, 3.0, math.nan], [3.0, 4.0, 5.0, 1.0], np.random.default_rng(0))
    assert (ci.n_used, ci.median, ci.low, ci.high) == (3, 2.0, 2.0, 2.0)
    empty = stats.median_difference_ci([math.nan], [1.0], np.random.default_rng(0))
    assert empty.n_used == 0 and math.isnan(empty.low)
    with pytest.raises(InvalidTypeError, match="Generator"):
        stats.median_difference_ci([1.0], [2.0], 0)  # type: ignore[arg-type]


# ---- survival -----------------------------------------------------------------------------------


def test_survival_curve_is_one_minus_the_ecdf_of_success_times() -> None:
    c = stats.survival_curve([1.0, 2.0, 2.0, 20.0, 20.0], [T, T, T, F, F], 20.0)
    np.testing.assert_allclose(c.time_s, [0.0, 1.0, 2.0, 20.0])
    np.testing.assert_allclose(c.remaining, [1.0, 0.8, 0.4, 0.4])
    assert (c.n, c.n_succeeded, c.timeout_s) == (5, 3, 20.0)
    every = stats.survival_curve([3.0, 1.0], [T, T], 10.0)
    np.testing.assert_allclose(every.remaining, [1.0, 0.5, 0.0, 0.0])
    never = stats.survival_curve([20.0, 20.0], [F, F], 20.0)
    np.testing.assert_allclose(never.time_s, [0.0, 20.0])
    np.testing.assert_allclose(never.remaining, [1.0, 1.0])
    with pytest.raises(InvalidArgumentError, match="timeout"):
        stats.survival_curve([25.0], [T], 20.0)


# ---- summary, report, plots ---------------------------------------------------------------------

TIMEOUT = 20.0
# Grasp success by scene: participant's manual succeeds in scenes 0-5, noisy's in 0-4; bayes in
# every scene; paper in 0-3. Failures close on even scenes only.
SUCCEEDS = {"manual": {"participant": 6, "noisy": 5}, "paper": {"participant": 4, "noisy": 4}}
BASE_TIME = {"manual": 5.0, "paper": 6.0, "bayes": 4.0}
ERROR_MM = {"manual": 5.0, "paper": 4.0, "bayes": 3.0}
KEYS = {"manual": 40, "paper": 35, "bayes": 30}


def _row(scene: int, operator: str, mode: str) -> dict[str, object]:
    ok = scene < SUCCEEDS.get(mode, {}).get(operator, 10)
    closed = ok or scene % 2 == 0
    t = BASE_TIME[mode] + 0.1 * scene if ok else TIMEOUT
    return {
        "scene": scene, "seed": 5000 + scene, "split": "test", "operator": operator, "mode": mode,
        "grasp_success": ok, "object_success": ok, "lenient_success": closed, "closed": closed,
        "position_error_mm": ERROR_MM[mode] + 0.1 * scene if closed else math.nan,
        "orientation_error_deg": 2.0 if closed else math.nan, "time_to_success_s": t,
        "timeout_s": TIMEOUT, "execution_time_s": t if closed else math.nan,
        "key_presses": KEYS[mode] + scene, "input_effort_m": 0.25, "intent_switches": int(mode != "manual"),
        "max_displacement_mm": 1.5, "max_rotation_deg": 0.5,
    }  # fmt: skip


ROWS = [_row(s, op, m) for op in ("participant", "noisy") for s in range(10) for m in BASE_TIME]


def _as_csv(rows: list[dict[str, object]]) -> list[dict[str, str]]:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return list(csv.DictReader(io.StringIO(buf.getvalue())))


@pytest.fixture(scope="module")
def summary() -> dict[str, Any]:
    return summarize(_as_csv(ROWS), baseline="manual", seed=0)


def _comparison(summary: dict[str, Any], group: str, mode: str, reference: str = "manual") -> dict[str, Any]:
    (c,) = [
        c for c in summary["groups"][group]["comparisons"] if (c["mode"], c["reference"]) == (mode, reference)
    ]
    return c


def test_summary_rates_and_counts(summary: dict[str, Any]) -> None:
    assert summary["splits"] == {"test": {"trials": 60, "scenes": 10, "seed_range": [5000, 5009]}}
    assert summary["n_trials"] == 60 and summary["n_scenes"] == 10 and summary["timeout_s"] == [20.0]
    assert summary["operators"] == ["participant", "noisy"] and summary["modes"] == [
        "manual",
        "paper",
        "bayes",
    ]
    assert set(summary["groups"]) == {"participant", "noisy", "all"}
    modes = summary["groups"]["participant"]["modes"]
    assert [modes[m]["grasp_success_rate"] for m in ("manual", "paper", "bayes")] == [0.6, 0.4, 1.0]
    assert modes["manual"]["lenient_success_rate"] == 0.8 and modes["manual"]["n_closed"] == 8
    assert modes["manual"]["median_time_to_success_s"] == pytest.approx((5.4 + 5.5) / 2)  # four at 20 s
    assert modes["manual"]["median_success_time_s"] == pytest.approx(5.25)
    assert modes["bayes"]["median_position_error_mm"] == pytest.approx(3.45)
    assert modes["bayes"]["mean_key_presses"] == pytest.approx(34.5)
    pooled = summary["groups"]["all"]["modes"]
    assert pooled["manual"]["n"] == 20 and pooled["manual"]["grasp_success_rate"] == pytest.approx(11 / 20)


def test_summary_comparisons_pair_by_scene_and_say_the_direction(summary: dict[str, Any]) -> None:
    c = _comparison(summary, "participant", "bayes")
    assert c["difference"] == "bayes minus manual" and c["n_pairs"] == 10
    s = c["grasp_success"]
    assert (s["n01"], s["n10"], s["favours"]) == (4, 0, "bayes")
    assert s["p"] == pytest.approx(2 / 2**4) and s["rate_difference"] == pytest.approx(0.4)
    t = c["time_to_success_s"]
    assert t["median_difference"] == pytest.approx(-1.0) and t["rank_biserial"] == -1.0
    assert t["ci_low"] <= -1.0 and t["ci_high"] == pytest.approx(-1.0) and t["favours"] == "bayes"
    assert t["ratio_of_medians"] == pytest.approx(4.45 / 5.45)
    e = c["position_error_mm"]  # both closed: manual closes in 0-5, 6 and 8
    assert e["n_pairs"] == 8 and e["rank_biserial"] == -1.0 and e["favours"] == "bayes"
    np.testing.assert_allclose([e["median_difference"], e["ci_low"], e["ci_high"]], -2.0)  # all -2 (+- ulp)
    k = c["key_presses"]
    assert k["median_difference"] == -10.0 and k["p"] < 0.01 and k["favours"] == "bayes"
    paper = _comparison(summary, "participant", "paper")["grasp_success"]
    assert (paper["n01"], paper["n10"], paper["favours"], paper["p"]) == (0, 2, "manual", 0.5)
    pooled = _comparison(summary, "all", "bayes")
    assert pooled["n_pairs"] == 20 and pooled["grasp_success"]["n01"] == 9
    assert pooled["grasp_success"]["p"] == pytest.approx(2 / 2**9)


def test_summary_holm_family_and_paper_against_the_best(summary: dict[str, Any]) -> None:
    group = summary["groups"]["participant"]
    assert group["best_assisted"] == "bayes"
    assert _comparison(summary, "participant", "paper", "bayes")["difference"] == "paper minus bayes"
    tests = [c[k] for c in group["comparisons"] for k in ("grasp_success", "time_to_success_s",
             "position_error_mm", "key_presses")]  # fmt: skip
    assert group["holm_family_size"] == len(tests) == 12
    np.testing.assert_allclose([t["p_holm"] for t in tests], stats.holm([t["p"] for t in tests]))
    assert all(t["p"] <= t["p_holm"] <= 1 for t in tests)
    assert "Holm" in summary["methods"]["holm"] and "group" in summary["methods"]["holm"]


def test_csv_strings_and_native_values_give_the_same_strict_json(summary: dict[str, Any]) -> None:
    assert summarize(ROWS) == summary
    text = json.dumps(summary, allow_nan=False)
    assert json.loads(text) == summary


def test_bad_rows_are_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="grasp_success"):
        parse_rows([{k: v for k, v in ROWS[0].items() if k != "grasp_success"}])
    with pytest.raises(InvalidArgumentError, match="True or False"):
        parse_rows([{**ROWS[0], "grasp_success": "maybe"}])
    with pytest.raises(InvalidArgumentError, match="some rows but not all"):
        parse_rows([ROWS[0], {k: v for k, v in ROWS[1].items() if k != "closed"}])
    with pytest.raises(InvalidArgumentError, match="finite or nan"):
        parse_rows([{**ROWS[0], "time_to_success_s": "inf"}])
    with pytest.raises(InvalidArgumentError, match="same trial"):
        parse_rows([ROWS[0], ROWS[0]])
    with pytest.raises(InvalidArgumentError, match="seed"):
        parse_rows([ROWS[0], {**ROWS[1], "seed": 1}])
    with pytest.raises(InvalidArgumentError, match="choose one of"):
        summarize(ROWS, baseline="hindsight")


def test_report_and_plots_are_written(summary: dict[str, Any], tmp_path: Path) -> None:
    path = write_report(summary, tmp_path)
    text = path.read_text()
    assert "split: test (60 trials, 10 scenes" in text and "How to read" in text
    assert "## Operator: participant" in text and "## Pooled (all operators)" in text
    assert "| manual | 10 | 60% |" in text
    assert "| bayes minus manual | 10 | +40 pts (4/0) |" in text and "| paper minus bayes |" in text
    one = [r for r in ROWS if r["operator"] == "noisy"]  # one panel a figure: fast
    paths = plot(one, summarize(one), tmp_path)
    names = sorted(p.name for p in paths)
    assert names == sorted(f"{s}.{e}" for s in ("time_to_success_s", "position_error_mm", "survival")
                           for e in ("pdf", "png"))  # fmt: skip
    assert all(p.is_file() and p.stat().st_size > 1000 for p in paths)


def test_the_best_assisted_mode_is_the_most_successful_then_the_fastest() -> None:
    from mjassist.experiment.eval_summary import _best_assisted

    def mode(rate: float, time: float) -> dict[str, float]:
        return {"grasp_success_rate": rate, "median_time_to_success_s": time}

    modes = {
        "manual": mode(0.6, 6.0),
        "paper": mode(0.99, 2.0),  # the rule as written is compared with the best, never it
        "bayes+pull0": mode(0.99, 2.0),  # nor is an ablation
        "hindsight": mode(0.74, 3.3),  # the fastest median, but a quarter of its grasps fail
        "bayes": mode(0.94, 3.7),
        "greedy": mode(0.94, 3.6),
    }
    assert _best_assisted(modes, "manual") == "greedy"
    assert _best_assisted({"manual": mode(0.6, 6.0)}, "manual") is None
