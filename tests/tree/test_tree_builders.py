"""AIME / SS / BF-SRCH on one code path, with the analytic reference predictor.

The scene is a straight road placed in the map frame by a rigid motion, so the root frame, each
pseudo-observation's frame and the map frame all differ; the analytic predictor then has known
answers (straight constant-velocity paths, linearly growing sigma).
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
import torch
from tree_factory import CountingPredictor, ManeuverPredictor, road_route, road_scenario

from mind.data.features import FeatureConfig
from mind.tree import (
    AgentHistory,
    build_aime_tree,
    build_bf_tree,
    build_ss_tree,
    build_tree,
    root_observation_from_scenario,
    tree_preset,
)
from mind.tree.config import TreeConfig
from mind.tree.pseudo_history import pseudo_history

FEATURES = FeatureConfig(history_steps=20, max_lanes=8, lane_points=10, route_points=8)
# (x, y, vx, vy) in the road frame: ego, oncoming on the left, slower on the right, behind
AGENTS = [(0.0, 0.0, 8.0, 0.0), (30.0, 3.5, -8.0, 0.0), (20.0, -3.5, 6.0, 0.0), (-15.0, 0.0, 9.0, 0.0)]


@pytest.fixture(scope="module")
def root():
    return root_observation_from_scenario(road_scenario(AGENTS), FEATURES, route=road_route())


def softmax(x):
    e = np.exp(np.asarray(x, float) - np.max(x))
    return e / e.sum()


def test_root_inputs_match_the_builder_on_the_root_history(root):
    rebuilt = root.builder(root.history)
    for name in ("agent_hist", "agent_pose", "agent_mask", "lane_pose", "rpe", "route_points", "origin"):
        torch.testing.assert_close(getattr(rebuilt, name), getattr(root.inputs, name), atol=1e-4, rtol=0)


def test_ss_has_exactly_k_leaves_in_the_root_frame(root):
    logits = [0.0, 1.0, -0.5, 0.3, 0.0, 2.0]
    pred = CountingPredictor(ManeuverPredictor([0, 1, -1, 0, 0.5, -0.5], [0, 0, 0, 0.1, -0.1, 0.05], logits))
    res = build_ss_tree(pred, root)
    tree = res.tree.validate()
    assert tree.num_leaves == 6 and tree.max_depth == 1
    assert pred.batch_sizes == [1] and res.stats.network_calls == (1,)
    np.testing.assert_allclose(tree.prob[tree.leaves()], softmax(logits), atol=1e-6)
    assert (tree.t_end[1:] == 60).all()
    # mode 0 = constant velocity: the ego (root frame = its own pose) drives along +x at 8 m/s
    leaf0 = tree.leaves()[tree.mode[tree.leaves()] == 0][0]
    t = np.arange(1, 61) * 0.1
    np.testing.assert_allclose(tree.means[leaf0, 0, :, 0], 8.0 * t, atol=1e-3)
    np.testing.assert_allclose(tree.means[leaf0, 0, :, 1], 0.0, atol=1e-3)
    # every agent continues its own velocity in the root frame
    v_root = np.array([[a[2], a[3]] for a in AGENTS])
    cols = root.inputs.agent_track_index[0].numpy()
    expected = tree.root_pose[:, None, :2] + v_root[cols][:, None, :] * t[None, :, None]
    np.testing.assert_allclose(tree.means[leaf0], expected, atol=2e-3)


@pytest.mark.parametrize(("k", "depth"), [(4, 2), (3, 3)])
def test_bf_srch_without_pruning_has_k_pow_depth_leaves(root, k, depth):
    pred = CountingPredictor(ManeuverPredictor([0.0, 1.0, -1.0, 0.5][:k], [0.0, 0.1, -0.1, 0.0][:k]))
    cfg = tree_preset("bf_srch", max_depth=depth, horizon_steps=10 * depth + 5)
    res = build_bf_tree(pred, root, cfg)
    tree = res.tree.validate()
    assert tree.num_leaves == k**depth
    assert tree.max_depth == depth
    assert pred.batch_sizes == [k**d for d in range(depth)]
    np.testing.assert_allclose(tree.prob[tree.leaves()], 1.0 / k**depth, atol=1e-9)
    assert (tree.t_end[tree.leaves()] == 10 * depth + 5).all()
    # every branch happens exactly every 10 steps
    internal = np.flatnonzero(tree.num_children > 0)[1:]
    assert set(tree.t_end[internal] - tree.t_start[internal]) == {10}


def test_bf_chunking_gives_the_same_tree(root):
    pred = ManeuverPredictor([0.0, 1.0, -1.0], [0.0, 0.1, -0.1])
    big = build_bf_tree(pred, root, tree_preset("bf_srch", max_depth=3, horizon_steps=30, chunk_size=512))
    counting = CountingPredictor(pred)
    small = build_bf_tree(counting, root, tree_preset("bf_srch", max_depth=3, horizon_steps=30, chunk_size=4))
    assert counting.batch_sizes == [1, 3, 4, 4, 1]
    assert small.stats.network_calls == (1, 1, 3)
    np.testing.assert_allclose(small.tree.means, big.tree.means, atol=1e-5)
    np.testing.assert_array_equal(small.tree.parent, big.tree.parent)


def test_pseudo_observations_continue_straight_motion_and_accumulate_covariance(root):
    """K = 1 constant velocity: the concatenated path over 4 pseudo-observations is the straight line,
    and each node's covariance is its own plus its parent's at the branch time."""
    pred = ManeuverPredictor([0.0], [0.0], sigma0=0.1, sigma_rate=0.5)
    res = build_bf_tree(pred, root, tree_preset("bf_srch", max_depth=4, horizon_steps=40))
    tree = res.tree.validate()
    assert tree.num_leaves == 1 and tree.num_nodes == 5
    means, covs = tree.trajectory(int(tree.leaves()[0]))
    t = np.arange(1, 41) * 0.1
    v_root = np.array([[a[2], a[3]] for a in AGENTS])[root.inputs.agent_track_index[0].numpy()]
    expected = tree.root_pose[:, None, :2] + v_root[:, None, :] * t[None, :, None]
    np.testing.assert_allclose(means, expected, atol=5e-3)
    sig = (0.1 + 0.5 * np.arange(1, 11) * 0.1) ** 2  # own variance at span steps 1..10
    expected_var = np.concatenate([sig + d * sig[-1] for d in range(4)])
    np.testing.assert_allclose(covs[:, :, 0, 0], np.broadcast_to(expected_var, (4, 40)), rtol=1e-5)
    np.testing.assert_allclose(covs[:, :, 0, 1], 0.0, atol=1e-6)


def test_aime_issues_one_network_call_per_depth(root):
    pred = CountingPredictor(
        ManeuverPredictor([0.0, 1.0, -1.0], [0.0, 0.15, -0.15], [0.5, 0.0, 0.0], sigma0=0.1, sigma_rate=1.0)
    )
    cfg = tree_preset("aime", accumulate_covariance=False, route_deviation_m=None)
    res = build_aime_tree(pred, root, cfg)
    tree = res.tree.validate()
    # sigma(k) = 0.1 + 0.1 k: ratio to step 1 exceeds 9 first at k = 18 -> branches every 18 steps
    assert set(tree.t_end[tree.policies()]) == {18}
    depths = len(res.stats.network_calls)
    assert depths == 4  # nodes start at 0, 18, 36, 54; the last ones end at the horizon
    assert res.stats.network_calls == (1,) * depths
    assert len(pred.batch_sizes) == depths
    assert pred.batch_sizes == list(res.stats.nodes_predicted)
    assert tree.max_depth <= cfg.max_depth
    assert tree.total_leaf_probability() == pytest.approx(1.0)
    assert (tree.t_end[tree.leaves()] == 60).all()


def test_nodes_at_max_depth_that_would_branch_are_abandoned(root):
    # mode 0 never branches (slow sigma growth), mode 1 branches every 18 steps
    pred = ManeuverPredictor([0.0, 1.0], [0.0, 0.1], sigma0=0.1, sigma_rate=[0.05, 1.0])
    cfg = tree_preset("aime", max_depth=2, accumulate_covariance=False, merge=False, route_deviation_m=None, prob_floor=0.0)
    res = build_tree(pred, root, cfg)
    tree = res.tree.validate()
    assert res.stats.abandoned == 1
    assert tree.num_leaves == 2 and tree.max_depth == 2
    leaves = tree.leaves()
    np.testing.assert_array_equal(tree.mode[leaves], [0, 0])
    np.testing.assert_allclose(tree.prob[leaves], [0.5, 0.5])  # renormalised after the drop
    for d_max in (1, 2, 3, 4):
        deep = build_tree(pred, root, tree_preset("aime", max_depth=d_max, accumulate_covariance=False, route_deviation_m=None))
        assert deep.tree.validate().max_depth <= d_max


def test_all_abandoned_keeps_them_truncated(root, caplog):
    pred = ManeuverPredictor([0.0, 1.0], [0.0, 0.1], sigma0=0.1, sigma_rate=1.0)
    with caplog.at_level(logging.WARNING, logger="mind.tree.builder"):
        res = build_tree(pred, root, tree_preset("aime", max_depth=1, route_deviation_m=None))
    assert "abandoned" in caplog.text
    assert res.tree.validate().num_leaves == 2 and (res.tree.t_end[1:] == 60).all()


def test_merging_keeps_the_most_probable_and_adds_probability(root):
    # modes 0 and 1 are identical trajectories; mode 2 turns the ego left (other modality)
    logits = [0.0, math.log(2.0), 0.0]
    pred = ManeuverPredictor([0.0, 0.0, 0.0], [0.0, 0.0, 0.3], logits)
    res = build_ss_tree(pred, root, tree_preset("ss", merge=True))
    tree = res.tree.validate()
    assert res.stats.merged == 1 and tree.num_leaves == 2
    leaves = tree.leaves()
    np.testing.assert_array_equal(tree.mode[leaves], [1, 2])
    np.testing.assert_allclose(tree.prob[leaves], [0.75, 0.25], atol=1e-6)
    mods = tree.leaf_modalities(math.pi / 6)
    assert tuple(mods[0]) != tuple(mods[1])


def test_pruning_by_probability_floor_and_route(root):
    pred = ManeuverPredictor([0.0, 0.0, 1.0], [0.0, 0.02, 0.0], [0.0, 0.0, -10.0])
    res = build_ss_tree(pred, root, tree_preset("ss", prob_floor=1e-3))
    assert res.stats.pruned_prob == 1 and res.tree.num_leaves == 2
    np.testing.assert_allclose(res.tree.prob[res.tree.leaves()], [0.5, 0.5])

    turning = ManeuverPredictor([0.0, 0.0], [0.0, 0.4])  # mode 1 leaves the road (about 35 m off)
    res = build_ss_tree(turning, root, tree_preset("ss", route_deviation_m=10.0))
    assert res.stats.pruned_route == 1 and res.tree.num_leaves == 1
    assert res.tree.mode[res.tree.leaves()[0]] == 0
    off_road = root_observation_from_scenario(road_scenario(AGENTS), FEATURES, route=road_route(y=60.0))
    res = build_ss_tree(turning, off_road, tree_preset("ss", route_deviation_m=10.0))
    assert res.stats.prune_fallbacks == 1 and res.tree.num_leaves == 1  # the best one is kept
    assert res.stats.pruned_route == 1


def test_pseudo_history_shifts_and_appends_means():
    h, a, t_max = 5, 3, 8
    origin0 = np.array([50.0, -20.0, 0.5])
    rng = np.random.default_rng(0)
    hist = AgentHistory(
        positions=rng.normal(size=(1, a, h, 2)),
        headings=rng.normal(size=(1, a, h)),
        velocities=rng.normal(size=(1, a, h, 2)),
        valid=np.ones((1, a, h), bool),
    )
    hist.positions[0, 1, -1] = origin0[:2]  # agent 1 is now at the root origin ...
    hist.valid[0, 2, -1] = False  # agent 2 not observed now: its predicted steps stay invalid
    path = np.zeros((1, a, t_max, 2))
    path[0, :, :, 0] = np.arange(1, t_max + 1) * 1.0  # 10 m/s along the root x axis
    path[0, 1] = 0.0  # ... and stands still there
    cfg = TreeConfig()
    out = pseudo_history(hist, origin0, np.array([3]), path, cfg)
    c, s = math.cos(0.5), math.sin(0.5)
    to_map = lambda p: p @ np.array([[c, -s], [s, c]]).T + origin0[:2]  # noqa: E731
    np.testing.assert_allclose(out.positions[0, :, :2], hist.positions[0, :, 3:])
    np.testing.assert_allclose(out.positions[0, 0, 2:], to_map(path[0, 0, :3]))
    np.testing.assert_allclose(out.velocities[0, 0, 3:], np.broadcast_to([10 * c, 10 * s], (2, 2)), atol=1e-9)
    np.testing.assert_allclose(out.headings[0, 0, 3:], 0.5, atol=1e-12)  # motion direction
    # a standing agent keeps its last observed heading
    np.testing.assert_allclose(out.headings[0, 1, 3:], hist.headings[0, 1, -1])
    assert out.valid[0, :2].all() and not out.valid[0, 2, 2:].any()
    # steps after the latest window's end are never read (the fit and the heading fill are causal)
    later = path.copy()
    later[:, :, 3:] = np.nan
    two = np.array([3, 2])
    got = pseudo_history(hist, origin0, two, np.repeat(later, 2, 0), cfg)
    want = pseudo_history(hist, origin0, two, np.repeat(path, 2, 0), cfg)
    for name in ("positions", "headings", "velocities", "valid"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))


@pytest.mark.parametrize(("window", "heading_speed"), [(1, 0.5), (4, 0.5), (20, 0.5), (4, 50.0)])
def test_pseudo_history_last_steps_equal_the_whole_window_s(window, heading_speed):
    """``num_steps`` keeps the tail of every window: equal to the whole window's last steps, with
    unobserved root steps, several branch times, both velocity rules, a fit window longer than the
    history and headings held through slow predicted steps."""
    h, a, t_max = 12, 4, 9
    rng = np.random.default_rng(1)
    hist = AgentHistory(
        positions=rng.normal(size=(1, a, h, 2)) * 5,
        headings=rng.normal(size=(1, a, h)),
        velocities=rng.normal(size=(1, a, h, 2)),
        valid=rng.random((1, a, h)) > 0.2,
    )
    hist.valid[0, :, -1] = True
    t0 = np.array([1, 4, 4, 9])
    path = np.cumsum(rng.normal(size=(4, a, t_max, 2)), axis=2)
    cfg = TreeConfig(velocity_window_steps=window, min_heading_speed_mps=heading_speed)
    origin0 = np.array([3.0, -2.0, 0.3])
    whole = pseudo_history(hist, origin0, t0, path, cfg)
    for keep in (1, 3, h - 1, h):
        tail = pseudo_history(hist, origin0, t0, path, cfg, num_steps=keep)
        assert tail.num_steps == keep
        for name in ("positions", "headings", "velocities", "valid"):
            np.testing.assert_allclose(getattr(tail, name), getattr(whole, name)[:, :, h - keep:], atol=1e-12,
                                       err_msg=f"{name} keep={keep}")
    with pytest.raises(ValueError, match="num_steps"):
        pseudo_history(hist, origin0, t0, path, cfg, num_steps=h + 1)


@pytest.mark.parametrize("from_positions", [False, True])
def test_builder_on_a_shorter_history_gives_the_whole_window_s_last_steps(root, from_positions):
    """Asked for ``num_steps``, the builder makes inputs of that many steps from a history of that many,
    equal to the whole window's steps, but the first one when velocities come from position
    differences (it has no step before it): what a tree builder keeps one step more than its
    predictor reads for. Not asked, a shorter history is left-padded to the feature window."""
    from dataclasses import replace

    builder = replace(root.builder, cfg=replace(FEATURES, velocity_from_positions=from_positions))
    whole = builder(root.history)
    keep = 7
    hist = root.history
    short = AgentHistory(positions=hist.positions[:, :, -keep:], headings=hist.headings[:, :, -keep:],
                         velocities=hist.velocities[:, :, -keep:], valid=hist.valid[:, :, -keep:])
    part = builder(short, num_steps=keep)
    assert part.agent_hist.shape[2] == keep
    padded = builder(short)
    assert padded.agent_hist.shape[2] == FEATURES.history_steps and not padded.agent_hist[:, :, :-keep, 6].any()
    torch.testing.assert_close(part.agent_hist[:, :, 1:], whole.agent_hist[:, :, -keep + 1:], atol=1e-5, rtol=0)
    for name in ("agent_pose", "agent_mask", "rpe", "lane_points", "route_points", "origin"):
        torch.testing.assert_close(getattr(part, name), getattr(whole, name), atol=0, rtol=0)


def _straight_history(h: int, a: int, positions: np.ndarray) -> AgentHistory:
    """``a`` agents observed over ``h`` steps at ``positions [a, h, 2]`` (headings 0, map frame)."""
    return AgentHistory(
        positions=positions[None].copy(),
        headings=np.zeros((1, a, h)),
        velocities=np.zeros((1, a, h, 2)),
        valid=np.ones((1, a, h), bool),
    )


def test_pseudo_history_velocities_are_exact_for_constant_acceleration():
    """The causal degree-2 fit recovers v(t) = v0 + a t exactly, also where its window spans the
    observed history and the appended path; one-step differences lag by half a step."""
    h, t_max, dt = 12, 20, 0.1
    t = np.arange(-h + 1, t_max + 1) * dt  # observed steps -11..0, predicted 1..20
    x = 8.0 * t - 0.5 * 3.0 * t**2  # braking at 3 m/s^2 from 8 m/s
    xy = np.stack([x, np.zeros_like(x)], -1)
    hist = _straight_history(h, 1, xy[None, :h])
    path = xy[None, None, h:]  # root frame = map frame (origin 0)
    origin0 = np.zeros(3)
    out = pseudo_history(hist, origin0, np.array([t_max]), path, TreeConfig())
    v_true = 8.0 - 3.0 * t[t_max : t_max + h]  # the window now ends at step t_max
    np.testing.assert_allclose(out.velocities[0, 0, :, 0], v_true, atol=1e-9)
    np.testing.assert_allclose(out.velocities[0, 0, :, 1], 0.0, atol=1e-12)
    one = pseudo_history(hist, origin0, np.array([t_max]), path, TreeConfig(velocity_window_steps=1))
    np.testing.assert_allclose(one.velocities[0, 0, :, 0], v_true + 0.5 * 3.0 * dt, atol=1e-9)


def test_pseudo_history_standing_agent_with_jittering_means_keeps_its_heading():
    """Predicted means of a standing car jitter by centimetres from step to step; one-step
    differences make that a moving car with a random heading, the fitted velocity keeps it standing."""
    h, t_max = 10, 10
    hist = _straight_history(h, 1, np.zeros((1, h, 2)))
    hist.headings[:] = 1.2
    jitter = np.zeros((1, 1, t_max, 2))
    jitter[0, 0, :, 0] = 0.04 * (-1.0) ** np.arange(t_max)  # +-4 cm about the standing position
    jitter[0, 0, :, 1] = 0.02 * (-1.0) ** (np.arange(t_max) // 2)
    fitted = pseudo_history(hist, np.zeros(3), np.array([t_max]), jitter, TreeConfig())
    one = pseudo_history(hist, np.zeros(3), np.array([t_max]), jitter, TreeConfig(velocity_window_steps=1))
    assert np.linalg.norm(fitted.velocities[0, 0], axis=-1).max() < 0.5
    np.testing.assert_allclose(fitted.headings[0, 0], 1.2)
    assert np.linalg.norm(one.velocities[0, 0, 1:], axis=-1).min() > 0.5  # "moving" at >= 0.8 m/s
    assert np.abs(np.angle(np.exp(1j * (one.headings[0, 0, 1:] - 1.2)))).max() > 1.5  # swings round


def test_pseudo_history_falls_back_to_one_step_differences_next_to_unobserved_steps():
    h, t_max = 12, 6
    t = np.arange(-h + 1, t_max + 1) * 0.1
    xy = np.stack([5.0 * t, np.zeros_like(t)], -1)
    hist = _straight_history(h, 2, np.stack([xy[:h], xy[:h]]))
    hist.valid[0, 1, : h - 3] = False  # agent 1 appeared 3 steps ago
    hist.positions[0, 1, : h - 3] = np.nan  # what an unobserved step may hold
    path = np.stack([xy[h:], xy[h:]])[None]
    out = pseudo_history(hist, np.zeros(3), np.array([t_max]), path, TreeConfig())
    assert np.isfinite(out.velocities[0, :, -t_max:]).all()
    np.testing.assert_allclose(out.velocities[0, :, -t_max:, 0], 5.0, atol=1e-9)  # fitted (agent 0) and one-step (agent 1)
    with pytest.raises(ValueError, match="tree.velocity_fit_order"):
        TreeConfig(velocity_window_steps=3, velocity_fit_order=3)
    with pytest.raises(ValueError, match="tree.velocity_window_steps"):
        TreeConfig(velocity_window_steps=0)


def test_predictor_shorter_than_the_horizon_is_rejected(root):
    pred = ManeuverPredictor([0.0], [0.0], num_steps=30)
    with pytest.raises(ValueError, match="tree.horizon_steps"):
        build_ss_tree(pred, root)


def test_wrong_rule_for_the_method_is_rejected(root):
    pred = ManeuverPredictor([0.0], [0.0])
    with pytest.raises(ValueError, match="tree.branching"):
        build_aime_tree(pred, root, tree_preset("ss"))
    with pytest.raises(ValueError, match="tree.branching"):
        build_bf_tree(pred, root, tree_preset("aime"))


def test_branch_budget_expands_only_the_most_probable(root):
    """max_branch_nodes: per depth only the most probable scenarios branch; the others end at the
    horizon with their current prediction; probabilities still sum to one."""
    logits = [0.5, 0.0, -0.5]
    base = ManeuverPredictor([0.0, 1.0, -1.0], [0.0, 0.15, -0.15], logits, sigma0=0.1, sigma_rate=1.0)
    cfg = tree_preset("aime", accumulate_covariance=False, route_deviation_m=None, merge=False, prob_floor=0.0)
    full = build_aime_tree(CountingPredictor(base), root, cfg)
    pred = CountingPredictor(base)
    capped = build_aime_tree(pred, root, tree_preset("aime", accumulate_covariance=False, route_deviation_m=None, merge=False,
                                                     prob_floor=0.0, max_branch_nodes=2))
    tree = capped.tree.validate()
    assert pred.batch_sizes[0] == 1 and max(pred.batch_sizes[1:]) <= 2 < max(full.stats.nodes_predicted)
    assert capped.stats.capped > 0 and full.stats.capped == 0
    assert tree.total_leaf_probability() == pytest.approx(1.0)
    assert (tree.t_end[tree.leaves()] == 60).all()
    # at depth 1 the two most probable policies branch, the least probable one is a leaf
    pol = tree.policies()
    order = np.argsort(-tree.prob[pol])
    is_leaf = np.isin(pol, tree.leaves())
    assert not is_leaf[order[:2]].any() and is_leaf[order[2]]
    with pytest.raises(ValueError, match="tree.max_branch_nodes"):
        TreeConfig(max_branch_nodes=0)


def test_pseudo_observation_of_the_logged_future_is_the_later_real_observation():
    """Appending the logged future to the root history (as AIME appends predicted means) gives the
    history of the real observation 1 s later: same positions, validity and nearly the same
    velocities and headings (finite differences / motion direction vs the generator's states)."""
    from dataclasses import replace

    from mind.data.synthetic import generate_scenario
    from mind.tree import root_observation_from_scenario

    feats = FeatureConfig(max_agents=16, max_lanes=32, history_steps=20)
    sc = generate_scenario("intersection", 2_000_003)
    root = root_observation_from_scenario(sc, feats)
    shift = 10
    cur = sc.num_observed_steps - 1
    tracks = root.inputs.agent_track_index[0].numpy().astype(np.int64)
    o0 = root.inputs.origin[0].double().numpy()
    c, s = math.cos(o0[2]), math.sin(o0[2])
    gt = sc.tracks.positions[np.maximum(tracks, 0), cur + 1 : cur + 1 + shift]
    path = (gt - o0[:2]) @ np.array([[c, -s], [s, c]])  # map -> root frame
    pseudo = pseudo_history(root.history, o0, np.array([shift]), path[None], TreeConfig())
    later = root_observation_from_scenario(replace(sc, num_observed_steps=sc.num_observed_steps + shift), feats)
    later_tracks = later.inputs.agent_track_index[0].numpy().astype(np.int64)
    # agents observed throughout (both windows) and present in both observations
    steps = np.arange(cur + shift - feats.history_steps + 1, cur + shift + 1)
    both = [(a, int(np.flatnonzero(later_tracks == t)[0])) for a, t in enumerate(tracks)
            if t >= 0 and t in later_tracks and sc.tracks.valid[t, steps].all()]
    assert len(both) >= 3
    a, b = map(list, zip(*both))
    np.testing.assert_allclose(pseudo.positions[0, a], later.history.positions[0, b], atol=1e-9)
    assert pseudo.valid[0, a].all() and later.history.valid[0, b].all()
    dv = np.linalg.norm(pseudo.velocities[0, a] - later.history.velocities[0, b], axis=-1)
    assert dv.max() < 0.5 and dv.mean() < 0.1  # backward differences lag the states by half a step
    moving = np.linalg.norm(later.history.velocities[0, b], axis=-1) > 1.0
    dh = np.angle(np.exp(1j * (pseudo.headings[0, a] - later.history.headings[0, b])))
    assert np.abs(dh[moving]).max() < 0.1
