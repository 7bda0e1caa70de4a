"""Agent hypotheses (lane paths x speed profiles, Gaussians growing with time) and the ego's
go / keep / yield policies of the MB+CP baseline (:mod:`mind.planning.model_based`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mind.core.interfaces import Observation
from mind.planning.model_based.config import ModelBasedConfig
from mind.planning.model_based.lanes import LanePaths, arc_lengths, interpolate_batch, project_batch
from mind.types import DT_S, ObjectType

_VEHICLE_TYPES = (ObjectType.VEHICLE, ObjectType.BUS, ObjectType.MOTORCYCLIST, ObjectType.CYCLIST)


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


def lane_match_scores(xy: np.ndarray, heading: np.ndarray, lane_xy: np.ndarray, cfg: ModelBasedConfig) -> np.ndarray:
    """``[A, L]`` how well each of ``A`` poses (``xy [A, 2]``, ``heading [A]``) matches each lane
    centerline ``lane_xy [L, P, 2]``: distance + 2 x heading difference, ``inf`` beyond
    ``lane_match_radius_m`` or ``lane_heading_tol_rad``."""
    a = len(xy)
    seg_a, seg_b = lane_xy[:, :-1], lane_xy[:, 1:]  # [L, P-1, 2]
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
    ok = (d_lane <= cfg.lane_match_radius_m) & (dh <= cfg.lane_heading_tol_rad)
    return np.where(ok, d_lane + 2.0 * dh, np.inf)


def _lane_slots(xy: np.ndarray, heading: np.ndarray, is_vehicle: np.ndarray, paths: LanePaths,
                cfg: ModelBasedConfig) -> np.ndarray:
    """Lane paths ``[A, hp]`` (``-1``: none) each agent may follow: the paths starting at its two
    best-matching lanes (distance + 2 x heading difference, within ``lane_match_radius_m`` and
    ``lane_heading_tol_rad``; vehicles only), best first. ``xy [A, 2]``, ``heading [A]``, ``is_vehicle [A]``."""
    a = len(xy)
    hp = cfg.max_paths_per_agent
    if len(paths.lane_xy):
        score = np.where(is_vehicle[:, None], lane_match_scores(xy, heading, paths.lane_xy, cfg), np.inf)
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
    return chosen


def agent_hypotheses(obs: Observation, paths: LanePaths, cfg: ModelBasedConfig, horizon_steps: int) -> AgentHypotheses:
    """Lane-following hypotheses of the agents around the ego (:mod:`mind.planning.model_based`)."""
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
    chosen = _lane_slots(xy, heading, is_vehicle, paths, cfg)  # lane matching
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
    arc = np.maximum.accumulate(arc_lengths(flat) + 1e-6 * np.arange(m)[None], axis=1)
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


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _ego_lane(xy: np.ndarray, heading: float, lane_xy: np.ndarray, cfg: ModelBasedConfig) -> int:
    """The lane the ego drives on: its best :func:`lane_match_scores` match; ``-1`` when none."""
    if len(lane_xy) == 0:
        return -1
    score = lane_match_scores(np.asarray(xy, np.float64)[None], np.array([heading]), lane_xy, cfg)[0]
    best = int(np.argmin(score))
    return best if np.isfinite(score[best]) else -1


def lane_change_policies(obs: Observation, route_xy: np.ndarray, paths: LanePaths, cfg: ModelBasedConfig,
                         horizon_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MARC's lane-change policies (``ego_lane_change_s`` > 0): for each neighbour lane of the ego's
    lane that the map has (left, right), the route shifted onto it over ``ego_lane_change_s`` of
    driving at the current speed (smoothstep blend; the neighbour is taken parallel to the route),
    and the ego keeping its speed along it. Map frame: means ``[C, T, 2]``, covariances
    ``[C, T, 2, 2]`` and routes ``[C, R, 2]``; ``C = 0`` when the ego is on no lane or has no neighbour."""
    t = np.arange(1, horizon_steps + 1) * DT_S
    route = np.asarray(route_xy, dtype=np.float64)
    empty = (np.zeros((0, len(t), 2)), np.zeros((0, len(t), 2, 2)), np.zeros((0,) + route.shape))
    lanes = obs.scenario.map.lanes
    if cfg.ego_lane_change_s <= 0 or len(paths.lane_xy) == 0:
        return empty
    xy, heading, v = obs.ego_state[:2], float(obs.ego_state[3]), max(float(obs.ego_state[2]), 0.0)
    own = _ego_lane(xy, heading, paths.lane_xy, cfg)
    if own < 0:
        return empty
    sides = [int(n) for n in (lanes.left_neighbors[own], lanes.right_neighbors[own]) if int(n) >= 0]
    if not sides:
        return empty
    arc = np.maximum.accumulate(arc_lengths(route[None]) + 1e-6 * np.arange(len(route))[None], axis=1)  # [1, R]
    s0 = project_batch(xy[None], route[None])
    tangent = np.gradient(route, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=-1, keepdims=True), 1e-9)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], -1)  # [R, 2] to the left
    _, h0 = interpolate_batch(route[None], arc, s0[:, None])
    n0 = np.array([-np.sin(h0[0, 0]), np.cos(h0[0, 0])])
    foot = lambda lane: interpolate_batch(paths.lane_xy[lane][None], arc_lengths(paths.lane_xy[lane][None]),  # noqa: E731
                                          project_batch(xy[None], paths.lane_xy[lane][None])[:, None])[0][0, 0]
    offsets = np.array([float((foot(n) - foot(own)) @ n0) for n in sides])  # [C] m, + to the left
    length = max(v, 2.0) * cfg.ego_lane_change_s
    blend = _smoothstep((arc[0] - s0[0]) / length)  # [R]
    routes = route[None] + offsets[:, None, None] * blend[None, :, None] * normal[None]  # [C, R, 2]
    c = len(sides)
    r_arc = np.maximum.accumulate(arc_lengths(routes) + 1e-6 * np.arange(len(route))[None], axis=1)
    s = project_batch(np.repeat(xy[None], c, 0), routes)[:, None] + v * t[None]
    means, head = interpolate_batch(routes, r_arc, s)
    sig = np.broadcast_to(cfg.ego_sigma0_m + cfg.ego_sigma_growth_mps * t, head.shape)
    return means, oriented_covs(head, sig, sig), routes


def ego_policies(obs: Observation, route_xy: np.ndarray, cfg: ModelBasedConfig, horizon_steps: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Ego decision Gaussians of the go / keep / yield policies along the route, map frame:
    means ``[3, T, 2]`` and covariances ``[3, T, 2, 2]``."""
    t = np.arange(1, horizon_steps + 1) * DT_S
    route = np.asarray(route_xy, dtype=np.float64)[None]
    arc = np.maximum.accumulate(arc_lengths(route) + 1e-6 * np.arange(route.shape[1])[None], axis=1)
    s0 = project_batch(obs.ego_state[None, :2], route)
    v = max(float(obs.ego_state[2]), 0.0)
    target = max(float(obs.target_speed_mps), 0.1)
    prof = speed_profiles(np.array([v]), t, np.array([target]), cfg.ego_go_accel_mps2, cfg.ego_yield_decel_mps2)[0]
    go, keep, yld = prof[1], prof[0], prof[2]
    s = s0[:, None] + np.stack([go, keep, yld])  # [3, T]
    means, head = interpolate_batch(np.repeat(route, 3, 0), np.repeat(arc, 3, 0), s)
    sig = np.broadcast_to(cfg.ego_sigma0_m + cfg.ego_sigma_growth_mps * t, head.shape)
    return means, oriented_covs(head, sig, sig)
