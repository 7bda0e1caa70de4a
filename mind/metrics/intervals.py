"""Uncertainty of a table cell: 95 % intervals of shares and means, and paired comparisons.

* :func:`wilson_interval`: the Wilson score interval of a share ``k / n`` (collision shares);
* :func:`bootstrap_mean_interval`: the percentile bootstrap interval of a mean (avgSpd, rmsAcc);
* :func:`paired_share_test`: exact McNemar test of two planners' binary outcomes on the same
  seeds (only the discordant seeds count);
* :func:`paired_mean_test`: Wilcoxon signed-rank test of two planners' values on the same seeds;
* :func:`paired_ratio_difference`: paired bootstrap interval of the difference of two ratios of
  sums over the same units (Table I's actorCR6 = collided actors / actors, joint vs marginal on the
  same scenarios).

All delegate to :mod:`scipy.stats`.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from scipy import stats

LEVEL: Final[float] = 0.95
BOOTSTRAP_RESAMPLES: Final[int] = 2000


def wilson_interval(successes: int, trials: int, level: float = LEVEL) -> tuple[float, float]:
    """Wilson score interval of the share ``successes / trials``; ``(nan, nan)`` for no trials."""
    if trials <= 0:
        return math.nan, math.nan
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)


def bootstrap_mean_interval(values: np.ndarray, level: float = LEVEL, resamples: int = BOOTSTRAP_RESAMPLES,
                            seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of the finite ``values`` (seeded: the same values
    give the same interval); ``(nan, nan)`` with fewer than two values, the value itself when all agree."""
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return math.nan, math.nan
    if np.all(x == x[0]):
        return float(x[0]), float(x[0])
    res = stats.bootstrap((x,), np.mean, confidence_level=level, n_resamples=resamples, method="percentile",
                          random_state=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def paired_share_test(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided exact McNemar p-value for binary outcomes ``a``, ``b`` of the same seeds (1.0 when no
    seed differs)."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes need the same seeds: {a.shape} vs {b.shape}")
    only_a, only_b = int((a & ~b).sum()), int((~a & b).sum())
    if only_a + only_b == 0:
        return 1.0
    return float(stats.binomtest(only_a, only_a + only_b, 0.5).pvalue)


def paired_mean_test(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value for values ``a``, ``b`` of the same seeds (pairs with a
    non-finite value dropped; 1.0 when every pair is equal, nan with fewer than two pairs)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired values need the same seeds: {a.shape} vs {b.shape}")
    ok = np.isfinite(a) & np.isfinite(b)
    d = a[ok] - b[ok]
    if len(d) < 2:
        return math.nan
    if np.all(d == 0):
        return 1.0
    return float(stats.wilcoxon(a[ok], b[ok]).pvalue)


def paired_ratio_difference(num_a: np.ndarray, den_a: np.ndarray, num_b: np.ndarray, den_b: np.ndarray,
                            level: float = LEVEL, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0
                            ) -> tuple[float, float, float, float]:
    """``sum(num_a) / sum(den_a) - sum(num_b) / sum(den_b)`` over the same units (one row each, e.g.
    scenarios), its paired percentile bootstrap interval (units resampled together, seeded) and the
    two-sided bootstrap p-value ``2 min(P(d <= 0), P(d >= 0))``. Returns ``(diff, lo, hi, p)``; nan
    with fewer than two units or no denominator."""
    arrays = [np.asarray(x, dtype=np.float64) for x in (num_a, den_a, num_b, den_b)]
    if len({x.shape for x in arrays}) != 1 or arrays[0].ndim != 1:
        raise ValueError(f"paired ratios need one value per unit in each array: {[x.shape for x in arrays]}")
    ok = np.logical_and.reduce([np.isfinite(x) for x in arrays])
    na, da, nb, db = (x[ok] for x in arrays)
    if len(na) < 2 or da.sum() <= 0 or db.sum() <= 0:
        return math.nan, math.nan, math.nan, math.nan

    def diff(na, da, nb, db, axis=-1):
        return na.sum(axis) / np.maximum(da.sum(axis), 1e-300) - nb.sum(axis) / np.maximum(db.sum(axis), 1e-300)

    d = float(diff(na, da, nb, db))
    if np.all(na * db.sum() == nb * da.sum()) and np.all(da == db):  # no unit tells them apart
        return d, d, d, 1.0
    res = stats.bootstrap((na, da, nb, db), diff, paired=True, vectorized=True, confidence_level=level,
                          n_resamples=resamples, method="percentile", random_state=np.random.default_rng(seed))
    dist = res.bootstrap_distribution
    p = min(1.0, 2.0 * min(float(np.mean(dist <= 0)), float(np.mean(dist >= 0))))
    return d, float(res.confidence_interval.low), float(res.confidence_interval.high), p
