"""Reward, policy selection and the planner config file."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from mind.core.state import S
from mind.planning.examples import ScenarioSegment, build_problem
from mind.planning.reward import (
    ContingencyPlanner,
    ContingencyPlannerConfig,
    RewardConfig,
    load_planner_config,
    tree_rewards,
)


def test_config_file_builds_validated_dataclasses() -> None:
    cfg = load_planner_config()
    assert isinstance(cfg, ContingencyPlannerConfig)
    assert cfg.ilqr.dynamics.dt_s == 0.2 and cfg.ilqr.limits.speed_max_mps == 8.0
    assert cfg.ilqr.limits.steer_max_rad == 0.2 and cfg.ilqr.limits.accel_min_mps2 == -6.0
    assert cfg.ilqr.solver.line_search_steps[0] == 1.0
    over = load_planner_config(overrides=["ilqr.costs.collision=50", "reward.lambda_eff=2"])
    assert over.ilqr.costs.collision == 50 and over.reward.lambda_eff == 2
    with pytest.raises(ValueError, match="(?s)ilqr.yaml.*collision_violation_prob"):
        load_planner_config(overrides=["ilqr.costs.collision_violation_prob=2.0"])
    with pytest.raises(ValueError, match="ilqr.yaml"):
        load_planner_config(overrides=["ilqr.costs.no_such_weight=1"])
    with pytest.raises(FileNotFoundError):
        load_planner_config("/nonexistent/ilqr.yaml")


def test_selection_prefers_the_policy_that_fits_its_scenarios() -> None:
    # policy 0: ego keeps speed although the side agent cuts in for sure (decision says go);
    # policy 1: the same scenario, but the ego decision yields. Policy 2's inputs are broken.
    go = [ScenarioSegment(-1, 5, 1.0, ego_speed_mps=7.0), ScenarioSegment(0, 20, 1.0, cut_in=True, ego_speed_mps=7.0)]
    yld = [ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 20, 1.0, cut_in=True, ego_speed_mps=3.0)]
    broken = [ScenarioSegment(-1, 25, 1.0)]
    problem = build_problem([*go, *[dataclasses.replace(s, parent=s.parent + 2 if s.parent >= 0 else -1) for s in yld],
                             *broken])
    ego_mean = problem.ego_mean.clone()
    ego_mean[problem.step_tree == 2] = float("nan")
    problem = dataclasses.replace(problem, ego_mean=ego_mean)
    planner = ContingencyPlanner(load_planner_config())
    sel = planner.plan(problem)
    assert sel.result.fallback.tolist() == [False, False, True]
    assert sel.best_tree in (0, 1)
    rewards = sel.rewards
    torch.testing.assert_close(rewards.total, rewards.safe + rewards.efficiency + rewards.comfort)
    assert rewards.safe[1] >= rewards.safe[0]  # yielding keeps more Mahalanobis margin
    torch.testing.assert_close(sel.first_control, sel.result.first_controls(problem)[sel.best_tree])
    # the selection reuses the solve's cost data; preparing them afresh gives the same rewards
    assert sel.result.targets is not None
    fresh = tree_rewards(problem, sel.result.states, sel.result.controls, planner.config.reward, planner.solver)
    torch.testing.assert_close(fresh.total, rewards.total, rtol=0, atol=0)
    assert sel.total_ms >= sel.solve_ms > 0
    # efficiency alone picks the faster policy, safety alone the yielding one
    only_eff = dataclasses.replace(planner.config.reward, lambda_safe=0.0, lambda_comf=0.0)
    only_safe = dataclasses.replace(planner.config.reward, lambda_eff=0.0, lambda_comf=0.0, safe_mahalanobis=6.0)
    fast = tree_rewards(problem, sel.result.states, sel.result.controls, only_eff, planner.solver).total[:2]
    safe = tree_rewards(problem, sel.result.states, sel.result.controls, only_safe, planner.solver).total[:2]
    v_end = [float(sel.result.states[problem.step_tree == b, S.V].mean()) for b in (0, 1)]
    assert int(torch.argmax(fast)) == int(torch.tensor(v_end).sub(7.0).abs().argmin())
    assert int(torch.argmax(safe)) == 1


def test_probability_weighting_of_rewards() -> None:
    problem = build_problem([ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 10, 0.9), ScenarioSegment(0, 10, 0.1)])
    planner = ContingencyPlanner(load_planner_config())
    res = planner.solver.solve(problem)
    flat = RewardConfig(prob_exponent=0.0)
    weighted = RewardConfig(prob_exponent=1.0)
    r_flat = tree_rewards(problem, res.states, res.controls, flat, planner.solver).efficiency
    r_w = tree_rewards(problem, res.states, res.controls, weighted, planner.solver).efficiency
    v = res.states[:, S.V]
    f_eff = -(v - problem.target_speed).abs() * flat.lambda_eff
    torch.testing.assert_close(r_flat[0], f_eff.sum())
    torch.testing.assert_close(r_w[0], (f_eff * problem.step_weight).sum())
    with pytest.raises(ValueError, match="reward.lambda_safe"):
        RewardConfig(lambda_safe=-1.0)


def test_decision_weight_trades_the_ego_decision_against_the_target_speed() -> None:
    """A slowing ego decision (5 m/s, target 8, road clear) pulls the plan down the more, the larger γ,
    over a grid around the optimiser's default that holds MIND's tuned γ as the config composes it
    (conf/planner/aime.yaml), and not at all without the term."""
    from hydra.utils import instantiate

    from mind.tasks.closed_loop import compose_closed_loop

    def gamma(name: str) -> float:
        cfg = compose_closed_loop([f"planner={name}", "predictor=constant_velocity"])
        return float(instantiate(cfg.planner.optim).ilqr.costs.decision)

    mind, default = gamma("aime"), load_planner_config().ilqr.costs.decision
    assert 0.0 <= mind <= 0.5  # the study's declared range (hydra/sweeper/optuna_planner.yaml)
    problem = build_problem([ScenarioSegment(-1, 25, 1.0, lead_speed_mps=10.0, ego_speed_mps=5.0)],
                            ego_speed_mps=8.0, target_speed_mps=8.0)

    def deficit(g: float) -> float:
        planner = ContingencyPlanner(load_planner_config(overrides=[f"ilqr.costs.decision={g}"]))
        return 8.0 - float(planner.plan(problem).result.states[:, S.V].mean())

    gammas = sorted({2 * default, default, mind, default / 2, 0.0}, reverse=True)
    d = [deficit(g) for g in gammas]
    # the larger gamma, the further below the target over the 5 s plan, and no pull at all without the term
    assert all(a > b for a, b in zip(d, d[1:])), dict(zip(gammas, d))
    assert abs(d[-1]) < 0.02, dict(zip(gammas, d))


def _nested_problem():
    """Tree 0: trunk -> (0.6: two grandchildren 0.3 / 0.3, 0.4: one leaf); tree 1: trunk -> 0.9 / 0.1."""
    return build_problem([
        ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 5, 0.6), ScenarioSegment(0, 15, 0.4),
        ScenarioSegment(1, 10, 0.3), ScenarioSegment(1, 10, 0.3),
        ScenarioSegment(-1, 5, 1.0), ScenarioSegment(5, 15, 0.9), ScenarioSegment(5, 15, 0.1),
    ])


def _brute_cvar(problem, step_reward: torch.Tensor, alpha: float) -> list[float]:
    """CVaR per tree by enumerating the leaves and their root-to-leaf paths in plain Python."""
    parent = problem.seg_parent.tolist()
    seg_of = problem.step_segment.tolist()
    out = []
    for b in range(problem.num_trees):
        segs = [n for n in range(problem.num_segments) if int(problem.seg_tree[n]) == b]
        leaves = [n for n in segs if n not in parent]
        paths = []
        for leaf in leaves:
            chain, n = set(), leaf
            while n >= 0:
                chain.add(n)
                n = parent[n]
            paths.append(sum(float(step_reward[s]) for s in range(problem.num_steps) if seg_of[s] in chain))
        probs = [float(problem.seg_prob[n]) for n in leaves]
        probs = [p / sum(probs) for p in probs]
        left, acc = alpha, 0.0
        for r, p in sorted(zip(paths, probs)):
            take = min(p, left)
            acc, left = acc + take * r, left - take
        out.append(acc / alpha)
    return out


@pytest.mark.parametrize("alpha", [0.05, 0.3, 0.5, 0.75, 1.0])
def test_cvar_weights_give_the_tail_mean_of_the_scenario_rewards(alpha: float) -> None:
    from mind.planning.ilqr.reduce import tree_sum
    from mind.planning.reward import scenario_tail_weights

    problem = _nested_problem()
    r = torch.randn(problem.num_steps, generator=torch.Generator().manual_seed(4), dtype=problem.dtype)
    w = scenario_tail_weights(problem, r, alpha)
    got = tree_sum(w * r, problem.step_tree, problem.num_trees)
    torch.testing.assert_close(got, torch.tensor(_brute_cvar(problem, r, alpha), dtype=problem.dtype))
    if alpha == 1.0:  # the whole mass: the probability-weighted sum over steps
        torch.testing.assert_close(w, problem.step_weight.to(w.dtype))


def test_cvar_at_one_is_the_expectation_and_a_lower_alpha_is_more_cautious() -> None:
    problem = _nested_problem()
    planner = ContingencyPlanner(load_planner_config())
    res = planner.solver.solve(problem)
    mean = tree_rewards(problem, res.states, res.controls, RewardConfig(prob_exponent=1.0), planner.solver)
    at_one = tree_rewards(problem, res.states, res.controls, RewardConfig(cvar_alpha=1.0), planner.solver)
    torch.testing.assert_close(at_one.total, mean.total)
    tail = tree_rewards(problem, res.states, res.controls, RewardConfig(cvar_alpha=0.2), planner.solver)
    torch.testing.assert_close(tail.total, tail.safe + tail.efficiency + tail.comfort)
    assert bool((tail.total <= mean.total + 1e-9).all())  # the worst 20 % of the mass is no better than the mean
    with pytest.raises(ValueError, match="reward.cvar_alpha"):
        RewardConfig(cvar_alpha=0.0)


def test_policy_log_prior_shifts_the_selection_by_kappa_log_p() -> None:
    # two policies over the same cut-in scenario: one goes at 7 m/s, one yields; the prior is the
    # policies' probability in the scenario tree, which Q (conditioned on each policy) never sees
    go = [ScenarioSegment(-1, 5, 1.0, ego_speed_mps=7.0), ScenarioSegment(0, 20, 1.0, cut_in=True, ego_speed_mps=7.0)]
    yld = [ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 20, 1.0, cut_in=True, ego_speed_mps=3.0)]
    problem = build_problem([*go, *[dataclasses.replace(s, parent=s.parent + 2 if s.parent >= 0 else -1) for s in yld]])
    base = load_planner_config()
    plain = ContingencyPlanner(base).plan(problem)
    q = plain.rewards.total
    worse = 1 - int(torch.argmax(q))
    # the prior that makes the lower-Q policy win: kappa * (log p_worse - log p_better) > Q gap
    p = torch.full((2,), 0.01, dtype=torch.float64)
    p[worse] = 0.99
    gap = float(q.max() - q[worse])
    kappa = 1.1 * gap / float(torch.log(p[worse] / p[1 - worse]))
    cfg = dataclasses.replace(base, reward=dataclasses.replace(base.reward, policy_log_prior=kappa))
    prior = ContingencyPlanner(cfg).plan(problem, policy_prob=p)
    assert prior.best_tree == worse
    torch.testing.assert_close(prior.rewards.total, q)  # the reward terms themselves are unchanged
    torch.testing.assert_close(prior.score, q + kappa * torch.log(p))  # what the policies were ranked by
    # kappa = 0 (the paper's selection) ignores any probabilities it is given
    zero = ContingencyPlanner(base).plan(problem, policy_prob=torch.zeros(2))
    assert zero.best_tree == plain.best_tree
    torch.testing.assert_close(zero.first_control, plain.first_control, rtol=0, atol=0)
    torch.testing.assert_close(zero.score, plain.rewards.total, rtol=0, atol=0)
    # half that weight is not enough; equal probabilities never change the selection
    half = dataclasses.replace(base, reward=dataclasses.replace(base.reward, policy_log_prior=kappa / 2.2))
    assert ContingencyPlanner(half).plan(problem, policy_prob=p).best_tree == 1 - worse
    assert ContingencyPlanner(cfg).plan(problem, policy_prob=torch.tensor([0.5, 0.5])).best_tree == 1 - worse
    with pytest.raises(ValueError, match="policy_prob"):
        ContingencyPlanner(cfg).plan(problem)
    with pytest.raises(ValueError, match="3 entries for 2"):
        ContingencyPlanner(cfg).plan(problem, policy_prob=torch.ones(3) / 3)
    with pytest.raises(ValueError, match="policy_log_prior"):
        RewardConfig(policy_log_prior=-1.0)
