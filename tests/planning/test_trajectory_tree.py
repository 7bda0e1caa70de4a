"""Step-graph construction from segments: parents, layers, weights, round trip of per-step data."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mind.planning.examples import ScenarioSegment, build_problem
from mind.planning.trajectory_tree import TrajectoryTreeProblem


def _two_trees() -> TrajectoryTreeProblem:
    # tree 0: trunk 2 steps -> children of 3 and 1 steps; tree 1: a chain of 4 steps
    segs = [ScenarioSegment(-1, 2, 1.0), ScenarioSegment(0, 3, 0.7), ScenarioSegment(0, 1, 0.3), ScenarioSegment(-1, 4, 1.0)]
    return build_problem(segs)


def test_step_graph_structure() -> None:
    p = _two_trees()
    assert p.num_trees == 2 and p.num_steps == 2 + 3 + 1 + 4 and p.num_layers == 5
    assert p.layer_offsets == (0, 2, 4, 7, 9, 10)  # per time: 2, 2, 3, 2, 1 steps
    parent, time, tree = p.step_parent, p.step_time, p.step_tree
    # every step's parent is one time step earlier and in the same tree
    has = parent >= 0
    assert torch.equal(time[parent[has]] + 1, time[has])
    assert torch.equal(tree[parent[has]], tree[has])
    assert torch.equal(time[~has], torch.ones_like(time[~has]))
    # the two branches of tree 0 hang off the last trunk step
    seg = p.step_segment
    first_of_children = [int(torch.nonzero((seg == s) & (time == 3))[0]) for s in (1, 2)]
    trunk_end = int(torch.nonzero((seg == 0) & (time == 2))[0])
    assert all(int(parent[i]) == trunk_end for i in first_of_children)
    # probabilities weight the steps; the trunk weighs 1
    np.testing.assert_allclose(p.step_weight[seg == 1].numpy(), 0.7)
    assert torch.equal(p.leaf_counts(), torch.tensor([2, 1]))
    assert p.seg_t_start.tolist() == [0, 2, 2, 0]


def test_per_step_rows_round_trip() -> None:
    rows = 2 + 3 + 1 + 4
    ego_mean = np.arange(rows * 2, dtype=np.float64).reshape(rows, 2)
    p = TrajectoryTreeProblem.from_segments(
        x0=np.zeros((2, 6)), parent=[-1, 0, 0, -1], num_steps=[2, 3, 1, 4], prob=[1, 0.7, 0.3, 1],
        ego_mean=ego_mean, ego_cov=np.tile(np.eye(2), (rows, 1, 1)), route=[[0, 0], [1, 0]], target_speed=5.0,
    )
    np.testing.assert_array_equal(p.ego_mean[p.input_step].numpy(), ego_mean)
    assert p.agent_mean.shape == (rows, 0, 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"parent": [-1, 2, 0]}, "parent\\[1\\]"),
        ({"num_steps": [2, 0, 1]}, "num_steps"),
        ({"prob": [1.0, 1.5, 0.2]}, "prob"),
        ({"x0": np.zeros((2, 6))}, "x0 must be"),
        ({"ego_mean": np.zeros((3, 2))}, "ego_mean must be"),
        ({"route": np.zeros((1, 2))}, "route must be"),
    ],
)
def test_bad_input_names_the_argument(kwargs: dict, message: str) -> None:
    base = dict(
        x0=np.zeros(6), parent=[-1, 0, 0], num_steps=[2, 1, 1], prob=[1.0, 0.5, 0.5],
        ego_mean=np.zeros((4, 2)), ego_cov=np.tile(np.eye(2), (4, 1, 1)), route=[[0, 0], [10, 0]], target_speed=3.0,
    )
    base.update(kwargs)
    with pytest.raises(ValueError, match=message):
        TrajectoryTreeProblem.from_segments(**base)
