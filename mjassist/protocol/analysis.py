"""Statistics with the participant as the unit: one value per (participant, mode), compared
across modes within participants.

For each measure: per mode the mean, SD (n - 1), median and n; over the participants with a value
in every mode (complete cases), Friedman's test across the modes (``scipy.stats.
friedmanchisquare``, three or more modes) and every pair of modes by the Wilcoxon signed-rank
test (``experiment.stats.wilcoxon_paired``: scipy's, ``zero_method="zsplit"``, with the
matched-pairs rank-biserial correlation), Holm-corrected over the pairs of that measure. Each
pair's difference is the later mode (in the plan's order, the baseline first) minus the earlier.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats as sps

from mjassist.errors import InvalidArgumentError
from mjassist.experiment import stats

Values = Mapping[str, Mapping[str, float]]  # participant -> mode -> value

METHODS = {
    "unit": "the participant: one value per participant and mode (a questionnaire's score or "
    "subscale; a participant's rate or median over their measured trials)",
    "per_mode": "mean, SD (n - 1), median and n over the participants with a value in that mode",
    "complete_cases": "the tests use the participants with a value in every mode",
    "friedman": "Friedman's test across the modes (scipy.stats.friedmanchisquare, tie-corrected), "
    "with 3 or more modes; p = 1 when every participant gave the same value in every mode",
    "wilcoxon": f"Wilcoxon signed-rank per pair of modes, zero_method={stats.ZERO_METHOD!r}; effect: "
    f"matched-pairs rank-biserial; p = 1 under {stats.MIN_PAIRS} pairs or all differences 0",
    "holm": "Holm-Bonferroni over the pairs of one measure",
    "difference": "the later mode in the plan's order (the baseline first) minus the earlier",
}


def _f(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def describe(values: Sequence[float]) -> dict[str, Any]:
    """n, mean, SD (n - 1; None under 2 values) and median of the finite ``values``."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=np.float64)
    if not len(v):
        return {"n": 0, "mean": None, "sd": None, "median": None}
    sd = float(np.std(v, ddof=1)) if len(v) > 1 else math.nan
    return {"n": len(v), "mean": float(np.mean(v)), "sd": _f(sd), "median": float(np.median(v))}


def friedman(data: np.ndarray) -> dict[str, Any] | None:
    """Friedman's test over ``data`` (n participants, k modes); None under 3 modes or 2 rows."""
    n, k = data.shape
    if k < 3 or n < 2:
        return None
    if np.all(data == data[:, :1]):  # no participant ranks the modes apart: scipy divides by zero
        return {"statistic": 0.0, "df": k - 1, "n": n, "p": 1.0}
    res = sps.friedmanchisquare(*data.T)
    return {"statistic": float(res.statistic), "df": k - 1, "n": n, "p": float(res.pvalue)}


def compare_modes(values: Values, modes: Sequence[str]) -> dict[str, Any]:
    """The measure ``values`` (participant -> mode -> value; NaN or absent = missing) across
    ``modes`` (see the module docstring)."""
    if len(modes) < 2 or len(set(modes)) != len(modes):
        raise InvalidArgumentError(f"modes must be 2 or more distinct names; got {list(modes)}")

    def value(p: str, m: str) -> float:
        return float(values[p].get(m, math.nan))

    complete = sorted(p for p in values if all(math.isfinite(value(p, m)) for m in modes))
    data = np.array([[value(p, m) for m in modes] for p in complete], dtype=np.float64).reshape(
        -1, len(modes)
    )
    pairs = []
    for (i, a), (j, b) in itertools.combinations(enumerate(modes), 2):
        w = stats.wilcoxon_paired(data[:, i], data[:, j])
        pairs.append(
            {
                "reference": a,
                "mode": b,
                "difference": f"{b} minus {a}",
                "n": w.n_used,
                "median_difference": _f(w.median_difference),
                "rank_biserial": _f(w.rank_biserial),
                "p": w.p,
            }
        )
    adjusted = stats.holm(np.array([q["p"] for q in pairs], dtype=np.float64))
    for pair, p_holm in zip(pairs, adjusted, strict=True):
        pair["p_holm"] = _f(float(p_holm))
    return {
        "modes": {m: describe([value(p, m) for p in values]) for m in modes},
        "n_complete": len(complete),
        "friedman": friedman(data),
        "pairwise": pairs,
        "values": {p: {m: _f(value(p, m)) for m in modes} for p in sorted(values)},
    }
