"""Intervals and paired tests of table cells against closed forms and scipy's definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mind.metrics.intervals import (
    bootstrap_mean_interval,
    paired_mean_test,
    paired_share_test,
    wilson_interval,
)


def test_wilson_interval_matches_the_closed_form():
    for k, n in ((3, 100), (0, 50), (50, 50), (12, 300)):
        p, z = k / n, 1.959963984540054
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo, hi = wilson_interval(k, n)
        assert lo == pytest.approx(max(0.0, centre - half), abs=1e-9) and hi == pytest.approx(min(1.0, centre + half), abs=1e-9)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    # 5 vs 2 collisions in 100 episodes: the intervals overlap (the example)
    assert wilson_interval(2, 100)[1] > wilson_interval(5, 100)[0]


def test_bootstrap_interval_covers_the_mean_and_narrows_with_n():
    rng = np.random.default_rng(0)
    small, large = rng.normal(5.0, 1.0, 30), rng.normal(5.0, 1.0, 600)
    lo_s, hi_s = bootstrap_mean_interval(small)
    lo_l, hi_l = bootstrap_mean_interval(large)
    assert lo_s < small.mean() < hi_s and lo_l < large.mean() < hi_l
    assert (hi_l - lo_l) < 0.5 * (hi_s - lo_s)  # ~ 1 / sqrt(n)
    # about 2 * 1.96 * sigma / sqrt(n)
    assert hi_l - lo_l == pytest.approx(2 * 1.96 / math.sqrt(600), rel=0.2)
    assert bootstrap_mean_interval(small) == (lo_s, hi_s)  # seeded
    assert bootstrap_mean_interval(np.array([2.0, 2.0])) == (2.0, 2.0)
    assert all(math.isnan(v) for v in bootstrap_mean_interval(np.array([1.0, np.nan])))


def test_paired_tests_count_only_what_differs():
    a = np.zeros(300, bool)
    b = a.copy()
    b[:12] = True  # 12 seeds where only b collides
    assert paired_share_test(a, b) == pytest.approx(2 * 0.5**12)
    assert paired_share_test(a, a) == 1.0
    faster = np.linspace(5, 8, 50)
    assert paired_mean_test(faster + 0.3, faster) < 1e-6 and paired_mean_test(faster, faster) == 1.0
    with pytest.raises(ValueError, match="same seeds"):
        paired_share_test(a, b[:10])


def test_paired_ratio_difference_against_the_ratio_of_sums_and_a_manual_bootstrap() -> None:
    from mind.metrics.intervals import paired_ratio_difference

    rng = np.random.default_rng(1)
    actors = rng.integers(1, 12, 400).astype(float)
    joint = rng.binomial(actors.astype(int), 0.01).astype(float)
    marginal = rng.binomial(actors.astype(int), 0.04).astype(float)
    d, lo, hi, p = paired_ratio_difference(joint, actors, marginal, actors, resamples=4000)
    assert d == pytest.approx(joint.sum() / actors.sum() - marginal.sum() / actors.sum())
    # the same interval by resampling the scenarios by hand
    idx = rng.integers(0, len(actors), (4000, len(actors)))
    boot = joint[idx].sum(1) / actors[idx].sum(1) - marginal[idx].sum(1) / actors[idx].sum(1)
    assert lo == pytest.approx(np.quantile(boot, 0.025), abs=2e-3) and hi == pytest.approx(np.quantile(boot, 0.975), abs=2e-3)
    assert lo < d < hi < 0 and p < 0.01  # 1 % against 4 % on 400 scenarios: clearly apart
    same = paired_ratio_difference(joint, actors, joint, actors)
    assert same[0] == same[1] == same[2] == 0.0 and same[3] == 1.0
    noisy = paired_ratio_difference(joint[:20], actors[:20], rng.permutation(joint[:20]), actors[:20])
    assert noisy[1] <= 0.0 <= noisy[2] and noisy[3] > 0.05  # relabelled outcomes: no difference
    assert all(np.isnan(paired_ratio_difference(joint[:1], actors[:1], joint[:1], actors[:1])))
    with pytest.raises(ValueError, match="one value per unit"):
        paired_ratio_difference(joint, actors, joint[:-1], actors)
