"""ScenarioTree structure on a hand-built tree: topology, paths, policies, trajectories, checks."""

from __future__ import annotations

import numpy as np
import pytest

from mind.tree.scenario_tree import ScenarioTree, TreeError, renormalize_probabilities

A = 2


def hand_tree() -> ScenarioTree:
    """root -> n1 (0..4, branch) -> n3 (4..10), n4 (4..10); root -> n2 (0..10).

    Node means encode (node, step): x = 100 * node + absolute step, y = agent index.
    """
    parent = np.array([-1, 0, 0, 1, 1])
    depth = np.array([0, 1, 1, 2, 2])
    t_start = np.array([0, 0, 0, 4, 4])
    t_end = np.array([0, 4, 10, 10, 10])
    weight = np.array([1.0, 0.6, 0.4, 0.3, 0.1])
    s = 10
    steps = t_start[:, None] + 1 + np.arange(s)[None, :]  # [N, S]
    means = np.zeros((5, A, s, 2), np.float32)
    means[..., 0] = (100 * np.arange(5)[:, None, None] + steps[:, None, :]).astype(np.float32)
    means[..., 1] = np.arange(A)[None, :, None]
    span = (t_end - t_start)[:, None] > np.arange(s)[None]
    means *= span[:, None, :, None]
    covs = np.broadcast_to(np.eye(2, dtype=np.float32), (5, A, s, 2, 2)) * steps[:, None, :, None, None]
    return ScenarioTree(
        parent=parent,
        depth=depth,
        t_start=t_start,
        t_end=t_end,
        prob=renormalize_probabilities(parent, weight),
        means=means,
        covs=covs.astype(np.float32),
        mode=np.array([-1, 0, 1, 0, 1]),
        root_pose=np.zeros((A, 3)),
        agent_mask=np.ones(A, bool),
        agent_track_index=np.arange(A),
        origin=np.array([10.0, 20.0, 0.5]),
    ).validate()


def test_topology_and_probabilities():
    tree = hand_tree()
    np.testing.assert_array_equal(tree.leaves(), [2, 3, 4])
    np.testing.assert_array_equal(tree.children(1), [3, 4])
    np.testing.assert_array_equal(tree.policies(), [1, 2])
    np.testing.assert_allclose(tree.prob, [1.0, 0.6, 0.4, 0.45, 0.15])
    assert tree.total_leaf_probability() == pytest.approx(1.0)
    np.testing.assert_array_equal(tree.path(4), [0, 1, 4])
    np.testing.assert_array_equal(tree.path(2), [0, 2])
    np.testing.assert_array_equal(tree.paths(), [[0, 2, -1], [0, 1, 3], [0, 1, 4]])
    np.testing.assert_array_equal(tree.subtree_mask(1), [False, True, False, True, True])


def test_trajectories_concatenate_spans():
    tree = hand_tree()
    tr = tree.trajectories()
    assert tr.means.shape == (3, A, 10, 2)
    t = np.arange(1, 11)
    np.testing.assert_array_equal(tr.means[0, 0, :, 0], 200 + t)  # leaf 2 covers 1..10 itself
    expected_leaf4 = np.where(t <= 4, 100 + t, 400 + t)  # node 1 for steps 1..4, node 4 after
    np.testing.assert_array_equal(tr.means[2, 1, :, 0], expected_leaf4)
    np.testing.assert_array_equal(tr.means[2, 1, :, 1], 1.0)
    np.testing.assert_array_equal(tr.covs[2, 0, :, 0, 0], t)
    assert tr.valid.all()
    means, covs = tree.trajectory(3)
    np.testing.assert_array_equal(means[0, :, 0], np.where(t <= 4, 100 + t, 300 + t))
    part = tree.trajectories(np.array([1]))
    assert part.valid[0].sum() == 4


def test_policy_trees_are_conditioned_subtrees():
    tree = hand_tree()
    p0 = tree.policy_tree(0).validate()
    assert p0.num_nodes == 4 and p0.num_leaves == 2
    np.testing.assert_array_equal(p0.parent, [-1, 0, 1, 1])
    np.testing.assert_allclose(p0.prob, [1.0, 1.0, 0.75, 0.25])
    np.testing.assert_array_equal(p0.means[2], tree.means[3])
    p1 = tree.policy_tree(1).validate()
    assert p1.num_leaves == 1 and p1.prob[1] == pytest.approx(1.0)
    assert len(tree.policy_trees()) == 2
    with pytest.raises(IndexError):
        tree.policy_tree(2)


def test_leaf_modalities_use_full_paths():
    tree = hand_tree()
    mod = tree.leaf_modalities(np.pi / 6)
    assert mod.shape == (3, A)
    assert (mod[:, 0] == 0).all()  # the ego's own column


def test_validate_rejects_broken_trees():
    tree = hand_tree()
    bad_prob = tree.with_probabilities(tree.prob * np.array([1, 1, 1, 1, 2]))
    with pytest.raises(TreeError, match="probabilit"):
        bad_prob.validate()
    t_start = tree.t_start.copy()
    t_start[3] = 3
    with pytest.raises(TreeError, match="t_start"):
        ScenarioTree(**{**tree.__dict__, "t_start": t_start}).validate()
    parent = tree.parent.copy()
    parent[1] = 3
    with pytest.raises(TreeError, match="parents-first"):
        ScenarioTree(**{**tree.__dict__, "parent": parent}).validate()
    with pytest.raises(TreeError, match="root"):
        tree.select(np.array([False, True, True, True, True]))
    with pytest.raises(TreeError, match="parent"):
        tree.select(np.array([True, False, True, True, False]))


def test_renormalize_drops_mass_of_missing_siblings():
    # node 2 of the hand tree removed: policy 1 now holds all mass
    prob = renormalize_probabilities(np.array([-1, 0, 1, 1]), np.array([1.0, 0.6, 0.3, 0.1]))
    np.testing.assert_allclose(prob, [1.0, 1.0, 0.75, 0.25])
