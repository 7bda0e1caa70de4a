"""Table II metrics (modality coverage) and trees grown with the constant-velocity baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tree_factory import ManeuverPredictor, road_route, road_scenario

from mind.data.features import FeatureConfig
from mind.model.baselines import ConstantVelocityConfig, ConstantVelocityPredictor
from mind.tree import (
    build_aime_tree,
    build_bf_tree,
    build_ss_tree,
    distinct_modalities,
    modality_coverage,
    root_observation_from_scenario,
    tree_metrics,
    tree_preset,
)

DELTA = math.pi / 6
FEATURES = FeatureConfig(history_steps=20, max_lanes=8, lane_points=10, route_points=8)
AGENTS = [(0.0, 0.0, 8.0, 0.0), (30.0, 3.5, -8.0, 0.0), (12.0, 0.0, 8.0, 0.0), (-15.0, 0.0, 9.0, 0.0)]


@pytest.fixture(scope="module")
def root():
    return root_observation_from_scenario(road_scenario(AGENTS), FEATURES, route=road_route())


def test_coverage_of_a_tree_by_itself_and_by_a_subset(root):
    pred = ManeuverPredictor([0.0, 1.0, -1.0], [0.0, 0.3, -0.3])
    bf = build_bf_tree(pred, root, tree_preset("bf_srch", max_depth=2, horizon_steps=40)).tree
    ss = build_ss_tree(pred, root).tree
    assert modality_coverage(bf, bf, DELTA) == 1.0
    ref = distinct_modalities(bf, DELTA)
    own = distinct_modalities(ss, DELTA)
    expected = np.mean([any((r == o).all() for o in own) for r in ref])  # scalar reference
    assert modality_coverage(ss, bf, DELTA) == pytest.approx(expected)
    assert 0.0 < expected < 1.0  # turning branches reveal modalities the single shot misses
    assert modality_coverage(ss, ref, DELTA) == pytest.approx(expected)  # precomputed reference rows
    m = tree_metrics(build_ss_tree(pred, root), DELTA, reference=bf)
    rec = m.as_records()
    assert rec["tree/num_leaves"] == 3 and rec["tree/network_calls"] == 1
    assert rec["tree/coverage"] == pytest.approx(expected)


def test_coverage_rejects_trees_of_other_roots(root):
    pred = ManeuverPredictor([0.0], [0.0])
    other = root_observation_from_scenario(road_scenario(AGENTS[:3]), FEATURES, route=road_route())
    with pytest.raises(ValueError, match="agent columns"):
        modality_coverage(build_ss_tree(pred, root).tree, build_ss_tree(pred, other).tree, DELTA)


def test_trees_with_the_constant_velocity_baseline(root):
    cv = ConstantVelocityPredictor(ConstantVelocityConfig(speed_factors=(0.5, 1.0, 1.5)))
    ss = build_ss_tree(cv, root).tree.validate()
    assert ss.num_leaves == 3
    bf = build_bf_tree(cv, root, tree_preset("bf_srch", max_depth=3, horizon_steps=30)).tree.validate()
    assert bf.num_leaves == 27
    # the speed-factor-1 path through every depth is the straight constant-velocity line
    mid = bf.leaves()[np.all(bf.mode[bf.paths()[:, 1:]] == 1, axis=1)][0]
    means, _ = bf.trajectory(int(mid))
    t = np.arange(1, 31) * 0.1
    v = np.array([[a[2], a[3]] for a in AGENTS])[root.inputs.agent_track_index[0].numpy()]
    np.testing.assert_allclose(means, bf.root_pose[:, None, :2] + v[:, None] * t[None, :, None], atol=5e-3)
    res = build_aime_tree(cv, root, tree_preset("aime"))
    tree = res.tree.validate()
    assert tree.max_depth <= 5 and res.stats.network_calls == (1,) * len(res.stats.network_calls)


def test_coverage_restricted_to_some_agents(root):
    pred = ManeuverPredictor([0.0, 1.0, -1.0], [0.0, 0.3, -0.3])
    bf = build_bf_tree(pred, root, tree_preset("bf_srch", max_depth=2, horizon_steps=40)).tree
    ss = build_ss_tree(pred, root).tree
    none = np.zeros(bf.num_agents, bool)
    assert len(distinct_modalities(bf, DELTA, none)) == 1  # no column counts: one modality
    assert modality_coverage(ss, bf, DELTA, agents=none) == 1.0
    some = np.arange(bf.num_agents) == 1
    ref = {int(m[1]) for m in bf.leaf_modalities(DELTA)}  # scalar reference on the one column
    own = {int(m[1]) for m in ss.leaf_modalities(DELTA)}
    assert modality_coverage(ss, bf, DELTA, agents=some) == pytest.approx(len(ref & own) / len(ref))
