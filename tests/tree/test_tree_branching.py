"""Branching-time rules on constructed sigma sequences (exact expected t_b)."""

from __future__ import annotations

import numpy as np
import pytest

from mind.tree.branching import fixed_branch_times, max_sigma, no_branch_times, uncertainty_branch_times

T = 60


def test_ratio_crossing_at_an_even_step():
    # sigma = 1 + s at span entry s (absolute step t_start + 1 + s); ratio > 9 first at s = 9 -> t = 10
    sigma = np.stack([np.ones(T), 1.0 + np.arange(T)])[None]  # [1, 2, T]
    t_b = uncertainty_branch_times(sigma, np.ones(2, bool), np.array([0]), T, beta=9.0, check_stride_steps=2)
    assert t_b.tolist() == [10]


def test_odd_crossing_is_seen_at_the_next_check_step():
    # t_start = 1: ratio > 9 first at s = 9 -> absolute step 11 (odd) -> checked at 12
    sigma = (1.0 + np.arange(T))[None, None]
    t_b = uncertainty_branch_times(sigma, np.ones(1, bool), np.array([1]), T, beta=9.0, check_stride_steps=2)
    assert t_b.tolist() == [12]
    t_b3 = uncertainty_branch_times(sigma, np.ones(1, bool), np.array([1]), T, beta=9.0, check_stride_steps=3)
    assert t_b3.tolist() == [12]  # multiples of 3 after step 11
    t_b5 = uncertainty_branch_times(sigma, np.ones(1, bool), np.array([1]), T, beta=9.0, check_stride_steps=5)
    assert t_b5.tolist() == [15]


def test_ratio_equal_to_beta_does_not_branch_and_horizon_bounds():
    sigma = np.full((3, 1, T), 1.0)
    sigma[0, 0, 9:] = 9.0  # exactly beta: no branch
    sigma[1, 0, 40:] = 9.5  # exceeds from absolute step 51 on (t_start 10) -> 52
    sigma[2, 0, 48:] = 20.0  # t_start 10: exceeds from step 59 on, but only t < T = 60 is checked -> none
    t_b = uncertainty_branch_times(sigma, np.ones(1, bool), np.array([0, 10, 10]), T, 9.0, 2)
    assert t_b.tolist() == [T, 52, T]


def test_invalid_agents_are_ignored_and_rule_is_vectorised():
    rng = np.random.default_rng(0)
    c, a = 40, 4
    growth = rng.uniform(0.05, 0.5, size=(c, a))
    sigma = 0.2 + growth[..., None] * np.arange(T)[None, None]  # [C, A, T]
    valid = rng.uniform(size=(c, a)) < 0.7
    valid[:, 0] = True
    t_start = rng.integers(0, 20, size=c) * 2
    t_b = uncertainty_branch_times(sigma, valid, t_start, T, 9.0, 2)
    for i in range(c):  # reference: the scalar rule, one candidate at a time
        expected = T
        for t in range(t_start[i] + 1, T):
            s = t - t_start[i] - 1
            if t % 2 == 0 and max(sigma[i, j, s] / sigma[i, j, 0] for j in range(a) if valid[i, j]) > 9.0:
                expected = t
                break
        assert t_b[i] == expected
    huge = sigma.copy()
    huge[:, 3] = 1e6 * np.arange(1, T + 1)
    masked = valid.copy()
    masked[:, 3] = False
    np.testing.assert_array_equal(
        uncertainty_branch_times(huge, masked, t_start, T, 9.0, 2),
        uncertainty_branch_times(sigma, masked, t_start, T, 9.0, 2),
    )


def test_fixed_and_no_branching():
    np.testing.assert_array_equal(fixed_branch_times(np.array([0, 10, 40, 50]), 60, 10), [10, 20, 50, 60])
    np.testing.assert_array_equal(no_branch_times(np.array([0, 30]), 60), [60, 60])


@pytest.mark.parametrize("theta", [0.0, 0.7, 2.0])
def test_max_sigma_is_the_largest_axis(theta):
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    cov = rot @ np.diag([4.0, 0.25]) @ rot.T
    assert max_sigma(cov[None])[0] == pytest.approx(2.0)
