"""Modality coverage: the share of reference rows found, and the rule for the counted agents."""

from __future__ import annotations

import numpy as np
import pytest

from mind.tree.coverage import ModalityAgentRule, coverage_of


def test_coverage_by_hand() -> None:
    reference = np.array([[0, 1, 0], [0, -1, 0], [0, 0, 2], [0, 1, 1]])
    own = np.array([[0, 1, 0], [0, 1, 0], [0, 0, 2], [0, 5, 5]])  # 2 of the 4 reference rows, one duplicate
    assert coverage_of(own, reference) == pytest.approx(0.5)
    assert coverage_of(reference, reference) == 1.0
    assert coverage_of(np.zeros((0, 3), dtype=np.int64), reference) == 0.0
    assert coverage_of(np.array([[0, 9, 9]]), reference) == 0.0
    with pytest.raises(ValueError, match="reference needs"):
        coverage_of(own, np.zeros((0, 3)))
    with pytest.raises(ValueError, match="do not match"):
        coverage_of(own[:, :2], reference)


def test_modality_agent_rule_keeps_near_moving_agents_nearest_first() -> None:
    t = np.arange(1, 11, dtype=np.float64)[:, None] * np.array([1.0, 0.0])  # ego drives +x, 1 m per step
    ego = t
    near_moving = t + np.array([0.0, 4.0])  # parallel at 4 m
    far_moving = t + np.array([0.0, 40.0])  # parallel at 40 m
    near_static = np.zeros_like(t) + np.array([5.0, 3.0])  # parked beside the path
    crossing = np.stack([np.full(10, 8.0), 20.0 - 2.0 * np.arange(1, 11)], -1)  # crosses the ego's path
    padded = t + np.array([0.0, 1.0])
    means = np.stack([ego, near_moving, far_moving, near_static, crossing, padded])[None]  # [1, 6, 10, 2]
    current = np.array([[0, 0], [0, 4], [0, 40], [5, 3], [8, 20], [0, 1]], dtype=np.float64)
    mask = np.array([True, True, True, True, True, False])
    got = ModalityAgentRule(radius_m=10.0, max_agents=None, min_displacement_m=2.0).select(means, current, mask)
    np.testing.assert_array_equal(got, [False, True, False, False, True, False])
    # cap 1: the nearest (the crossing agent reaches 2 m of the ego at step 10; the parallel one stays at 4 m)
    capped = ModalityAgentRule(radius_m=10.0, max_agents=1, min_displacement_m=2.0).select(means, current, mask)
    np.testing.assert_array_equal(capped, [False, False, False, False, True, False])
    with pytest.raises(ValueError, match="task.modality_agents.radius_m"):
        ModalityAgentRule(radius_m=0.0)
