"""Planners (MIND / NN+CP / BF-SRCH / MB+CP) behind the sim's Planner protocol, and the tree bridge."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest
import torch
from hydra.utils import instantiate

from mind.core.interfaces import Planner
from mind.core.state import S
from mind.data.features import FeatureConfig
from mind.data.index import ScenarioIndex
from mind.data.scenario import Tracks
from mind.data.synthetic import generate_scenario
from mind.model.baselines import ConstantVelocityConfig, ConstantVelocityPredictor
from mind.planning.model_based import ModelBasedConfig, ModelBasedPlanner, lane_paths, model_based_tree
from mind.planning.planners import BridgeConfig, NetworkTreePlanner
from mind.planning.planners.bridge import tree_to_problem
from mind.planning.reward import load_planner_config
from mind.sim.agent_config import AgentsConfig
from mind.sim.env import SimConfig, SimEnv
from mind.tasks.closed_loop import compose_closed_loop, split_planner_guard
from mind.tree import tree_preset
from mind.types import EGO_TRACK_ID

FEATURES = FeatureConfig(max_agents=24, max_lanes=64)
SYNTH_SIM = SimConfig(handover_time_s=4.9, episode_length_s=10.9, ego_box_offset_m=0.0)


@pytest.fixture(scope="module")
def optim():
    return load_planner_config(overrides=["ilqr.solver.max_iterations=6"])


@functools.cache
def _planner_cfg(name: str):
    """The bare planner node (its emergency guard, a wrapper, is tested in tests/planning/test_safety.py)."""
    return split_planner_guard(compose_closed_loop([f"planner={name}", "predictor=constant_velocity"]))[0]


def make_planner(name: str, net, optim) -> Planner:
    """The planner built from its conf/planner/<name>.yaml, with a fast solver and a tiny network."""
    part = instantiate(_planner_cfg(name))
    if name == "mb_cp":
        return part(optim=optim)
    tree = part.keywords["tree"]
    if name == "bf_srch":  # tiny depth: 2 levels of 2 s
        tree = replace(tree, max_depth=2, branch_interval_steps=20)
    return part(predictor=net, features=FEATURES, optim=optim, tree=tree)


def first_observation(scenario, cfg: SimConfig | None = None):
    env = SimEnv(scenario, cfg or SimConfig(), AgentsConfig())
    return env.observe(env.reset())


@pytest.fixture(scope="module")
def av2_observations(av2_samples_dir):
    idx = ScenarioIndex(av2_samples_dir)
    return [first_observation(idx.load_id(i)) for i in idx.scenario_ids]


def _check_output(out, obs) -> None:
    assert out.control.shape == (2,) and np.all(np.isfinite(out.control))
    assert out.trajectory is not None and np.all(np.isfinite(out.trajectory))
    # the plan starts at the observed ego state (map frame) and moves on from there
    np.testing.assert_allclose(out.trajectory[0, [S.X, S.Y]], obs.ego_state[[S.X, S.Y]], atol=1e-6)
    assert {t.name for t in out.timings} == {"tree_building", "trajectory_tree_optimisation", "selection"}
    assert all(t.seconds >= 0 for t in out.timings)


@pytest.mark.parametrize("name", ["aime", "nn_cp", "mb_cp", "bf_srch"])
def test_planners_on_av2_samples(name, tiny_net, optim, av2_observations):
    planner = make_planner(name, tiny_net, optim)
    assert isinstance(planner, Planner)
    for obs in av2_observations:
        planner.reset()
        out = planner.plan(obs)
        _check_output(out, obs)
        sel = planner.last.selection
        # the executed policy is the argmax of the rewards over the non-fallback trees
        score = torch.where(sel.result.fallback, torch.full_like(sel.rewards.total, -np.inf), sel.rewards.total)
        if bool(torch.isfinite(score).any()):
            assert sel.best_tree == int(torch.argmax(score))
        # its first control, within the actuation bounds
        first = sel.result.first_controls(sel.problem)[sel.best_tree].numpy()
        bridge = planner.bridge
        np.testing.assert_allclose(out.control, np.clip(first, [-bridge.max_jerk_mps3, -bridge.max_steer_rate_radps],
                                                        [bridge.max_jerk_mps3, bridge.max_steer_rate_radps]))
        # one trajectory tree per policy (root child) of the scenario tree
        assert sel.problem.num_trees == len(planner.last.tree.policies())


def _fuzz(scenario, mode: str):
    t = scenario.tracks
    cur = scenario.current_step
    e = scenario.ego_index
    if mode == "missing_history":
        valid = t.valid.copy()
        valid[:, : cur - 3] = False
        valid[np.arange(t.num_agents) % 2 == 1, : cur] = False
        return scenario.replace(tracks=replace(t, valid=valid))
    if mode == "single_frame":
        valid = np.zeros_like(t.valid)
        valid[:, cur] = t.valid[:, cur]
        valid[e] = t.valid[e]
        return scenario.replace(tracks=replace(t, valid=valid))
    if mode == "ego_only":
        keep = np.array([e])
    else:  # 300 agents: copies of the scene's agents shifted sideways
        reps = int(np.ceil(300 / t.num_agents))
        keep = np.tile(np.arange(t.num_agents), reps)[:300]
    shift = (np.arange(len(keep)) // t.num_agents)[:, None, None] * np.array([0.0, 7.0])
    ids = np.array([EGO_TRACK_ID if k == e and s == 0 else f"{t.track_ids[k]}-{i}" for i, (k, s) in
                    enumerate(zip(keep, np.arange(len(keep)) // t.num_agents))], dtype=object)
    ego_rows = np.flatnonzero(ids == EGO_TRACK_ID)
    tracks = Tracks(track_ids=ids, object_types=t.object_types[keep], categories=t.categories[keep],
                    positions=t.positions[keep] + shift, headings=t.headings[keep], velocities=t.velocities[keep],
                    valid=t.valid[keep])
    return scenario.replace(tracks=tracks, ego_index=int(ego_rows[0]), focal_index=int(ego_rows[0]))


@pytest.mark.parametrize("mode", ["missing_history", "single_frame", "ego_only", "many_agents"])
def test_planners_on_fuzzed_observations(mode, tiny_net, optim):
    scenario = _fuzz(generate_scenario("intersection", 11), mode)
    obs = first_observation(scenario, SYNTH_SIM)
    if mode == "many_agents":
        assert obs.scenario.tracks.num_agents == 300
    for name in ("aime", "nn_cp", "mb_cp"):
        planner = make_planner(name, tiny_net, optim)
        out = planner.plan(obs)
        _check_output(out, obs)
        if mode == "ego_only":  # nothing to avoid: no agent reaches the iLQR
            assert planner.last.policies.problem.agent_mean.shape[1] == 0


def test_ss_bridge_subsamples_the_leaf_trajectories(optim):
    """Single shot: K policies of one segment each; plan step j carries the tree's Gaussians at step 2j."""
    obs = first_observation(generate_scenario("intersection", 4), SYNTH_SIM)
    cv = ConstantVelocityPredictor(ConstantVelocityConfig(speed_factors=(0.5, 1.0, 1.5)))
    planner = NetworkTreePlanner(cv, tree_preset("ss", horizon_steps=50), optim, features=FEATURES)
    planner.plan(obs)
    tree, pol = planner.last.tree, planner.last.policies
    prob = pol.problem
    assert prob.num_trees == 3 and prob.num_layers == 25 and prob.num_steps == 75
    np.testing.assert_allclose(prob.step_weight.numpy(), 1.0)  # each policy is one certain scenario
    for b, node in enumerate(pol.policy_nodes):
        means, covs = tree.trajectory(int(node))
        steps = (prob.step_tree == b).nonzero().squeeze(1)
        order = prob.step_time[steps].argsort()
        ego = prob.ego_mean[steps[order]].numpy()
        np.testing.assert_allclose(ego, means[0, 1::2], atol=1e-5)
        np.testing.assert_allclose(prob.ego_cov[steps[order]].numpy(), covs[0, 1::2] + 1e-4 * np.eye(2), atol=1e-5)


def test_bridge_keeps_branches_and_conditions_on_the_policy(optim):
    """A model-based tree (trunk + scenarios per policy): every policy's leaves sum to 1 and every
    branch starts where its trunk ends."""
    scen = generate_scenario("intersection", 7)
    obs = first_observation(scen, SYNTH_SIM)
    cfg = ModelBasedConfig(branch_divergence_m=0.0, ego_lane_change_s=0.0)  # the fixed branch step; go, keep, yield
    from mind.planning.planners.bridge import route_window

    route = route_window(obs.route, obs.ego_state[:2], 10.0, 120.0, 48)
    tree = model_based_tree(obs, route, lane_paths(scen.map.lanes, cfg), cfg, 50)
    x0 = np.zeros(6)
    x0[S.V] = obs.ego_state[S.V]
    pol, _ = tree_to_problem(tree, x0, np.array([[-10.0, 0.0], [100.0, 0.0]]), 8.0, np.full((tree.num_agents, 2), 2.0),
                             0.2, BridgeConfig())
    prob = pol.problem
    assert prob.num_trees == 3  # go, keep, yield
    seg_tree = prob.seg_tree.numpy()
    leaves = np.setdiff1d(np.arange(prob.num_segments), prob.seg_parent.numpy())
    np.testing.assert_allclose(np.bincount(seg_tree[leaves], weights=prob.seg_prob.numpy()[leaves]), 1.0)
    trunk = prob.seg_parent.numpy() < 0
    assert np.all(prob.seg_num_steps.numpy()[trunk] == cfg.branch_step // 2)
    assert np.all(prob.seg_t_start.numpy()[~trunk] == cfg.branch_step // 2)
    assert np.all(prob.seg_t_start.numpy()[~trunk] + prob.seg_num_steps.numpy()[~trunk] == 25)


def test_model_based_hypotheses_follow_lanes_and_policies_order_speeds():
    scen = generate_scenario("intersection", 7)
    obs = first_observation(scen, SYNTH_SIM)
    cfg = ModelBasedConfig()
    from mind.planning.model_based import agent_hypotheses, ego_policies
    from mind.planning.planners.bridge import route_window

    paths = lane_paths(scen.map.lanes, cfg)
    hyp = agent_hypotheses(obs, paths, cfg, 50)
    np.testing.assert_allclose(hyp.prob.sum(1), 1.0)
    # standard deviations grow with time
    var = np.trace(hyp.covs, axis1=-2, axis2=-1)
    assert np.all(np.diff(var, axis=-1) > 0)
    route = route_window(obs.route, obs.ego_state[:2], 10.0, 120.0, 48)
    mu, _ = ego_policies(obs, route, cfg, 50)
    travelled = np.linalg.norm(mu[:, -1] - obs.ego_state[:2], axis=-1)
    go, keep, yld = travelled
    assert go >= keep - 1e-6 and keep >= yld - 1e-6
    # a moving vehicle's lane hypotheses keep it near a lane centerline for the first second
    lanes = paths.lane_xy.reshape(-1, 2)
    first_s = hyp.means[:, :, 9][hyp.prob > 0]
    near = np.linalg.norm(first_s[:, None] - lanes[None], axis=-1).min(1)
    assert np.median(near) < 3.0


def test_marc_scenarios_interacting_agents_capped_and_branching_at_divergence():
    """MARC-style options: key agents within the interaction radius, the most probable scenarios
    kept, and the trunk ending where the scenarios' key agents first part."""
    from dataclasses import replace as dc_replace

    from mind.planning.model_based import agent_hypotheses, ego_policies
    from mind.planning.model_based.hypotheses import mixture_moments
    from mind.planning.model_based.tree import _key_agents, _scenarios, branch_step
    from mind.planning.planners.bridge import route_window

    scen = generate_scenario("intersection", 7)
    obs = first_observation(scen, SYNTH_SIM)
    base = ModelBasedConfig(num_key_agents=4, hypotheses_per_key_agent=3, interaction_radius_m=0.0, max_scenarios=0,
                            branch_divergence_m=0.0, ego_lane_change_s=0.0)
    paths = lane_paths(scen.map.lanes, base)
    hyp = agent_hypotheses(obs, paths, base, 50)
    route = route_window(obs.route, obs.ego_state[:2], 10.0, 120.0, 48)
    ego_mu, _ = ego_policies(obs, route, base, 50)
    d = np.where(hyp.prob[:, :, None, None] > 0, np.linalg.norm(hyp.means[:, :, None] - ego_mu[None, None], axis=-1),
                 np.inf).min(axis=(1, 2, 3))
    radius = float(np.sort(d)[1]) + 1e-6  # exactly the two nearest agents are within it
    keys = _key_agents(hyp, ego_mu, dc_replace(base, interaction_radius_m=radius))
    np.testing.assert_array_equal(keys, np.argsort(d, kind="stable")[:2])
    assert len(_key_agents(hyp, ego_mu, base)) == 4  # no radius: the nearest num_key_agents
    mix_mu, mix_cov = mixture_moments(hyp.prob, hyp.means, hyp.covs)
    keys4 = _key_agents(hyp, ego_mu, base)
    all_p, all_mu, _ = _scenarios(hyp, keys4, mix_mu, mix_cov, base)
    top_p, top_mu, _ = _scenarios(hyp, keys4, mix_mu, mix_cov, dc_replace(base, max_scenarios=5))
    assert len(top_p) == 5 < len(all_p)
    np.testing.assert_allclose(top_p.sum(), 1.0)
    np.testing.assert_allclose(np.sort(top_p)[::-1], np.sort(all_p)[::-1][:5] / np.sort(all_p)[::-1][:5].sum())
    # divergence: the first step at which two scenarios hold a key agent more than the threshold apart
    spread = np.linalg.norm(all_mu[:, None, keys4] - all_mu[None, :, keys4], axis=-1).max(axis=(0, 1, 2))
    for threshold in (0.5, 2.0):
        tb = branch_step(all_mu, keys4, dc_replace(base, branch_divergence_m=threshold), 50)
        assert 1 <= tb <= 49 and spread[tb - 1] > threshold and np.all(spread[: tb - 1] <= threshold)
    assert branch_step(all_mu, keys4, base, 50) == base.branch_step
    assert branch_step(all_mu[:1], keys4, dc_replace(base, branch_divergence_m=1.0), 50) == 49  # one scenario
    tree = model_based_tree(obs, route, paths, dc_replace(base, branch_divergence_m=2.0, max_scenarios=5), 50)
    tb = branch_step(top_mu, keys4, dc_replace(base, branch_divergence_m=2.0), 50)  # of the 5 scenarios kept
    assert set(tree.t_end[tree.depth == 1].tolist()) == {tb} and (tree.depth == 2).sum() == 3 * 5
    with pytest.raises(ValueError, match="max_scenarios"):
        ModelBasedConfig(max_scenarios=-1)


def test_warm_start_shifts_the_previous_plan_by_the_elapsed_time(optim):
    obs = first_observation(generate_scenario("intersection", 4), SYNTH_SIM)
    planner = ModelBasedPlanner(optim)
    planner.plan(obs)
    ctrl = planner.memory.warm_controls
    assert ctrl is not None and ctrl.shape == (25, 2) and planner.memory.cycles == 1
    warm = planner._warm_start(obs.time_s + 0.2)  # one plan step later
    np.testing.assert_allclose(warm.controls[0, :-1].numpy(), ctrl[1:], atol=1e-12)
    half = planner._warm_start(obs.time_s + 0.1)
    np.testing.assert_allclose(half.controls[0, :-1].numpy(), 0.5 * (ctrl[:-1] + ctrl[1:]), rtol=1e-12, atol=1e-12)
    planner.reset()
    assert planner.memory.warm_controls is None and planner._warm_start(obs.time_s + 0.1) is None


def test_bad_bridge_values_name_the_key():
    with pytest.raises(ValueError, match="bridge.max_agents"):
        BridgeConfig(max_agents=-1)
    with pytest.raises(ValueError, match="model.profile_probs"):
        ModelBasedConfig(profile_probs=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="dt_s"):
        from mind.planning.planners.bridge import plan_ratio

        plan_ratio(0.15, 0.1)



def test_model_based_hypotheses_keep_the_offset_from_the_lane():
    # a vehicle moved 1.2 m sideways off its lane (as a car parked at the kerb) keeps that offset:
    # its lane hypotheses start at its position, not on the centerline 1.2 m away
    scen = generate_scenario("intersection", 7)
    obs = first_observation(scen, SYNTH_SIM)
    cfg = ModelBasedConfig()
    from mind.planning.model_based import agent_hypotheses

    paths = lane_paths(scen.map.lanes, cfg)
    tr, cur = obs.scenario.tracks, obs.scenario.current_step
    hyp = agent_hypotheses(obs, paths, cfg, 50)
    speed = np.linalg.norm(tr.velocities[hyp.track_index, cur], axis=-1)
    row = int(np.flatnonzero((speed > 3.0) & ((hyp.prob > 0).sum(1) >= 3) & (tr.object_types[hyp.track_index] == 0))[0])
    agent = int(hyp.track_index[row])
    gap0 = np.linalg.norm(hyp.means[row, :, 0] - tr.positions[agent, cur], axis=-1)
    heading = tr.headings[agent, cur]
    shift = 1.2 * np.array([-np.sin(heading), np.cos(heading)])
    positions = tr.positions.copy()
    positions[agent, cur] += shift
    moved = replace(obs, scenario=replace(obs.scenario, tracks=replace(tr, positions=positions)))
    hyp2 = agent_hypotheses(moved, paths, cfg, 50)
    row2 = int(np.flatnonzero(hyp2.track_index == agent)[0])
    gap = np.linalg.norm(hyp2.means[row2, :, 0] - positions[agent, cur], axis=-1)
    keep = hyp2.prob[row2] > 0
    np.testing.assert_allclose(gap[keep], gap0[keep], atol=0.1)  # as close as before the move
    # and the whole prediction moved sideways with it
    side = ((hyp2.means[row2] - hyp.means[row]) @ np.array([-np.sin(heading), np.cos(heading)]))[keep, :10]
    np.testing.assert_allclose(side, 1.2, atol=0.15)


def test_closed_loop_planner_takes_the_simulator_ego_box_offset():
    from mind.tasks.closed_loop import compose_closed_loop, planner_factory

    cfg = compose_closed_loop(["planner=mb_cp", "data=synthetic", "scenario=3"])
    suites = {name: instantiate(cfg.sim[name]) for name in ("av2", "synthetic")}
    assert suites["av2"].config.ego_box_offset_m == 1.4 and suites["synthetic"].config.ego_box_offset_m == 0.0
    for suite in suites.values():
        planner = planner_factory(cfg, lambda: None, suite.config.ego_box_offset_m)()
        costs = planner.contingency.config.ilqr.costs
        assert costs.ego_offset_m == suite.config.ego_box_offset_m
        # the middle circle sits on the simulator's box centre
        np.testing.assert_allclose(np.median(planner.contingency.solver.cost.circle_offsets), costs.ego_offset_m)
    # drawing data only where an episode is rendered (the task asks for it with overlay=render)
    assert planner.bridge.overlay
    assert not planner_factory(cfg, lambda: None, 0.0, overlay=False)().bridge.overlay


def test_input_budget_caps_the_network_input(tiny_net, optim, av2_observations):
    """The closed-loop planners read at most the budget's agents / map tokens (nearest kept)."""
    from mind.planning.planners import InputBudget

    paper = instantiate(_planner_cfg("aime")).keywords["inputs"]
    assert isinstance(paper, InputBudget) and paper.max_agents is paper.max_lanes is None  # the network's input
    assert paper.apply(FEATURES) == FEATURES
    part = instantiate(_planner_cfg("aime_input_budget"))
    budget = part.keywords["inputs"]
    # the row's caps (chosen in its study) lie below the network's own input
    network = FeatureConfig()
    assert isinstance(budget, InputBudget) and 2 <= budget.max_agents < network.max_agents
    assert 2 <= budget.max_lanes < network.max_lanes
    small = InputBudget(max_agents=8, max_lanes=12)
    assert small.apply(FEATURES).max_agents == min(8, FEATURES.max_agents)
    assert InputBudget(max_agents=10_000).apply(FEATURES).max_agents == FEATURES.max_agents  # never raised
    planner = part(predictor=tiny_net, features=FEATURES, optim=optim, inputs=small)
    obs = max(av2_observations, key=lambda o: o.scenario.tracks.num_agents)
    out = planner.plan(obs)
    _check_output(out, obs)
    tree = planner.last.tree
    assert tree.num_agents <= 8 < obs.scenario.tracks.num_agents
    with pytest.raises(ValueError, match="inputs.max_lanes"):
        InputBudget(max_lanes=1)


def test_marc_lane_change_policies_follow_their_own_lane_and_route():
    """Where the ego's lane has a neighbour, MB+CP adds a lane-change policy whose decision ends on the
    neighbour's centerline and whose trajectory tree follows the shifted route."""
    from dataclasses import replace as dc_replace

    from mind.planning.model_based.hypotheses import _ego_lane, lane_change_policies
    from mind.planning.planners.bridge import route_window

    cfg = ModelBasedConfig()
    found = None
    for seed in range(12):  # a street or highway scene whose ego lane has a neighbour
        for kind in ("highway", "street"):
            scen = generate_scenario(kind, seed)
            obs = first_observation(scen, SYNTH_SIM)
            paths = lane_paths(scen.map.lanes, cfg)
            own = _ego_lane(obs.ego_state[:2], float(obs.ego_state[3]), paths.lane_xy, cfg)
            if own >= 0 and max(scen.map.lanes.left_neighbors[own], scen.map.lanes.right_neighbors[own]) >= 0:
                found = scen, obs, paths, own
                break
        if found:
            break
    assert found is not None
    scen, obs, paths, own = found
    lanes = scen.map.lanes
    route = route_window(obs.route, obs.ego_state[:2], 10.0, 120.0, 48)
    mu, _, routes = lane_change_policies(obs, route, paths, cfg, 50)
    sides = [int(n) for n in (lanes.left_neighbors[own], lanes.right_neighbors[own]) if n >= 0]
    assert mu.shape == (len(sides), 50, 2) and routes.shape == (len(sides),) + route.shape
    dense = np.stack([np.interp(np.linspace(0, len(route) - 1, 2000), np.arange(len(route)), route[:, i]) for i in (0, 1)], -1)
    for k, lane in enumerate(sides):  # 5 s > the 3 s change: the decision ends one lane over, beside the route
        width = np.linalg.norm(lanes.centerlines.resample(200)[lane] - obs.ego_state[:2], axis=-1).min()
        assert 2.0 < width < 6.0
        assert abs(np.linalg.norm(dense - mu[k, -1], axis=-1).min() - width) < 0.75
        assert np.linalg.norm(dense - mu[k, 0], axis=-1).min() < 0.5  # it starts in the ego's lane
        np.testing.assert_allclose(routes[k, 0], route[0], atol=1e-6)  # unchanged behind the ego
    assert len(lane_change_policies(obs, route, paths, dc_replace(cfg, ego_lane_change_s=0.0), 50)[0]) == 0
    tree = model_based_tree(obs, route, paths, cfg, 50)
    assert len(tree.policies()) == 3 + len(sides) and tree.policy_route.shape == (3 + len(sides),) + route.shape
    x0 = np.zeros(6)
    x0[S.V] = obs.ego_state[S.V]
    pol, _ = tree_to_problem(tree, x0, np.array([[-10.0, 0.0], [100.0, 0.0]]), 8.0, np.full((tree.num_agents, 2), 2.0),
                             0.2, BridgeConfig())
    np.testing.assert_allclose(pol.problem.route.numpy(), tree.policy_route, atol=1e-9)  # each tree its own route
    assert model_based_tree(obs, route, paths, dc_replace(cfg, ego_lane_change_s=0.0), 50).policy_route is None


def test_network_planner_encodes_each_map_token_once_per_episode(tiny_net, optim, av2_observations):
    """The MIND planner keeps its map's token encodings from cycle to cycle (one cache per map and
    network, dropped by ``reset``), and its plan equals the plan of a planner without them."""
    from mind.model.map_cache import CachedMapPredictor

    obs = av2_observations[0]
    planner = make_planner("aime", tiny_net, optim)
    first = planner.plan(obs)
    cache = planner.memory.map_predictor
    assert isinstance(cache, CachedMapPredictor) and cache.net is tiny_net and cache.misses > 0
    misses = cache.misses
    planner.plan(obs)
    assert planner.memory.map_predictor is cache and cache.misses == misses  # nothing new to encode
    planner.reset()
    assert planner.memory.map_predictor is None
    plain = make_planner("aime", tiny_net, optim)
    plain.source.predictor = _Uncached(tiny_net)
    np.testing.assert_allclose(plain.plan(obs).control, first.control, atol=1e-4)


class _Uncached:
    """The network behind a plain callable: the planner cannot wrap it."""

    def __init__(self, net) -> None:
        self.net = net

    def __call__(self, inputs, use_route=True, num_steps=None):
        return self.net(inputs, use_route=use_route, num_steps=num_steps)


@pytest.mark.parametrize("name", ["aime", "nn_cp"])
def test_policy_log_prior_weighs_each_policy_by_its_tree_probability(name, tiny_net, optim, av2_observations):
    changed = 0
    for kappa in (25.0, 1e6):  # 1e6: the prior decides alone
        prior_optim = replace(optim, reward=replace(optim.reward, policy_log_prior=kappa))
        planner = make_planner(name, tiny_net, prior_optim)
        for obs in av2_observations:
            planner.reset()
            planner.plan(obs)
            last = planner.last
            sel = last.selection
            # each trajectory tree's first segment is the policy's root child in the scenario tree
            prob = sel.problem
            roots = [int(np.flatnonzero((prob.seg_tree.numpy() == b) & (prob.seg_parent.numpy() < 0))[0])
                     for b in range(prob.num_trees)]
            nodes = last.policies.segment_node[roots]
            np.testing.assert_array_equal(nodes, last.tree.policies())
            p = last.tree.prob[nodes]
            assert np.all(p > 0) and p.sum() == pytest.approx(1.0)
            fallback = sel.result.fallback.numpy()
            score = np.where(fallback, -np.inf, sel.rewards.total.numpy() + kappa * np.log(p))
            np.testing.assert_allclose(sel.score.numpy(), score)
            plain = np.where(fallback, -np.inf, sel.rewards.total.numpy())
            if np.isfinite(score).any():
                assert sel.best_tree == int(np.argmax(score))
                changed += int(np.argmax(plain)) != sel.best_tree
    assert changed  # on these observations the prior overrules the reward at least once
