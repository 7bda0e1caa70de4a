"""Step-graph construction from segments: parents, layers, weights, round trip of per-step data."""

from __future__ import annotations

import dataclasses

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


def _with_agents() -> TrajectoryTreeProblem:
    rows = 2 + 3 + 1 + 4
    return TrajectoryTreeProblem.from_segments(
        x0=np.zeros((2, 6)), parent=[-1, 0, 0, -1], num_steps=[2, 3, 1, 4], prob=[1, 0.7, 0.3, 1],
        ego_mean=np.zeros((rows, 2)), ego_cov=np.tile(np.eye(2), (rows, 1, 1)), route=[[0, 0], [1, 0]],
        target_speed=5.0, agent_mean=np.ones((rows, 3, 2)), agent_cov=np.tile(np.eye(2), (rows, 3, 1, 1)),
    )


def _swap_parents(p: TrajectoryTreeProblem) -> dict:
    parent = p.step_parent.clone()
    late = int(torch.nonzero(p.step_time == 3)[0])
    parent[late] = int(torch.nonzero(p.step_time == 1)[0])  # two layers back
    return {"step_parent": parent}


def _other_tree(p: TrajectoryTreeProblem) -> dict:
    tree = p.step_tree.clone()
    tree[-1] = 1 - tree[-1]
    return {"step_tree": tree}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda p: {"ego_mean": p.ego_mean[:-1]}, r"ego_mean: shape"),
        (lambda p: {"agent_cov": p.agent_cov[:, :2]}, r"agent_cov: shape"),
        (lambda p: {"agent_valid": p.agent_valid.double()}, r"agent_valid: dtype"),
        (lambda p: {"step_parent": p.step_parent.double()}, r"step_parent: dtype"),
        (lambda p: {"target_speed": p.target_speed.float()}, r"target_speed: dtype"),
        (lambda p: {"route": p.route[:, :1]}, r"route: has 1 points"),
        (lambda p: {"layer_offsets": p.layer_offsets[:-1]}, r"layer_offsets"),
        (lambda p: {"step_time": p.step_time.flip(0)}, r"step_time: steps must be sorted"),
        (_swap_parents, r"step_parent: a step's parent"),
        (_other_tree, r"step_parent: a step's parent"),
        (lambda p: {"step_segment": p.step_segment + 10}, r"step_segment: index outside"),
        (lambda p: {"input_step": torch.zeros_like(p.input_step)}, r"input_step: must be a permutation"),
        (lambda p: {"dt_s": 0.0}, r"dt_s: must be > 0"),
        (lambda p: {"x0": p.x0[:, :4]}, r"x0: shape"),
        (lambda p: {"agent_heading": p.agent_heading.numpy()}, r"agent_heading: expected a torch.Tensor"),
    ],
    ids=["ego_mean-rows", "agent_cov-agents", "mask-dtype", "index-dtype", "float-dtype", "route-points",
         "layers", "time-order", "parent-two-layers-back", "parent-other-tree", "segment-range", "input-order",
         "dt", "state-dim", "not-a-tensor"],
)
def test_validate_names_the_malformed_field(change, message: str) -> None:
    good = _with_agents()
    assert good.validate() is good and good.to(dtype=torch.float32).validate().dtype == torch.float32
    bad = dataclasses.replace(good, **change(good))
    with pytest.raises(ValueError, match=f"TrajectoryTreeProblem.{message}"):
        bad.validate()
