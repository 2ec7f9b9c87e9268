"""Paired statistics of an evaluation: every (scene, operator) pair is run in every mode, so two
modes are compared pair by pair, never as independent samples.

McNemar's exact test for paired successes, the Wilcoxon signed-rank test with the matched-pairs
rank-biserial correlation for paired times, errors and counts, a bootstrap confidence interval of
the median paired difference, Holm's step-down correction, and the survival curve of time to
success. Differences are always ``b - a`` (``y - x``): the second argument minus the first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import stats

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError

__all__ = [
    "MIN_PAIRS",
    "ZERO_METHOD",
    "McNemarResult",
    "MedianDifferenceCI",
    "SurvivalCurve",
    "WilcoxonResult",
    "holm",
    "mcnemar_exact",
    "median_difference_ci",
    "survival_curve",
    "wilcoxon_method",
    "wilcoxon_paired",
]

# Pairs where both modes timed out differ by exactly 0, and there are many. "zsplit" keeps them in
# the ranking and splits their ranks evenly between the signs, so the p-value and the effect size
# refer to all pairs (a mode that helps in few pairs shows a small effect), not only to those
# that differ; it is more conservative than discarding zeros ("wilcox").
ZERO_METHOD: Literal["zsplit"] = "zsplit"
MIN_PAIRS = 3  # fewer usable pairs than this: no test (p = 1), the effect size is still given
# With zeros or ties scipy's "auto" enumerates all 2^n sign flips for n <= 13, unvectorised (about
# 0.5 ms each: 4 s at n = 13). Up to this many pairs we let it; above, the tie-corrected normal
# approximation. Without ties scipy's exact distribution is used up to 50 pairs either way.
MAX_TIED_PERMUTATION_PAIRS = 8
CI_METHOD: Literal["percentile"] = "percentile"  # robust to the heavy ties of censored times; BCa is not


def _bools(name: str, value: object) -> np.ndarray:
    arr = np.asarray(value)
    if arr.ndim != 1 or (arr.size and arr.dtype.kind != "b"):
        raise InvalidTypeError(
            f"{name} must be a 1-D sequence of bools; got {arr.dtype} of shape {arr.shape}"
        )
    return arr.astype(bool)


def _reals(name: str, value: object) -> FloatArray:
    arr = np.asarray(value)
    if arr.ndim != 1 or (arr.size and arr.dtype.kind not in "iuf"):
        raise InvalidTypeError(
            f"{name} must be a 1-D sequence of real numbers; got {arr.dtype} of shape {arr.shape}"
        )
    return arr.astype(np.float64)


def _same_length(a: np.ndarray, b: np.ndarray, names: str) -> None:
    if len(a) != len(b):
        raise InvalidArgumentError(f"{names} must be paired (equal lengths); got {len(a)} and {len(b)}")


def _paired_differences(x: object, y: object) -> FloatArray:
    """``y - x`` over the pairs where both are finite numbers; an infinity raises."""
    xa, ya = _reals("x", x), _reals("y", y)
    _same_length(xa, ya, "x and y")
    if np.isinf(xa).any() or np.isinf(ya).any():
        raise InvalidArgumentError("x and y must be finite or NaN (missing); got an infinity")
    keep = ~(np.isnan(xa) | np.isnan(ya))
    return ya[keep] - xa[keep]


@dataclass(frozen=True)
class McNemarResult:
    """McNemar's exact test of paired successes ``a`` (reference) and ``b``.

    ``n01``: pairs where a failed and b succeeded; ``n10``: a succeeded, b failed. ``p``: exact
    two-sided binomial test of n01 against n01 + n10 trials at 1/2 (1 with no discordant pairs).
    ``rate_difference``: success rate of b minus that of a, = (n01 - n10) / n_pairs.
    ``odds_ratio``: the conditional (paired) odds ratio n01 / n10, with 0.5 added to both counts
    when either is 0 (Haldane-Anscombe), so it is finite and 1 without discordant pairs.
    """

    n_pairs: int
    n01: int
    n10: int
    p: float
    rate_difference: float
    odds_ratio: float


def mcnemar_exact(a: Sequence[bool] | np.ndarray, b: Sequence[bool] | np.ndarray) -> McNemarResult:
    """McNemar's exact test on paired bools ``a`` (n,) and ``b`` (n,); see ``McNemarResult``."""
    aa, bb = _bools("a", a), _bools("b", b)
    _same_length(aa, bb, "a and b")
    n01 = int(np.sum(~aa & bb))
    n10 = int(np.sum(aa & ~bb))
    p = float(stats.binomtest(n01, n01 + n10, 0.5).pvalue) if n01 + n10 else 1.0
    odds = (n01 + 0.5) / (n10 + 0.5) if n01 == 0 or n10 == 0 else n01 / n10  # Haldane-Anscombe
    diff = (n01 - n10) / len(aa) if len(aa) else math.nan
    return McNemarResult(len(aa), n01, n10, min(p, 1.0), diff, odds)


@dataclass(frozen=True)
class WilcoxonResult:
    """Wilcoxon signed-rank test of paired ``y - x`` (``ZERO_METHOD`` for zero differences).

    ``n_pairs``: pairs given; ``n_used``: pairs with both values present (NaN pairs dropped).
    ``p``: two-sided p-value (1 when every difference is 0 or fewer than ``MIN_PAIRS`` are used),
    by scipy with ``method=wilcoxon_method(y - x)``.
    ``rank_biserial``: matched-pairs rank-biserial correlation in [-1, 1], (R+ - R-) / (R+ + R-)
    over the ranks of |y - x| with zeros' ranks split evenly between R+ and R-: +1 when every y
    exceeds its x, -1 when every y is below it, 0 when all are equal (NaN with no pairs).
    ``median_difference``: median of y - x (NaN with no pairs).
    """

    n_pairs: int
    n_used: int
    p: float
    rank_biserial: float
    median_difference: float


def wilcoxon_paired(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray) -> WilcoxonResult:
    """Wilcoxon signed-rank test of ``y - x`` over paired reals ``x`` (n,) and ``y`` (n,)."""
    d = _paired_differences(x, y)
    n_pairs = len(np.asarray(x))
    if len(d) == 0:
        return WilcoxonResult(n_pairs, 0, 1.0, math.nan, math.nan)
    ranks = stats.rankdata(np.abs(d))
    r_plus = float(ranks[d > 0].sum() + 0.5 * ranks[d == 0].sum())
    r_minus = float(ranks[d < 0].sum() + 0.5 * ranks[d == 0].sum())
    rank_biserial = (r_plus - r_minus) / (r_plus + r_minus)
    if len(d) < MIN_PAIRS or not np.any(d != 0):
        p = 1.0
    else:
        p = float(stats.wilcoxon(d, zero_method=ZERO_METHOD, method=wilcoxon_method(d)).pvalue)
    return WilcoxonResult(n_pairs, len(d), min(p, 1.0), rank_biserial, float(np.median(d)))


def wilcoxon_method(d: FloatArray) -> Literal["auto", "asymptotic"]:
    """scipy's ``method`` for differences ``d`` (n,): "auto" (exact without ties or zeros, or
    exhaustive sign flips for few tied pairs), "asymptotic" for more than
    ``MAX_TIED_PERMUTATION_PAIRS`` pairs with ties or zeros."""
    magnitudes = np.abs(d)
    tied = bool(np.any(magnitudes == 0)) or len(np.unique(magnitudes)) < len(d)
    return "asymptotic" if tied and len(d) > MAX_TIED_PERMUTATION_PAIRS else "auto"


@dataclass(frozen=True)
class MedianDifferenceCI:
    """A bootstrap confidence interval of the median of paired differences ``y - x``.

    ``median``, ``low``, ``high`` in the data's unit (NaN with no pairs; all three the common
    value when every difference is equal). ``method``: scipy's bootstrap method.
    """

    n_used: int
    median: float
    low: float
    high: float
    confidence_level: float
    method: str


def median_difference_ci(
    x: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    *,
    confidence_level: float = 0.95,
    n_resamples: int = 9999,
) -> MedianDifferenceCI:
    """The ``confidence_level`` percentile-bootstrap interval (``scipy.stats.bootstrap``,
    ``n_resamples`` resamples drawn from ``rng``) of the median of ``y - x`` over pairs (n,)
    where both are present. The differences are resampled as one sample: pairing is kept."""
    if not isinstance(rng, np.random.Generator):
        raise InvalidTypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    if not 0 < confidence_level < 1:
        raise InvalidArgumentError(f"confidence_level must be in (0, 1); got {confidence_level}")
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, int) or n_resamples < 100:
        raise InvalidArgumentError(f"n_resamples must be an integer >= 100; got {n_resamples!r}")
    d = _paired_differences(x, y)
    median, low, high = median_ci(d, rng, confidence_level=confidence_level, n_resamples=n_resamples)
    return MedianDifferenceCI(len(d), median, low, high, confidence_level, CI_METHOD)


def median_ci(
    values: FloatArray, rng: np.random.Generator, *, confidence_level: float = 0.95, n_resamples: int = 9999
) -> tuple[float, float, float]:
    """(median, low, high): the median of the finite ``values`` (n,) and its percentile-bootstrap
    interval (``scipy.stats.bootstrap``, resamples from ``rng``); NaNs with no value, all three
    the common value when every value is equal (every resample has that median)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, math.nan, math.nan
    median = float(np.median(v))
    if np.all(v == v[0]):
        return median, median, median
    res = stats.bootstrap(
        (v,),
        np.median,
        n_resamples=n_resamples,
        vectorized=True,
        axis=-1,
        confidence_level=confidence_level,
        method=CI_METHOD,
        rng=rng,
    )
    ci = res.confidence_interval
    return median, float(ci.low), float(ci.high)


def holm(pvalues: Sequence[float] | np.ndarray) -> FloatArray:
    """Holm-Bonferroni adjusted p-values (m,), in the given order: the i-th smallest of the m
    valid p-values times (m - i + 1), made monotone and capped at 1. NaN entries (no test) stay
    NaN and do not count in m."""
    p = _reals("pvalues", pvalues)
    valid = ~np.isnan(p)
    if np.any((p[valid] < 0) | (p[valid] > 1)):
        raise InvalidArgumentError(f"pvalues must be in [0, 1] or NaN; got {p[valid & ((p < 0) | (p > 1))]}")
    out = np.full_like(p, math.nan)
    idx = np.flatnonzero(valid)
    order = idx[np.argsort(p[idx], kind="stable")]
    m = len(order)
    scaled = (m - np.arange(m)) * p[order]
    out[order] = np.minimum(np.maximum.accumulate(scaled), 1.0)
    return out


@dataclass(frozen=True)
class SurvivalCurve:
    """The fraction of trials not yet succeeded over time (Kaplan-Meier, failures censored at
    their timeout), as a right-continuous step function: ``remaining[i]`` holds from
    ``time_s[i]`` until ``time_s[i + 1]`` (plot with ``where="post"``).

    ``time_s`` (k,) starts at 0 and ends at the largest timeout; ``remaining`` (k,) in [0, 1]
    starts at 1. With one common timeout this is 1 - the ECDF of success times over all trials.
    """

    time_s: FloatArray
    remaining: FloatArray
    n: int
    n_succeeded: int
    timeout_s: float


def survival_curve(
    times: Sequence[float] | np.ndarray,
    succeeded: Sequence[bool] | np.ndarray,
    timeout: float | Sequence[float] | np.ndarray,
) -> SurvivalCurve:
    """The survival curve of time to success: ``times`` (n,) in s (a failure's own time is not
    used), ``succeeded`` (n,) bools, ``timeout`` in s (one for all, or (n,) per trial)."""
    t = _reals("times", times)
    ok = _bools("succeeded", succeeded)
    _same_length(t, ok, "times and succeeded")
    limit = np.broadcast_to(_reals("timeout", np.atleast_1d(np.asarray(timeout, dtype=float))), t.shape)
    if len(t) == 0:
        raise InvalidArgumentError("times must hold at least one trial; got none")
    if not np.all(np.isfinite(limit) & (limit > 0)):
        raise InvalidArgumentError(f"timeout must be finite and > 0 s; got {np.unique(limit)}")
    done = t[ok]
    if not np.all(np.isfinite(done) & (done >= 0) & (done <= limit[ok])):
        raise InvalidArgumentError("times of successes must be finite and in [0, timeout] s; got one outside")
    end = float(limit.max())
    if not ok.any():
        return SurvivalCurve(np.array([0.0, end]), np.array([1.0, 1.0]), len(t), 0, end)
    sf = stats.ecdf(stats.CensoredData(uncensored=done, right=limit[~ok])).sf
    steps = np.unique(done)  # the curve drops only where someone succeeds
    remaining = np.asarray(sf.evaluate(steps), dtype=np.float64)
    time_s = np.concatenate([[0.0], steps])
    frac = np.concatenate([[1.0], remaining])
    if steps[0] == 0.0:  # a success at t = 0: the curve starts below 1
        time_s, frac = time_s[1:], frac[1:]
    if time_s[-1] < end:
        time_s, frac = np.append(time_s, end), np.append(frac, frac[-1])
    return SurvivalCurve(time_s, frac, len(t), int(ok.sum()), end)
