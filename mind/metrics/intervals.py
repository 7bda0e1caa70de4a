"""Uncertainty of a table cell: 95 % intervals of shares and means, and paired comparisons.

* :func:`wilson_interval`: the Wilson score interval of a share ``k / n`` (collision shares);
* :func:`bootstrap_mean_interval`: the percentile bootstrap interval of a mean (avgSpd, rmsAcc);
* :func:`paired_share_test`: exact McNemar test of two planners' binary outcomes on the same
  seeds (only the discordant seeds count);
* :func:`paired_mean_test`: Wilcoxon signed-rank test of two planners' values on the same seeds.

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
