"""The MB+CP scenario tree (:mod:`mind.planning.model_based`): scenarios from the key agents'
hypotheses and, per ego policy, a trunk node and one child per scenario, in the root scene frame."""

from __future__ import annotations

import math

import numpy as np

from mind.core.interfaces import Observation
from mind.planning.model_based.config import ModelBasedConfig
from mind.planning.model_based.hypotheses import (
    AgentHypotheses,
    agent_hypotheses,
    ego_policies,
    lane_change_policies,
    mixture_moments,
)
from mind.planning.model_based.lanes import LanePaths
from mind.tree.scenario_tree import ScenarioTree
from mind.types import DT_S


def _key_agents(hyp: AgentHypotheses, ego_mu: np.ndarray, cfg: ModelBasedConfig) -> np.ndarray:
    """Indices ``[K]`` of the key agents: of those whose hypothesis means come nearest to any ego
    policy's means ``ego_mu [P, T, 2]`` at the same step, at most ``num_key_agents``, nearest first,
    and only those within ``interaction_radius_m`` when it is > 0."""
    a = len(hyp.track_index)
    if a and cfg.num_key_agents > 0:
        d = np.linalg.norm(hyp.means[:, :, None] - ego_mu[None, None], axis=-1)  # [A, H, P, T]
        d = np.where(hyp.prob[:, :, None, None] > 0, d, np.inf).min(axis=(1, 2, 3))
        if cfg.interaction_radius_m > 0:
            d = np.where(d <= cfg.interaction_radius_m, d, np.inf)
        keys = np.argsort(d, kind="stable")[: cfg.num_key_agents]
        keys = keys[np.isfinite(d[keys])]
    else:
        keys = np.zeros(0, dtype=np.int64)
    return keys


def _scenarios(hyp: AgentHypotheses, keys: np.ndarray, mix_mu: np.ndarray, mix_cov: np.ndarray,
               cfg: ModelBasedConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scenarios: the combinations of the key agents' ``hypotheses_per_key_agent`` most probable hypotheses.

    Returns the scenario probabilities ``[C]`` (summing to 1; the ``max_scenarios`` most probable
    combinations when it is > 0) and every agent's Gaussian per scenario, means ``[C, A, T, 2]`` and
    covariances ``[C, A, T, 2, 2]`` (the key agents' chosen hypothesis, the mixture moments
    ``mix_mu [A, T, 2]``, ``mix_cov [A, T, 2, 2]`` for every other agent).
    """
    top = np.argsort(-hyp.prob[keys], axis=1, kind="stable")[:, : cfg.hypotheses_per_key_agent] if len(keys) else np.zeros((0, 0), np.int64)
    top_p = np.take_along_axis(hyp.prob[keys], top, 1) if len(keys) else np.zeros((0, 0))
    top_ok = top_p > 0
    top_p = top_p / np.maximum(top_p.sum(1, keepdims=True), 1e-12)
    if len(keys):
        combos = np.indices((top.shape[1],) * len(keys)).reshape(len(keys), -1).T
        kk = np.arange(len(keys))[None]
        combo_ok = top_ok[kk, combos].all(1)
        combos = combos[combo_ok]
        combo_p = top_p[kk, combos].prod(1)
        if 0 < cfg.max_scenarios < len(combo_p):
            keep = np.sort(np.argsort(-combo_p, kind="stable")[: cfg.max_scenarios])
            combos, combo_p = combos[keep], combo_p[keep]
    else:
        combo_p = np.ones(1)
    combo_p = combo_p / combo_p.sum()
    n_sc = len(combo_p)
    # agent columns: ego + A agents; scenario means [C, A, T, 2]
    sc_mu = np.broadcast_to(mix_mu[None], (n_sc,) + mix_mu.shape).copy()
    sc_cov = np.broadcast_to(mix_cov[None], (n_sc,) + mix_cov.shape).copy()
    if len(keys):
        h_sel = top[np.arange(len(keys))[None], combos]  # [C, K]
        sc_mu[:, keys] = hyp.means[keys[None], h_sel]
        sc_cov[:, keys] = hyp.covs[keys[None], h_sel]
    return combo_p, sc_mu, sc_cov


def branch_step(sc_mu: np.ndarray, keys: np.ndarray, cfg: ModelBasedConfig, horizon_steps: int) -> int:
    """Trunk length (steps): ``branch_step``, or with ``branch_divergence_m`` > 0 the first step
    (1-based) at which two scenarios put a key agent more than ``branch_divergence_m`` apart
    (``sc_mu [C, A, T, 2]``), within ``1 .. horizon_steps - 1``."""
    last = int(horizon_steps) - 1
    if cfg.branch_divergence_m <= 0:
        return min(cfg.branch_step, last)
    if len(keys) == 0 or sc_mu.shape[0] < 2 or last < 1:
        return last
    key_mu = sc_mu[:, keys]  # [C, K, T, 2]
    spread = np.linalg.norm(key_mu[:, None] - key_mu[None], axis=-1).max(axis=(0, 1, 2))  # [T]
    apart = np.flatnonzero(spread > cfg.branch_divergence_m)
    return int(np.clip(apart[0] + 1 if len(apart) else last, 1, last))


def model_based_tree(obs: Observation, route_xy: np.ndarray, paths: LanePaths, cfg: ModelBasedConfig,
                     horizon_steps: int) -> ScenarioTree:
    """The MB+CP scenario tree (:mod:`mind.planning.model_based`) in the root scene frame (ego pose now)."""
    T = int(horizon_steps)
    hyp = agent_hypotheses(obs, paths, cfg, T)
    ego_mu, ego_cov = ego_policies(obs, route_xy, cfg, T)
    lc_mu, lc_cov, lc_route = lane_change_policies(obs, route_xy, paths, cfg, T)
    policy_route = None
    if len(lc_mu):  # go / keep / yield on the route, then one policy per neighbour lane on its own route
        policy_route = np.concatenate([np.broadcast_to(np.asarray(route_xy, np.float64), (len(ego_mu),) + lc_route.shape[1:]),
                                       lc_route])
        ego_mu, ego_cov = np.concatenate([ego_mu, lc_mu]), np.concatenate([ego_cov, lc_cov])
    a = len(hyp.track_index)
    n_pol = ego_mu.shape[0]
    mix_mu, mix_cov = mixture_moments(hyp.prob, hyp.means, hyp.covs) if a else (np.zeros((0, T, 2)), np.zeros((0, T, 2, 2)))
    keys = _key_agents(hyp, ego_mu, cfg)
    combo_p, sc_mu, sc_cov = _scenarios(hyp, keys, mix_mu, mix_cov, cfg)
    tb = branch_step(sc_mu, keys, cfg, T)
    n_sc = len(combo_p)
    # nodes: root, then per policy: trunk, scenarios
    per = 1 + n_sc
    n = 1 + n_pol * per
    span = max(tb, T - tb)
    cols = 1 + a
    means = np.zeros((n, cols, span, 2))
    covs = np.zeros((n, cols, span, 2, 2))
    covs[..., 0, 0] = covs[..., 1, 1] = 1.0
    pol = np.arange(n_pol)
    trunk = 1 + pol * per
    child = (trunk[:, None] + 1 + np.arange(n_sc)[None]).reshape(-1)  # [P*C]
    child_pol = np.repeat(pol, n_sc)
    child_sc = np.tile(np.arange(n_sc), n_pol)
    means[trunk, 0, :tb] = ego_mu[:, :tb]
    covs[trunk, 0, :tb] = ego_cov[:, :tb]
    means[child, 0, : T - tb] = ego_mu[child_pol, tb:]
    covs[child, 0, : T - tb] = ego_cov[child_pol, tb:]
    if a:
        means[trunk, 1:, :tb] = mix_mu[None, :, :tb]
        covs[trunk, 1:, :tb] = mix_cov[None, :, :tb]
        means[child, 1:, : T - tb] = sc_mu[child_sc][:, :, tb:]
        covs[child, 1:, : T - tb] = sc_cov[child_sc][:, :, tb:]
    parent = np.full(n, -1, dtype=np.int64)
    parent[trunk] = 0
    parent[child] = np.repeat(trunk, n_sc)
    depth = np.zeros(n, dtype=np.int64)
    depth[trunk], depth[child] = 1, 2
    t_start = np.zeros(n, dtype=np.int64)
    t_end = np.zeros(n, dtype=np.int64)
    t_end[trunk] = tb
    t_start[child], t_end[child] = tb, T
    prob = np.zeros(n)
    prob[0] = 1.0
    prob[trunk] = 1.0 / n_pol
    prob[child] = combo_p[child_sc] / n_pol
    return _root_frame_tree(obs, hyp.track_index, parent, depth, t_start, t_end, prob, means, covs, policy_route)


def _root_frame_tree(obs: Observation, agent_tracks: np.ndarray, parent: np.ndarray, depth: np.ndarray,
                     t_start: np.ndarray, t_end: np.ndarray, prob: np.ndarray, means: np.ndarray,
                     covs: np.ndarray, policy_route: np.ndarray | None = None) -> ScenarioTree:
    """The validated :class:`ScenarioTree` of node arrays given in the map frame (``means [N, 1+A, T, 2]``,
    ``covs [N, 1+A, T, 2, 2]``; column 0 the ego, then the tracks ``agent_tracks [A]``; optional
    ``policy_route [P, R, 2]``), expressed in the root scene frame (the ego's pose now)."""
    n, cols = means.shape[0], means.shape[1]
    e = obs.ego_state
    origin = np.array([e[0], e[1], e[3]], dtype=np.float64)
    c, s = math.cos(origin[2]), math.sin(origin[2])
    rot_t = np.array([[c, s], [-s, c]])  # map -> frame
    means_f = (means - origin[:2]) @ rot_t.T
    covs_f = rot_t @ covs @ rot_t.T
    tr = obs.scenario.tracks
    cur = obs.scenario.current_step
    track_index = np.concatenate([[obs.scenario.ego_index], agent_tracks]).astype(np.int64)
    pose_xy = (tr.positions[track_index, cur] - origin[:2]) @ rot_t.T
    pose_xy[0] = 0.0
    yaw = (tr.headings[track_index, cur] - origin[2] + np.pi) % (2 * np.pi) - np.pi
    yaw[0] = 0.0
    tree = ScenarioTree(
        parent=parent, depth=depth, t_start=t_start, t_end=t_end, prob=prob,
        means=means_f.astype(np.float32), covs=covs_f.astype(np.float32),
        mode=np.where(np.arange(n) == 0, -1, 0).astype(np.int64),
        root_pose=np.concatenate([pose_xy, yaw[:, None]], 1),
        agent_mask=np.ones(cols, dtype=bool), agent_track_index=track_index, origin=origin, dt_s=DT_S,
        policy_route=None if policy_route is None else (policy_route - origin[:2]) @ rot_t.T,
    )
    return tree.validate()
