"""The route command: the ego's intended route as points in its own frame.

``route_points`` = ``route_points`` points spaced evenly over ``route_length_m`` metres of the
ego's intended route, starting at the ego's projection onto it, in the ego's local frame (beyond
the end of the known route it continues straight along the last direction). The route comes
from an explicit override polyline (map frame) when one is given (e.g. a turn-left / straight /
turn-right candidate of :mod:`mind.data.features.command_routes`, or the planner's route);
otherwise from the ego's ground-truth future matched onto the lane graph: the future positions
(every ``route_match_stride`` steps) are map-matched by a Viterbi pass over the lanes (cost =
distance + heading mismatch, transitions allowed within two hops of same/successor/neighbour
lanes), the matched lanes are chained (lane changes cut the lanes at the matched positions), and
the route continues along the straightest successors. With no valid future (or the ego farther
than ``route_match_max_dist_m`` from every lane) and no override, ``route_mask`` is False and the
points are zero.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from mind.core.geometry import segment_feet, to_frame
from mind.data.features.config import FeatureConfig
from mind.data.features.map_tokens import MapTokens
from mind.data.scenario import Scenario

#: Map-matching cost (m) of a transition between lanes that do not reach each other.
BLOCKED_TRANSITION_COST_M: Final[float] = 1e3


def _project_onto_lanes(
    tokens: MapTokens, lanes: np.ndarray, pts: np.ndarray, yaw: np.ndarray, cfg: FeatureConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matching cost, distance and arc position of points ``[S, 2]`` (headings ``[S]``) on ``lanes [C]``.

    Returns ``cost [S, C]``, ``dist [S, C]`` (m) and ``arc [S, C]`` (m along the lane).
    """
    a = tokens.samples[lanes, :-1]  # [C, P-1, 2]
    seg = tokens.samples[lanes, 1:] - a
    t, len2 = segment_feet(pts[:, None, None, :], a[None], seg[None], min_len2_m2=1e-12)  # [S, C, P-1]
    seg_len = np.sqrt(len2[0])  # [C, P-1]
    rel = pts[:, None, None, :] - a[None]  # [S, C, P-1, 2]
    off = rel - t[..., None] * seg[None]
    dist = np.sqrt((off**2).sum(-1))  # [S, C, P-1]
    cos = (seg[None, :, :, 0] * np.cos(yaw)[:, None, None] + seg[None, :, :, 1] * np.sin(yaw)[:, None, None]) / seg_len[None]
    cost = dist + cfg.route_heading_weight_m * (1.0 - cos)
    best = np.argmin(cost, axis=-1)[..., None]  # [S, C, 1]
    arc = tokens.lane_arc[lanes, :-1][None] + t * seg_len[None]

    def take(x: np.ndarray) -> np.ndarray:
        return np.take_along_axis(x, best, axis=-1)[..., 0]

    return take(cost), take(dist), take(arc)


def route_polyline_from_path(tokens: MapTokens, positions: np.ndarray, headings: np.ndarray,
                             cfg: FeatureConfig) -> np.ndarray | None:
    """Route polyline (map frame) that follows the lanes travelled by a path, then continues.

    Args:
        tokens: map tokens of the scene.
        positions: float ``[S, 2]`` path points in the map frame (first = current position).
        headings: float ``[S]`` headings (rad) at those points.
        cfg: feature settings (matching thresholds, route length).
    Returns:
        float64 ``[Q, 2]`` polyline in the map frame, or ``None`` when no point of the path is
        within ``route_match_max_dist_m`` of a lane.
    """
    if tokens.num_lanes == 0 or len(positions) == 0:
        return None
    # candidate lanes: bounding box within the matching distance of some path point
    r = cfg.route_match_max_dist_m
    box = tokens.lane_box
    near = (
        (positions[:, None, 0] >= box[None, :, 0] - r)
        & (positions[:, None, 0] <= box[None, :, 2] + r)
        & (positions[:, None, 1] >= box[None, :, 1] - r)
        & (positions[:, None, 1] <= box[None, :, 3] + r)
    )
    cand = np.flatnonzero(near.any(axis=0))
    if len(cand) == 0:
        return None
    cost, dist, arc = _project_onto_lanes(tokens, cand, positions, headings, cfg)
    keep = dist.min(axis=1) <= r
    if not keep.any():
        return None
    cost, arc = cost[keep], arc[keep]
    # Viterbi over the matched points (a sequential DP; every step is vectorised over lanes)
    trans = np.where(tokens.reach[np.ix_(cand, cand)], 0.0, BLOCKED_TRANSITION_COST_M)  # [prev, next]
    lane_ids = np.arange(len(cand))
    dp = cost[0]
    back = np.zeros(cost.shape, dtype=np.int64)
    for s in range(1, len(cost)):
        total = dp[:, None] + trans
        back[s] = np.argmin(total, axis=0)
        dp = total[back[s], lane_ids] + cost[s]
    path = np.empty(len(cost), dtype=np.int64)
    path[-1] = int(np.argmin(dp))
    for s in range(len(cost) - 1, 0, -1):
        path[s - 1] = back[s, path[s]]
    point_arc = arc[np.arange(len(path)), path]
    path = cand[path]

    # runs of the same lane -> lane sequence with entry/exit arc positions
    start = np.r_[True, path[1:] != path[:-1]]
    first = np.flatnonzero(start)
    last = np.r_[first[1:] - 1, len(path) - 1]
    seq = path[first]
    enter_arc, exit_arc = point_arc[first], point_arc[last]
    lateral = ~(tokens.successor[seq[:-1], seq[1:]] | tokens.successor2[seq[:-1], seq[1:]])
    lo = np.r_[-np.inf, np.where(lateral, enter_arc[1:], -np.inf)]
    hi = np.r_[np.where(lateral, exit_arc[:-1], np.inf), np.inf]
    # insert the skipped lane of two-hop successor transitions
    skipped = ~lateral & ~tokens.successor[seq[:-1], seq[1:]]
    if skipped.any():
        k = np.flatnonzero(skipped)
        mid = np.argmax(tokens.successor[seq[k]] & tokens.successor[:, seq[k + 1]].T, axis=1)
        seq = np.insert(seq, k + 1, mid)
        lo = np.insert(lo, k + 1, -np.inf)
        hi = np.insert(hi, k + 1, np.inf)
    lane_pts = tokens.samples[seq]  # [K, P, 2]
    lane_arc = tokens.lane_arc[seq]
    kept = (lane_arc >= lo[:, None]) & (lane_arc <= hi[:, None])
    chain = tokens.chain[seq[-1]]
    chain = chain[: np.argmax(chain < 0)] if (chain < 0).any() else chain
    polyline = np.concatenate([lane_pts[kept], tokens.samples[chain].reshape(-1, 2)], axis=0)
    return polyline


def route_points_from_polyline(
    polyline: np.ndarray, ego_pose: np.ndarray, cfg: FeatureConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Route command points of a map-frame polyline for several ego poses.

    Args:
        polyline: float ``[Q, 2]`` route in the map frame.
        ego_pose: float ``[M, 3]`` ego (x, y, yaw) in the map frame.
        cfg: feature settings (``route_points``, ``route_length_m``).
    Returns:
        ``points`` float64 ``[M, R, 2]`` in each ego frame, from the ego's projection onto the
        route, evenly spaced over ``route_length_m`` (continuing straight past the end), and
        ``ok`` bool ``[M]`` (False for a degenerate polyline of zero length).
    """
    m = ego_pose.shape[0]
    r = cfg.route_points
    poly = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    seg = np.diff(poly, axis=0)
    seg_len = np.linalg.norm(seg, axis=-1)
    if len(seg) == 0 or seg_len.sum() <= 1e-9:
        return np.zeros((m, r, 2)), np.zeros(m, dtype=bool)
    nz = seg_len > 1e-9
    poly = np.concatenate([poly[:1], poly[1:][nz]], axis=0)
    seg, seg_len = seg[nz], seg_len[nz]
    cum = np.r_[0.0, np.cumsum(seg_len)]
    rel = ego_pose[:, None, :2] - poly[None, :-1]  # [M, Q-1, 2]
    t = np.clip((rel * seg[None]).sum(-1) / (seg_len**2)[None], 0.0, 1.0)
    d2 = ((rel - t[..., None] * seg[None]) ** 2).sum(-1)
    k = np.argmin(d2, axis=1)
    s0 = cum[k] + t[np.arange(m), k] * seg_len[k]  # [M]
    s = s0[:, None] + np.linspace(0.0, cfg.route_length_m, r)[None]  # [M, R]
    xy = np.stack([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])], axis=-1)
    beyond = np.maximum(s - cum[-1], 0.0)[..., None]
    xy = xy + beyond * (seg[-1] / seg_len[-1])
    return to_frame(xy, ego_pose[..., None, :]), np.ones(m, dtype=bool)


def scenario_route_polyline(scenario: Scenario, tokens: MapTokens, cfg: FeatureConfig) -> np.ndarray | None:
    """The ego's route (map frame) derived from its ground-truth future, or ``None`` if unknown.

    Uses the ego's current position and its valid future positions (up to ``future_steps``
    ahead, every ``route_match_stride`` steps); see :func:`route_polyline_from_path`.
    """
    t = scenario.tracks
    cur = scenario.current_step
    stop = min(t.num_steps, cur + cfg.future_steps + 1)
    steps = np.arange(cur, stop, cfg.route_match_stride)
    if stop - 1 > cur and steps[-1] != stop - 1:
        steps = np.r_[steps, stop - 1]
    ego = scenario.ego_index
    ok = t.valid[ego, steps]
    if ok.sum() < 2 or not ok[0]:
        return None
    steps = steps[ok]
    return route_polyline_from_path(tokens, t.positions[ego, steps], t.headings[ego, steps], cfg)
