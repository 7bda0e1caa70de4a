"""Interaction modality (homotopy classes) and merging on constructed geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mind.tree.modality import (
    angle_change_series,
    cumulative_angle_change,
    homotopy_classes,
    interaction_modality,
    merge_by_modality,
)

DELTA = math.pi / 6


def straight(start, velocity, steps, dt=0.1):
    t = np.arange(steps)[:, None] * dt
    return np.asarray(start, float)[None] + np.asarray(velocity, float)[None] * t


def scene(agent_paths, ego_path):
    return np.stack([ego_path, *agent_paths])[None]  # [1, A, T, 2]


def test_left_and_right_passes_differ_same_side_agrees():
    ego = straight((0, 0), (8, 0), 61)
    left = straight((40, 3.5), (-8, 0), 61)  # oncoming, passes on the ego's left
    left_far = straight((40, 5.0), (-6, 0), 61)  # same side, other offset and speed
    right = straight((40, -3.5), (-8, 0), 61)  # oncoming, passes on the right
    h = interaction_modality(scene([left, left_far, right], ego), np.ones(4, bool), DELTA)[0]
    assert h[0] == 0  # the ego's own column
    assert h[1] == h[2]
    assert h[1] != h[3]
    # the vector ego -> agent turns counter-clockwise by nearly pi on a left pass, clockwise on a right one
    assert h[1] == 6 and h[3] == -6
    dd = cumulative_angle_change(scene([left, right], ego))[0]
    np.testing.assert_allclose(dd[1], -dd[2], atol=1e-12)
    assert 0.8 * math.pi < dd[1] < math.pi


def test_class_is_independent_of_speed():
    ego = straight((0, 0), (5, 0), 241)
    slow = straight((60, 3.0), (-4, 0), 241)
    fast = straight((60, 3.0), (-12, 0), 241)
    h = interaction_modality(scene([slow, fast], ego), np.ones(3, bool), DELTA)[0]
    assert h[1] == h[2] == 6  # both passes complete: delta d close to pi
    # the same geometric paths sampled at a different rate give the same angle change
    coarse = scene([slow[::4]], ego[::4])
    fine = scene([slow], ego)
    np.testing.assert_allclose(cumulative_angle_change(coarse), cumulative_angle_change(fine), atol=1e-9)


def test_invariant_to_rigid_motion_and_wraps_through_pi():
    rng = np.random.default_rng(3)
    pos = np.cumsum(rng.normal(size=(2, 5, 30, 2)), axis=2)
    c, s = math.cos(2.0), math.sin(2.0)
    moved = pos @ np.array([[c, -s], [s, c]]).T + np.array([100.0, -7.0])
    np.testing.assert_allclose(cumulative_angle_change(pos), cumulative_angle_change(moved), atol=1e-9)
    # an agent directly behind crossing the +-pi line: small change, not 2*pi
    ego = np.zeros((3, 2))
    behind = np.array([[-10.0, 0.1], [-10.0, -0.1], [-10.0, 0.1]])
    dd = cumulative_angle_change(np.stack([ego, behind])[None])[0, 1]
    assert abs(dd) < 0.05


def test_invalid_agents_get_class_zero_and_series_matches_sum():
    ego = straight((0, 0), (8, 0), 40)
    left = straight((30, 3.5), (-8, 0), 40)
    pos = scene([left, left], ego)
    h = interaction_modality(pos, np.array([True, True, False]), DELTA)[0]
    assert h[1] != 0 and h[2] == 0
    series = angle_change_series(pos)
    np.testing.assert_allclose(series[..., -1], cumulative_angle_change(pos), atol=1e-12)


@pytest.mark.parametrize(
    ("dd", "expected"),
    [(0.0, 0), (DELTA * 0.49, 0), (DELTA * 0.51, 1), (-DELTA * 0.51, -1), (math.pi, 6), (-math.pi + 1e-9, -6)],
)
def test_homotopy_quantisation(dd, expected):
    assert homotopy_classes(np.array([dd]), DELTA)[0] == expected


def test_merge_conserves_probability_and_keeps_most_probable():
    modality = np.array([[0, 1], [0, 1], [0, -1], [0, 1], [0, -1]])
    prob = np.array([0.1, 0.3, 0.2, 0.15, 0.25])
    res = merge_by_modality(modality, prob)
    np.testing.assert_array_equal(res.keep, [1, 4])
    np.testing.assert_allclose(res.prob, [0.55, 0.45])
    assert math.isclose(res.prob.sum(), prob.sum())
    np.testing.assert_array_equal(res.group_of, [0, 0, 1, 0, 1])


def test_merge_only_within_groups():
    modality = np.array([[3], [3], [3], [0]])
    prob = np.array([0.2, 0.5, 0.1, 0.2])
    res = merge_by_modality(modality, prob, group=np.array([0, 0, 1, 1]))
    np.testing.assert_array_equal(res.keep, [1, 2, 3])
    np.testing.assert_allclose(res.prob, [0.7, 0.1, 0.2])
    empty = merge_by_modality(np.zeros((0, 2), int), np.zeros(0))
    assert empty.keep.size == 0
