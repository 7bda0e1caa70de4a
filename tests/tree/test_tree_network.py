"""Smoke test: trees grown with a tiny randomly initialised ScenePredictor on a real AV2 sample."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tree_factory import CountingPredictor

from mind.data.av2 import load_scenario
from mind.data.features import FeatureConfig
from mind.model.network import NetworkConfig, ScenePredictor
from mind.tree import (
    build_aime_tree,
    build_bf_tree,
    root_observation_from_scenario,
    tree_preset,
)

FEATURES = FeatureConfig(max_agents=12, max_lanes=32)


@pytest.fixture(scope="module")
def av2_root(av2_samples_dir):
    scenario = load_scenario(sorted(p for p in av2_samples_dir.iterdir() if p.is_dir())[0])
    return root_observation_from_scenario(scenario, FEATURES)


@pytest.fixture(scope="module")
def tiny_net():
    torch.manual_seed(0)
    cfg = NetworkConfig(
        d_model=32, d_edge=16, num_heads=2, num_fusion_layers=1, d_ffn=64, num_neighbors=0, agent_channels=(16, 32),
        lane_hidden=32,
    )
    return ScenePredictor(cfg).eval()


def test_aime_with_the_network_makes_one_call_per_depth(av2_root, tiny_net):
    counting = CountingPredictor(tiny_net)
    # a low beta makes the untrained network's slowly growing sigma trigger branching
    cfg = tree_preset("aime", beta=2.0, max_depth=3, merge=False)
    res = build_aime_tree(counting, av2_root, cfg)
    tree = res.tree.validate()
    depths = len(res.stats.network_calls)
    assert depths >= 2
    assert res.stats.network_calls == (1,) * depths
    assert counting.batch_sizes == list(res.stats.nodes_predicted)
    k = tiny_net.config.num_modes
    assert all(1 <= b <= k * a for a, b in zip(counting.batch_sizes, counting.batch_sizes[1:]))
    assert tree.max_depth <= 3
    assert tree.total_leaf_probability() == pytest.approx(1.0)
    assert np.isfinite(tree.means).all() and np.isfinite(tree.covs).all()
    np.testing.assert_array_equal(tree.agent_track_index, av2_root.inputs.agent_track_index[0].numpy())


def test_bf_with_the_network_has_k_pow_depth_leaves(av2_root, tiny_net):
    res = build_bf_tree(tiny_net, av2_root, tree_preset("bf_srch", max_depth=2, horizon_steps=20))
    assert res.tree.validate().num_leaves == tiny_net.config.num_modes**2
    assert res.stats.network_calls == (1, 1)


def test_aime_tree_is_the_same_with_the_map_encodings_kept(av2_root, tiny_net):
    """The planner's predictor keeps map-token encodings across calls: on a real map the AIME tree,
    built twice (a second planning cycle), matches the plain network's tree to float tolerance and
    the second build encodes no map token."""
    from mind.model.map_cache import CachedMapPredictor

    cfg = tree_preset("aime", beta=2.0, max_depth=3, merge=False)
    cached = CachedMapPredictor(tiny_net)
    with torch.no_grad():
        plain = build_aime_tree(tiny_net, av2_root, cfg).tree
        first = build_aime_tree(cached, av2_root, cfg).tree
        misses = cached.misses
        second = build_aime_tree(cached, av2_root, cfg).tree
    assert cached.misses == misses and cached.hits > 0
    for tree in (first, second):
        assert tree.num_nodes == plain.num_nodes
        np.testing.assert_allclose(tree.means, plain.means, atol=1e-4)
        np.testing.assert_array_equal(tree.parent, plain.parent)
        np.testing.assert_allclose(tree.prob, plain.prob, atol=1e-5)


def test_aime_tree_is_the_same_when_the_frame_transform_works_scene_by_scene(av2_root, tiny_net, monkeypatch):
    """The builder moves the predictions into the root frame a few scenes at a time; the tree is the
    same, bit for bit, as with the whole batch in one pass."""
    import mind.tree.builder as builder

    cfg = tree_preset("aime", beta=2.0, max_depth=3, merge=False)
    with torch.no_grad():
        monkeypatch.setattr(builder, "TRANSFORM_CHUNK_VALUES", 1 << 40)
        whole = build_aime_tree(tiny_net, av2_root, cfg).tree
        monkeypatch.setattr(builder, "TRANSFORM_CHUNK_VALUES", 1)
        chunked = build_aime_tree(tiny_net, av2_root, cfg).tree
    assert chunked.num_nodes == whole.num_nodes > 7
    np.testing.assert_array_equal(chunked.parent, whole.parent)
    np.testing.assert_array_equal(chunked.means, whole.means)
    np.testing.assert_array_equal(chunked.covs, whole.covs)


def test_aime_tree_is_the_same_when_only_the_read_history_is_built(av2_root):
    """A network that reads the last 20 history steps declares it (``history_read_steps``); the builder
    then computes pseudo-observations of 21 steps instead of the feature window's 50, and the tree
    equals the one built from whole windows (the same network behind a wrapper that declares nothing)."""
    torch.manual_seed(0)
    net = ScenePredictor(NetworkConfig(
        d_model=32, d_edge=16, num_heads=2, num_fusion_layers=1, d_ffn=64, num_neighbors=0, agent_channels=(16, 32),
        lane_hidden=32, history_steps=20,
    )).eval()
    assert net.history_read_steps == 20 and av2_root.history.num_steps == FEATURES.history_steps > 21
    steps_seen = []
    orig = net.forward

    def recording(inputs, *args, **kwargs):
        steps_seen.append(inputs.agent_hist.shape[2])
        return orig(inputs, *args, **kwargs)

    net.forward = recording
    hidden = CountingPredictor(net)  # no history_read_steps: whole windows
    assert getattr(hidden, "history_read_steps", None) is None
    cfg = tree_preset("aime", beta=2.0, max_depth=3, merge=False)
    with torch.no_grad():
        full = build_aime_tree(hidden, av2_root, cfg).tree
        whole_steps, steps_seen[:] = list(steps_seen), []
        short = build_aime_tree(net, av2_root, cfg).tree
    assert len(whole_steps) >= 2 and set(whole_steps) == {FEATURES.history_steps}
    assert steps_seen[0] == FEATURES.history_steps and set(steps_seen[1:]) == {21}  # the root, then depths
    assert short.num_nodes == full.num_nodes
    np.testing.assert_array_equal(short.parent, full.parent)
    np.testing.assert_allclose(short.means, full.means, atol=1e-4)
    np.testing.assert_allclose(short.prob, full.prob, atol=1e-6)
