"""Model-based prediction and decision for the MB+CP baseline (paper §VII-A; MARC-style, DESIGN §6).

A :class:`~mind.tree.ScenarioTree` is built without any network, in the same format as the
network trees, so that the same contingency planner (:mod:`mind.planning.planners`) evaluates it:

* **Agent hypotheses** (per agent, all agents at once): the agent is matched to the lanes whose
  centerline lies within ``lane_match_radius_m`` and whose direction is within
  ``lane_heading_tol_rad`` of its heading; each matched lane starts the lane paths of the map
  (chains of ``path_depth`` successor lanes, enumerated once per map and cached in the planner's
  memory). Up to ``max_paths_per_agent`` paths per agent, each with three speed profiles:

  - *constant velocity* ``s(t) = s0 + v t``;
  - *IDM free road*: the IDM acceleration ``a_max (1 - (v / v0)^4)`` linearised at the desired
    speed ``v0 = max(v, idm_desired_speed_mps)`` (for vehicles): ``v(t) = v0 + (v - v0) e^{-t/tau}``
    with ``tau = v0 / (4 a_max)``, integrated in closed form;
  - *yield*: constant deceleration ``yield_decel_mps2`` to a stop.

  Along a lane path the agent keeps its signed lateral offset from the centerline at the current
  step (a car parked at the kerb, or driving off-centre, stays where it is across the lane).

  Agents matched to no lane (pedestrians, parked cars off the lanes) get one straight
  constant-velocity hypothesis along their heading. Each hypothesis carries a Gaussian whose
  standard deviations grow linearly with time, along (``sigma_lon_growth_mps``) and across
  (``sigma_lat_growth_mps``) the path direction.
* **Scenarios**: the ``num_key_agents`` agents that come nearest to any ego policy are *key*
  agents; a scenario is one combination of their ``hypotheses_per_key_agent`` most probable
  hypotheses (probability = product of their renormalised probabilities). Every other agent is
  the moment-matched Gaussian of its hypothesis mixture in every scenario.
* **Ego policies** (root children), MARC-style, along the route: *go* (IDM toward the target
  speed), *keep* (constant speed) and *yield* (``ego_yield_decel_mps2`` to a stop), each a Gaussian
  with growing covariance used as the decision target of the contingency planner.
* **Tree**: every policy has a trunk node over ``1 .. branch_step`` (all agents as moment-matched
  mixtures: the hypotheses are not yet told apart) and one child per scenario over
  ``branch_step + 1 .. horizon``.

Everything is vectorised over agents, hypotheses, scenarios and steps; the only Python loop
enumerates lane paths over successor hops once per map.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, fields, replace

import numpy as np

from mind.core.interfaces import Observation
from mind.data.scenario import LaneGraph
from mind.planning.planners import BridgeConfig, ContingencyTreePlanner, PlanContext, PlannerMemory
from mind.planning.reward import ContingencyPlannerConfig
from mind.tree.scenario_tree import ScenarioTree
from mind.types import DT_S, ObjectType

logger = logging.getLogger(__name__)

_VEHICLE_TYPES = (ObjectType.VEHICLE, ObjectType.BUS, ObjectType.MOTORCYCLIST, ObjectType.CYCLIST)


@dataclass(frozen=True)
class ModelBasedConfig:
    """Settings of the model-based prediction (``planner.model``; module docstring).

    Attributes:
        agent_radius_m / max_agents: agents considered (nearest first).
        lane_points: points per resampled lane centerline.
        lane_match_radius_m / lane_heading_tol_rad: lane matching of an agent.
        path_depth: lanes per lane path (the start lane and ``path_depth - 1`` successor hops).
        max_paths_per_agent: lane paths kept per agent.
        max_paths_per_lane: lane paths enumerated per start lane (the rest are dropped).
        profile_probs: probabilities of the (constant velocity, IDM, yield) speed profiles.
        idm_desired_speed_mps / idm_max_accel_mps2: IDM free-road profile.
        yield_decel_mps2: deceleration of the agents' yield profile.
        sigma0_m / sigma_lon_growth_mps / sigma_lat_growth_mps: hypothesis standard deviations.
        num_key_agents / hypotheses_per_key_agent: scenario branching.
        branch_step: trunk length in 0.1 s steps.
        ego_go_accel_mps2 / ego_yield_decel_mps2: ego policies.
        ego_sigma0_m / ego_sigma_growth_mps: ego-decision standard deviation.
    """

    agent_radius_m: float = 60.0
    max_agents: int = 32
    lane_points: int = 20
    lane_match_radius_m: float = 2.5
    lane_heading_tol_rad: float = 0.8
    path_depth: int = 3
    max_paths_per_agent: int = 3
    max_paths_per_lane: int = 6
    profile_probs: tuple[float, float, float] = (0.4, 0.4, 0.2)
    idm_desired_speed_mps: float = 8.0
    idm_max_accel_mps2: float = 1.5
    yield_decel_mps2: float = 2.0
    sigma0_m: float = 0.3
    sigma_lon_growth_mps: float = 0.8
    sigma_lat_growth_mps: float = 0.25
    num_key_agents: int = 2
    hypotheses_per_key_agent: int = 3
    branch_step: int = 10
    ego_go_accel_mps2: float = 1.0
    ego_yield_decel_mps2: float = 2.0
    ego_sigma0_m: float = 0.5
    ego_sigma_growth_mps: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "profile_probs", tuple(float(p) for p in self.profile_probs))
        ints = ("max_agents", "lane_points", "path_depth", "max_paths_per_agent", "max_paths_per_lane",
                "num_key_agents", "hypotheses_per_key_agent", "branch_step")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "profile_probs":
                if len(value) != 3 or min(value) < 0 or sum(value) <= 0:
                    raise ValueError(f"planner model.profile_probs must be 3 numbers >= 0 with a positive sum, got {value}")
                continue
            if f.name in ints:
                low = 0 if f.name in ("num_key_agents",) else (2 if f.name == "lane_points" else 1)
                if isinstance(value, bool) or not isinstance(value, int) or value < low:
                    raise ValueError(f"planner model.{f.name} must be an integer >= {low}, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"planner model.{f.name} must be a finite number >= 0, got {value!r}")
        for key in ("yield_decel_mps2", "idm_max_accel_mps2", "ego_go_accel_mps2", "ego_yield_decel_mps2", "sigma0_m",
                    "ego_sigma0_m", "idm_desired_speed_mps"):
            if getattr(self, key) <= 0:
                raise ValueError(f"planner model.{key} must be > 0, got {getattr(self, key)}")


# ------------------------------------------------------------------------------------------------
# lane paths (once per map)
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LanePaths:
    """Lane paths of a map: chains of successor lanes as padded polylines (map frame).

    Attributes:
        lane_xy: float64 ``[L, P, 2]`` resampled centerlines.
        path_start: int64 ``[Np]`` first lane of each path.
        points: float64 ``[Np, M, 2]`` path polylines (``M = path_depth * P``; shorter paths are
            continued straight); arc: float64 ``[Np, M]`` cumulative length.
        by_lane: int64 ``[L, max_paths_per_lane]`` path indices starting at each lane (``-1`` pad).
    """

    lane_xy: np.ndarray
    path_start: np.ndarray
    points: np.ndarray
    arc: np.ndarray
    by_lane: np.ndarray


def _arc(points: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    return np.concatenate([np.zeros(points.shape[:-2] + (1,)), np.cumsum(seg, axis=-1)], axis=-1)


def lane_paths(lanes: LaneGraph, cfg: ModelBasedConfig) -> LanePaths:
    """Enumerate the map's lane paths (one vectorised hop per successor level)."""
    n_lanes = lanes.num_lanes
    p = cfg.lane_points
    if n_lanes == 0:
        empty = np.zeros((0, p * cfg.path_depth, 2))
        return LanePaths(np.zeros((0, p, 2)), np.zeros(0, np.int64), empty, np.zeros((0, p * cfg.path_depth)),
                         np.full((0, cfg.max_paths_per_lane), -1, np.int64))
    lane_xy = lanes.centerlines.resample(p)
    succ = np.asarray(lanes.successors, dtype=np.int64).reshape(-1, 2)
    succ = succ[np.lexsort((succ[:, 1], succ[:, 0]))] if len(succ) else succ
    counts = np.bincount(succ[:, 0], minlength=n_lanes) if len(succ) else np.zeros(n_lanes, np.int64)
    first = np.cumsum(counts) - counts
    chains = np.arange(n_lanes)[:, None]
    for _ in range(cfg.path_depth - 1):  # successor hops: a handful per map
        last = chains[:, -1]
        k = np.where(last >= 0, counts[np.maximum(last, 0)], 0)
        reps = np.maximum(k, 1)
        rows = np.repeat(np.arange(len(chains)), reps)
        j = np.arange(len(rows)) - np.repeat(np.cumsum(reps) - reps, reps)
        has = np.repeat(k > 0, reps)
        nxt = np.full(len(rows), -1, dtype=np.int64)
        if len(succ):
            edge = np.minimum(first[np.maximum(last[rows], 0)] + j, len(succ) - 1)
            nxt = np.where(has, succ[edge, 1], -1)
        chains = np.concatenate([chains[rows], nxt[:, None]], axis=1)
    start = chains[:, 0]
    # keep at most max_paths_per_lane per start lane
    rank = np.arange(len(chains)) - np.searchsorted(start, start, side="left")
    keep = rank < cfg.max_paths_per_lane
    chains, start, rank = chains[keep], start[keep], rank[keep]
    pts = lane_xy[np.maximum(chains, 0)]  # [Np, D, P, 2]
    valid = chains >= 0
    # a missing lane continues straight from the last real point along the last direction
    n_valid = valid.sum(1)
    flat = pts.reshape(len(chains), -1, 2)
    m = flat.shape[1]
    last_idx = n_valid * p - 1
    rows = np.arange(len(chains))
    end = flat[rows, last_idx]
    direction = end - flat[rows, np.maximum(last_idx - 1, 0)]
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
    spacing = np.linalg.norm(np.diff(lane_xy, axis=1), axis=-1).mean(axis=1)[start]
    beyond = np.arange(m)[None, :] - last_idx[:, None]
    ext = end[:, None] + (np.maximum(beyond, 0) * np.maximum(spacing, 1.0)[:, None])[..., None] * direction[:, None]
    flat = np.where((beyond > 0)[..., None], ext, flat)
    # drop the duplicated joint points between consecutive lanes by nudging them (keeps arc length increasing)
    arc = _arc(flat)
    arc = np.maximum.accumulate(arc + 1e-6 * np.arange(m)[None], axis=1)
    by_lane = np.full((n_lanes, cfg.max_paths_per_lane), -1, dtype=np.int64)
    by_lane[start, rank] = np.arange(len(chains))
    return LanePaths(lane_xy=lane_xy, path_start=start, points=flat, arc=arc, by_lane=by_lane)


# ------------------------------------------------------------------------------------------------
# batched polyline geometry
# ------------------------------------------------------------------------------------------------


def project_batch(points: np.ndarray, polylines: np.ndarray) -> np.ndarray:
    """Arc length of the projection of ``points [N, 2]`` onto ``polylines [N, M, 2]``, ``[N]``."""
    a, b = polylines[:, :-1], polylines[:, 1:]
    ab = b - a
    len2 = np.maximum((ab * ab).sum(-1), 1e-12)
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / len2, 0.0, 1.0)
    d2 = ((a + t[..., None] * ab - points[:, None]) ** 2).sum(-1)
    k = np.argmin(d2, axis=1)
    rows = np.arange(len(points))
    return _arc(polylines)[rows, k] + t[rows, k] * np.sqrt(len2[rows, k])


def interpolate_batch(polylines: np.ndarray, arc: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``[N, T, 2]`` and headings ``[N, T]`` at arc lengths ``s [N, T]`` (continued straight
    past either end)."""
    m = polylines.shape[1]
    k = np.clip((arc[:, None, :] <= s[..., None]).sum(-1) - 1, 0, m - 2)  # [N, T]
    rows = np.arange(len(polylines))[:, None]
    p0, p1 = polylines[rows, k], polylines[rows, k + 1]
    s0, s1 = arc[rows, k], arc[rows, k + 1]
    d = p1 - p0
    frac = (s - s0) / np.maximum(s1 - s0, 1e-9)
    frac = np.where((k == 0) & (frac < 0), frac, np.where(k == m - 2, frac, np.clip(frac, 0.0, 1.0)))
    return p0 + frac[..., None] * d, np.arctan2(d[..., 1], d[..., 0])


def speed_profiles(v: np.ndarray, t: np.ndarray, desired: np.ndarray, a_max: float, decel: float) -> np.ndarray:
    """Travelled distance ``[N, 3, T]`` of the (constant velocity, IDM free road, yield) profiles.

    Args:
        v: ``[N]`` current speeds (m/s); t: ``[T]`` times (s); desired: ``[N]`` desired speeds.
    """
    v = np.maximum(v, 0.0)[:, None]
    cv = v * t[None]
    v0 = np.maximum(desired, 0.1)[:, None]
    tau = v0 / (4.0 * a_max)
    idm = v0 * t[None] + (v - v0) * tau * (1.0 - np.exp(-t[None] / tau))
    t_stop = v / decel
    tt = np.minimum(t[None], t_stop)
    yld = v * tt - 0.5 * decel * tt * tt
    return np.stack([cv, idm, yld], axis=1)


def oriented_covs(heading: np.ndarray, sig_lon: np.ndarray, sig_lat: np.ndarray) -> np.ndarray:
    """Covariances ``[..., 2, 2]`` with std ``sig_lon`` along ``heading`` and ``sig_lat`` across."""
    c, s = np.cos(heading), np.sin(heading)
    l2, w2 = sig_lon**2, sig_lat**2
    xx = c * c * l2 + s * s * w2
    yy = s * s * l2 + c * c * w2
    xy = c * s * (l2 - w2)
    return np.stack([np.stack([xx, xy], -1), np.stack([xy, yy], -1)], -2)


def mixture_moments(prob: np.ndarray, means: np.ndarray, covs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moment-matched Gaussian of mixtures: ``prob [A, H]``, ``means [A, H, T, 2]``, ``covs [A, H, T, 2, 2]``."""
    w = prob[..., None, None]
    mu = (w * means).sum(1)
    d = means - mu[:, None]
    cov = (w[..., None] * (covs + d[..., :, None] * d[..., None, :])).sum(1)
    return mu, cov


# ------------------------------------------------------------------------------------------------
# the model-based scenario tree
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AgentHypotheses:
    """Per-agent hypotheses (map frame): ``A`` agents, ``H`` hypotheses, ``T`` steps.

    Attributes:
        track_index: int64 ``[A]``; prob: float64 ``[A, H]`` (rows sum to 1; 0 = unused slot);
        means: float64 ``[A, H, T, 2]``; covs: float64 ``[A, H, T, 2, 2]``.
    """

    track_index: np.ndarray
    prob: np.ndarray
    means: np.ndarray
    covs: np.ndarray


def agent_hypotheses(obs: Observation, paths: LanePaths, cfg: ModelBasedConfig, horizon_steps: int) -> AgentHypotheses:
    """Lane-following hypotheses of the agents around the ego (module docstring)."""
    sc = obs.scenario
    tr = sc.tracks
    cur = sc.current_step
    ego = sc.ego_index
    t = np.arange(1, horizon_steps + 1) * DT_S
    pos = tr.positions[:, cur]
    dist = np.linalg.norm(pos - obs.ego_state[:2], axis=-1)
    cand = tr.valid[:, cur] & (np.arange(tr.num_agents) != ego) & (dist <= cfg.agent_radius_m)
    idx = np.flatnonzero(cand)
    idx = idx[np.argsort(dist[idx], kind="stable")][: cfg.max_agents]
    a = len(idx)
    n_prof = 3
    hp = cfg.max_paths_per_agent
    h = hp * n_prof
    if a == 0:
        return AgentHypotheses(idx, np.zeros((0, h)), np.zeros((0, h, len(t), 2)), np.zeros((0, h, len(t), 2, 2)))
    xy = pos[idx]
    heading = tr.headings[idx, cur]
    speed = np.linalg.norm(tr.velocities[idx, cur], axis=-1)
    is_vehicle = np.isin(tr.object_types[idx], [int(o) for o in _VEHICLE_TYPES])
    # lane matching [A, L]
    lanes = paths.lane_xy
    if len(lanes):
        seg_a, seg_b = lanes[:, :-1], lanes[:, 1:]  # [L, P-1, 2]
        ab = seg_b - seg_a
        len2 = np.maximum((ab * ab).sum(-1), 1e-12)
        rel = xy[:, None, None] - seg_a[None]  # [A, L, P-1, 2]
        u = np.clip((rel * ab[None]).sum(-1) / len2[None], 0.0, 1.0)
        d2 = ((rel - u[..., None] * ab[None]) ** 2).sum(-1)
        k = np.argmin(d2, axis=-1)  # [A, L]
        d_lane = np.sqrt(np.take_along_axis(d2, k[..., None], -1)[..., 0])
        seg_dir = np.take_along_axis(np.broadcast_to(ab[None], (a,) + ab.shape), k[..., None, None].repeat(2, -1), 2)[:, :, 0]
        lane_head = np.arctan2(seg_dir[..., 1], seg_dir[..., 0])
        dh = np.abs((lane_head - heading[:, None] + np.pi) % (2 * np.pi) - np.pi)
        ok = (d_lane <= cfg.lane_match_radius_m) & (dh <= cfg.lane_heading_tol_rad) & is_vehicle[:, None]
        score = np.where(ok, d_lane + 2.0 * dh, np.inf)
        best_lanes = np.argsort(score, axis=1, kind="stable")[:, :2]  # [A, 2]
        best_ok = np.take_along_axis(score, best_lanes, 1) < np.inf
        cand_paths = np.where(best_ok[..., None], paths.by_lane[best_lanes], -1).reshape(a, -1)  # [A, 2 * Pl]
        cand_score = np.repeat(np.take_along_axis(score, best_lanes, 1), paths.by_lane.shape[1], axis=1)
        order = np.argsort(np.where(cand_paths >= 0, cand_score, np.inf), axis=1, kind="stable")[:, :hp]
        chosen = np.take_along_axis(cand_paths, order, 1)  # [A, hp]
        if chosen.shape[1] < hp:
            chosen = np.concatenate([chosen, np.full((a, hp - chosen.shape[1]), -1)], 1)
    else:
        chosen = np.full((a, hp), -1, dtype=np.int64)
    slot_ok = chosen >= 0
    on_lane = slot_ok.any(1)
    # polylines per slot: the lane path, or (no lane) a straight line along the heading
    m = paths.points.shape[1] if len(paths.points) else 2 * cfg.lane_points
    reach = np.arange(m, dtype=np.float64) * max(2.0, (speed.max() * t[-1] + 10.0) / max(m - 1, 1))
    straight = xy[:, None] + reach[None, :, None] * np.stack([np.cos(heading), np.sin(heading)], -1)[:, None]  # [A, M, 2]
    straight = straight - 5.0 * np.stack([np.cos(heading), np.sin(heading)], -1)[:, None]
    poly = np.broadcast_to(straight[:, None], (a, hp, m, 2)).copy()
    if len(paths.points):
        poly = np.where(slot_ok[..., None, None], paths.points[np.maximum(chosen, 0)], poly)
    slot_ok[:, 0] |= ~on_lane  # the straight hypothesis
    flat = poly.reshape(a * hp, m, 2)
    arc = np.maximum.accumulate(_arc(flat) + 1e-6 * np.arange(m)[None], axis=1)
    s0 = project_batch(np.repeat(xy, hp, axis=0), flat)
    desired = np.maximum(speed, cfg.idm_desired_speed_mps)
    dist_prof = speed_profiles(np.repeat(speed, hp), t, np.repeat(desired, hp), cfg.idm_max_accel_mps2, cfg.yield_decel_mps2)
    s = s0[:, None, None] + dist_prof  # [A*hp, 3, T]
    means, head = interpolate_batch(np.repeat(flat, n_prof, 0), np.repeat(arc, n_prof, 0), s.reshape(a * hp * n_prof, -1))
    # keep the agent's signed offset from its path (a car parked at the kerb stays at the kerb)
    foot, foot_head = interpolate_batch(flat, arc, s0[:, None])  # [A*hp, 1, 2], [A*hp, 1]
    foot_normal = np.stack([-np.sin(foot_head[:, 0]), np.cos(foot_head[:, 0])], -1)
    lat = np.repeat(((np.repeat(xy, hp, axis=0) - foot[:, 0]) * foot_normal).sum(-1), n_prof)  # [A*hp*3] m
    means = means + lat[:, None, None] * np.stack([-np.sin(head), np.cos(head)], -1)
    sig_lon = cfg.sigma0_m + cfg.sigma_lon_growth_mps * t
    sig_lat = cfg.sigma0_m + cfg.sigma_lat_growth_mps * t
    covs = oriented_covs(head, np.broadcast_to(sig_lon, head.shape), np.broadcast_to(sig_lat, head.shape))
    prof = np.asarray(cfg.profile_probs, dtype=np.float64)
    prof_w = np.where(is_vehicle[:, None], prof[None], np.array([1.0, 0.0, 0.0])[None])  # [A, 3]
    w = slot_ok[:, :, None] * prof_w[:, None, :]  # [A, hp, 3]
    w = w.reshape(a, h)
    prob = w / np.maximum(w.sum(1, keepdims=True), 1e-12)
    return AgentHypotheses(
        track_index=idx,
        prob=prob,
        means=means.reshape(a, h, len(t), 2),
        covs=covs.reshape(a, h, len(t), 2, 2),
    )


def ego_policies(obs: Observation, route_xy: np.ndarray, cfg: ModelBasedConfig, horizon_steps: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Ego decision Gaussians of the go / keep / yield policies along the route, map frame:
    means ``[3, T, 2]`` and covariances ``[3, T, 2, 2]``."""
    t = np.arange(1, horizon_steps + 1) * DT_S
    route = np.asarray(route_xy, dtype=np.float64)[None]
    arc = np.maximum.accumulate(_arc(route) + 1e-6 * np.arange(route.shape[1])[None], axis=1)
    s0 = project_batch(obs.ego_state[None, :2], route)
    v = max(float(obs.ego_state[2]), 0.0)
    target = max(float(obs.target_speed_mps), 0.1)
    prof = speed_profiles(np.array([v]), t, np.array([target]), cfg.ego_go_accel_mps2, cfg.ego_yield_decel_mps2)[0]
    go, keep, yld = prof[1], prof[0], prof[2]
    s = s0[:, None] + np.stack([go, keep, yld])  # [3, T]
    means, head = interpolate_batch(np.repeat(route, 3, 0), np.repeat(arc, 3, 0), s)
    sig = np.broadcast_to(cfg.ego_sigma0_m + cfg.ego_sigma_growth_mps * t, head.shape)
    return means, oriented_covs(head, sig, sig)


def model_based_tree(obs: Observation, route_xy: np.ndarray, paths: LanePaths, cfg: ModelBasedConfig,
                     horizon_steps: int) -> ScenarioTree:
    """The MB+CP scenario tree (module docstring) in the root scene frame (ego pose now)."""
    T = int(horizon_steps)
    tb = min(cfg.branch_step, T - 1)
    hyp = agent_hypotheses(obs, paths, cfg, T)
    ego_mu, ego_cov = ego_policies(obs, route_xy, cfg, T)
    a = len(hyp.track_index)
    n_pol = ego_mu.shape[0]
    mix_mu, mix_cov = mixture_moments(hyp.prob, hyp.means, hyp.covs) if a else (np.zeros((0, T, 2)), np.zeros((0, T, 2, 2)))
    # key agents: nearest approach of their hypothesis means to any ego policy
    if a and cfg.num_key_agents > 0:
        d = np.linalg.norm(hyp.means[:, :, None] - ego_mu[None, None], axis=-1)  # [A, H, P, T]
        d = np.where(hyp.prob[:, :, None, None] > 0, d, np.inf).min(axis=(1, 2, 3))
        keys = np.argsort(d, kind="stable")[: cfg.num_key_agents]
        keys = keys[np.isfinite(d[keys])]
    else:
        keys = np.zeros(0, dtype=np.int64)
    # scenarios: combinations of the key agents' top hypotheses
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
    # root scene frame
    e = obs.ego_state
    origin = np.array([e[0], e[1], e[3]], dtype=np.float64)
    c, s = math.cos(origin[2]), math.sin(origin[2])
    rot_t = np.array([[c, s], [-s, c]])  # map -> frame
    means_f = (means - origin[:2]) @ rot_t.T
    covs_f = rot_t @ covs @ rot_t.T
    tr = obs.scenario.tracks
    cur = obs.scenario.current_step
    track_index = np.concatenate([[obs.scenario.ego_index], hyp.track_index]).astype(np.int64)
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
    )
    return tree.validate()


@dataclass
class ModelBasedTreeSource:
    """:class:`~mind.planning.planners.TreeSource` of the MB+CP baseline (module docstring)."""

    model: ModelBasedConfig

    name: str = "mb_cp"

    def __call__(self, obs: Observation, ctx: PlanContext) -> tuple[ScenarioTree, PlannerMemory]:
        mem = ctx.memory
        key = id(obs.scenario.map)
        if mem.map_key != key or mem.lane_paths is None:
            mem = replace(mem, map_key=key, map_tokens=None, lane_paths=lane_paths(obs.scenario.map.lanes, self.model))
        return model_based_tree(obs, ctx.route_xy, mem.lane_paths, self.model, ctx.horizon_steps), mem


class ModelBasedPlanner(ContingencyTreePlanner):
    """MB+CP: the model-based scenario tree (module docstring) + the same contingency planner.

    Args:
        optim: :class:`~mind.planning.reward.ContingencyPlannerConfig` (``conf/planner/optim``).
        model: :class:`ModelBasedConfig`.
        bridge: :class:`~mind.planning.planners.BridgeConfig`.
        name: planner label.
    """

    def __init__(self, optim: ContingencyPlannerConfig, model: ModelBasedConfig | None = None,
                 bridge: BridgeConfig | None = None, name: str = "mb_cp") -> None:
        model = model if model is not None else ModelBasedConfig()
        if not isinstance(model, ModelBasedConfig):
            raise TypeError(f"planner model must be a ModelBasedConfig node, got {type(model).__name__}")
        super().__init__(ModelBasedTreeSource(model=model, name=name), optim, bridge, name)
