"""Scene tensors from scenarios: instance-centric features and relative pose embeddings.

Implements DESIGN §3.3 (SIMPL-style representation). Every token (agent or map element) is
described in its own local frame, and the geometry between tokens is carried by pairwise
relative pose embeddings (RPE), so a rigid motion of the whole scene leaves every feature
unchanged.

Conventions (all computed in float64, stored as float32):

* **Scene frame**: the ego's pose (position, heading) at the current step; ``origin`` gives it
  in the map frame. ``agent_pose`` / ``lane_pose`` are in the scene frame.
* **Agents**: the ego is always index 0; the others are the tracks observed at the current step,
  within ``agent_radius_m`` of the ego, ordered by distance to the ego (ties by track index) and
  capped at ``max_agents``. Scored tracks (FOCAL/SCORED categories) observed at the current step
  are always kept, regardless of radius and cap (the cap then drops the farthest unscored
  agents). An agent's pose is its position/heading at the current step; its history
  ``[H, AGENT_FEAT_DIM]`` holds, per step, (x, y, cos dyaw, sin dyaw, vx, vy, valid) in that frame
  (zeros where not observed). Velocities come from the tracks, or from finite differences of
  the positions when ``velocity_from_positions`` is set (backward difference, forward at the
  first observed step of a run, zero for isolated observations).
* **Scored agents**: ``scored_mask`` is exactly the FOCAL/SCORED categories. The ego ("AV") is
  an UNSCORED track in AV2 and so is not scored unless its category says otherwise.
* **Map tokens**: one per lane segment (its centerline resampled to ``lane_points`` points
  equally spaced by arc length), followed by one per crosswalk (the line midway between its two
  edges) when ``include_crosswalks`` is set. A token's pose is its arc-length midpoint and the
  direction of the centerline there. ``lane_points`` holds (x, y, dx, dy) per point in that frame,
  ``dx, dy`` being the step to the next point (the last point repeats the previous step).
  ``lane_attr`` = (is_intersection, has_left_neighbor, has_right_neighbor, width_m,
  is_vehicle_lane, is_bike_lane, is_bus_lane, is_crosswalk). Tokens whose nearest resampled
  point is within ``lane_radius_m`` of the ego are kept, nearest first, capped at ``max_lanes``.
* **RPE** ``[N, N, 5]`` for token ``j`` seen from token ``i`` (``N = A + L``, agents first):
  cos/sin of the direction of ``p_j - p_i`` in ``i``'s frame, cos/sin of ``yaw_j - yaw_i``, and
  the distance in metres. For coincident tokens (distance below ``RPE_MIN_DIST_M``, e.g. the
  diagonal) the direction is undefined and encoded as (0, 0). Pairs with a padding token are 0.
* **Route command**: ``route_points`` = ``route_points`` points spaced evenly over
  ``route_length_m`` metres of the ego's intended route, starting at the ego's projection onto
  it, in the ego's local frame (beyond the end of the known route it continues straight along
  the last direction). The route comes from an explicit override polyline (map frame) when one
  is given; otherwise from the ego's ground-truth future matched onto the lane graph: the
  future positions (every ``route_match_stride`` steps) are map-matched by a Viterbi pass over
  the lanes (cost = distance + heading mismatch, transitions allowed within two hops of
  same/successor/neighbour lanes), the matched lanes are chained (lane changes cut the lanes at
  the matched positions), and the route continues along the straightest successors. With no
  valid future (or the ego farther than ``route_match_max_dist_m`` from every lane) and no
  override, ``route_mask`` is False and the points are zero.

Padding (collation and the builders agree): zeros, masks False, ``agent_track_index = -1``,
``agent_type = ObjectType.UNKNOWN``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Final

import numpy as np
import torch

from mind.core.geometry import to_frame
from mind.data.batch import (
    AGENT_FEAT_DIM,
    LANE_ATTR_DIM,
    LANE_POINT_FEAT_DIM,
    ROUTE_FEAT_DIM,
    RPE_DIM,
    SceneInputs,
)
from mind.data.scenario import Polylines, Scenario, ScenarioError, ScenarioMap
from mind.types import (
    DT_S,
    NUM_FUTURE_STEPS,
    NUM_OBSERVED_STEPS,
    LaneType,
    ObjectType,
    ScenarioKind,
    TrackCategory,
    wrap_angle,
)

logger = logging.getLogger(__name__)

#: Bump whenever the feature definitions change: it is part of every cache key.
FEATURE_CODE_VERSION: Final[int] = 1
#: Tokens closer than this (metres) have no defined relative direction in the RPE.
RPE_MIN_DIST_M: Final[float] = 1e-6
#: Agent type written into padding slots.
PAD_AGENT_TYPE: Final[int] = int(ObjectType.UNKNOWN)
#: Index of each scenario kind in ``SceneInputs.kind``.
KIND_INDEX: Final[dict[ScenarioKind, int]] = {k: i for i, k in enumerate(ScenarioKind)}
#: Distances are rounded to this many decimals (0.1 mm) before ordering, so ties break by index
#: identically whatever the rigid motion of the scene.
_ORDER_DECIMALS: Final[int] = 4
_SCORED_CATEGORIES: Final[tuple[int, ...]] = (int(TrackCategory.SCORED_TRACK), int(TrackCategory.FOCAL_TRACK))
_BLOCKED_TRANSITION_COST_M: Final[float] = 1e3
_MAX_CHAIN_HOPS: Final[int] = 64
_RPE_CHUNK_PAIRS: Final[int] = 32768


@dataclass(frozen=True)
class FeatureConfig:
    """Settings of the scene-tensor builder (numbers in metres / steps).

    Attributes:
        max_agents: cap on agents per scene, ego included.
        max_lanes: cap on map tokens (lanes + crosswalks) per scene.
        lane_points: points per resampled centerline (``P``).
        history_steps: history window ``H`` ending at the current step.
        future_steps: future window ``F`` after the current step.
        agent_radius_m: agents farther than this from the ego are dropped (scored ones kept).
        lane_radius_m: map tokens farther than this from the ego are dropped.
        include_crosswalks: add crosswalks as map tokens.
        route_points: points ``R`` of the route command.
        route_length_m: length of route ahead covered by the ``R`` points.
        route_match_stride: future steps between map-matched points for the route.
        route_match_max_dist_m: future points farther than this from every lane are not matched.
        route_heading_weight_m: map-matching cost of a heading mismatch, metres per unit of
            ``1 - cos(heading difference)``.
        velocity_from_positions: derive velocities from position differences instead of
            the tracks' velocities.
        dt_s: time step (s), used for finite-difference velocities.
    """

    max_agents: int = 64
    max_lanes: int = 160
    lane_points: int = 20
    history_steps: int = NUM_OBSERVED_STEPS
    future_steps: int = NUM_FUTURE_STEPS
    agent_radius_m: float = 150.0
    lane_radius_m: float = 100.0
    include_crosswalks: bool = True
    route_points: int = 20
    route_length_m: float = 100.0
    route_match_stride: int = 5
    route_match_max_dist_m: float = 8.0
    route_heading_weight_m: float = 5.0
    velocity_from_positions: bool = False
    dt_s: float = DT_S

    def __post_init__(self) -> None:
        minimum = {
            "max_agents": 1,
            "max_lanes": 1,
            "lane_points": 2,
            "history_steps": 1,
            "future_steps": 1,
            "route_points": 2,
            "route_match_stride": 1,
        }
        for key, low in minimum.items():
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"FeatureConfig.{key} must be an integer, got {value!r}")
            if value < low:
                raise ValueError(f"FeatureConfig.{key} must be >= {low}, got {value}")
            object.__setattr__(self, key, int(value))
        for key in ("agent_radius_m", "lane_radius_m", "route_length_m", "route_match_max_dist_m", "dt_s"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ValueError(f"FeatureConfig.{key} must be a number, got {value!r}")
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"FeatureConfig.{key} must be finite and > 0, got {value}")
            object.__setattr__(self, key, float(value))
        w = self.route_heading_weight_m
        if isinstance(w, bool) or not isinstance(w, (int, float, np.floating, np.integer)) or not w >= 0:
            raise ValueError(f"FeatureConfig.route_heading_weight_m must be a number >= 0, got {w!r}")
        object.__setattr__(self, "route_heading_weight_m", float(w))
        for key in ("include_crosswalks", "velocity_from_positions"):
            if not isinstance(getattr(self, key), bool):
                raise ValueError(f"FeatureConfig.{key} must be true or false, got {getattr(self, key)!r}")

    def to_dict(self) -> dict[str, int | float | bool]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# ------------------------------------------------------------------------------------------------
# map tokens (independent of the ego pose; computed once per map)
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MapTokens:
    """Map tokens of one :class:`ScenarioMap`, independent of any ego pose.

    Tokens ``[:num_lanes]`` are the lane segments (same order as ``LaneGraph``), the rest the
    crosswalks. ``T`` tokens, ``P`` points, ``Lg = num_lanes``.

    Attributes:
        points: float64 ``[T, P, LANE_POINT_FEAT_DIM]`` (x, y, dx, dy) in the token frame.
        attr: float64 ``[T, LANE_ATTR_DIM]``.
        pose: float64 ``[T, 3]`` token pose (x, y, yaw) in the map frame.
        samples: float64 ``[T, P, 2]`` resampled centerline in the map frame.
        num_lanes: number of lane tokens.
        lane_arc: float64 ``[Lg, P]`` arc length (m) of each lane sample from the lane start.
        reach: bool ``[Lg, Lg]`` lane ``j`` reachable from ``i`` within two hops of
            same / successor / neighbour (map-matching transitions).
        successor: bool ``[Lg, Lg]`` direct successor edges.
        successor2: bool ``[Lg, Lg]`` successor of a successor.
        chain: int64 ``[Lg, C]`` straightest-successor chain of each lane (``-1`` ends it).
        lane_box: float64 ``[Lg, 4]`` (min x, min y, max x, max y) of each lane's samples.
    """

    points: np.ndarray
    attr: np.ndarray
    pose: np.ndarray
    samples: np.ndarray
    num_lanes: int
    lane_arc: np.ndarray
    reach: np.ndarray
    successor: np.ndarray
    successor2: np.ndarray
    chain: np.ndarray
    lane_box: np.ndarray

    @property
    def num_tokens(self) -> int:
        return int(self.points.shape[0])


def _polyline_pose(samples: np.ndarray) -> np.ndarray:
    """Arc-length midpoint and direction of evenly resampled polylines ``[T, P, 2]`` -> ``[T, 3]``."""
    p = samples.shape[1]
    i0, i1 = (p - 1) // 2, p // 2
    centre = 0.5 * (samples[:, i0] + samples[:, i1])
    lo, hi = (i0 - 1, i1 + 1) if i0 == i1 else (i0, i1)
    d = samples[:, hi] - samples[:, lo]
    return np.concatenate([centre, np.arctan2(d[:, 1], d[:, 0])[:, None]], axis=-1)


def _rotate_into(vec: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Vectors ``[..., K, 2]`` rotated by ``-yaw [...]``."""
    c = np.cos(yaw)[..., None]
    s = np.sin(yaw)[..., None]
    return np.stack([c * vec[..., 0] + s * vec[..., 1], -s * vec[..., 0] + c * vec[..., 1]], axis=-1)


def _point_features(samples: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(x, y, dx, dy) of samples ``[T, P, 2]`` in the token frames ``[T, 3]``."""
    local = to_frame(samples, pose[..., None, :])
    step = np.diff(local, axis=1)
    step = np.concatenate([step, step[:, -1:]], axis=1)
    return np.concatenate([local, step], axis=-1)


def _mean_widths(left: Polylines, right: Polylines, length: np.ndarray) -> np.ndarray:
    """Mean lane width (m): area of the polygon bounded by the two boundaries over the length.

    Vectorised over all lanes (one pass over the boundary vertices); exact for straight lanes of
    constant width, the mean width for tapering or curved ones.
    """
    ref = left.points[left.offsets[:-1]]  # each lane's first left vertex, for conditioning
    lp = left.points - np.repeat(ref, left.lengths, axis=0)
    rp = right.points - np.repeat(ref, right.lengths, axis=0)

    def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]

    def chain_sum(pts: np.ndarray, lines: Polylines) -> np.ndarray:
        cum = np.r_[0.0, np.cumsum(cross(pts[:-1], pts[1:]))]
        return cum[lines.offsets[1:] - 1] - cum[lines.offsets[:-1]]

    lf, ll = lp[left.offsets[:-1]], lp[left.offsets[1:] - 1]
    rf, rl = rp[right.offsets[:-1]], rp[right.offsets[1:] - 1]
    area2 = chain_sum(lp, left) + cross(ll, rl) - chain_sum(rp, right) + cross(rf, lf)
    return np.where(length > 1e-9, 0.5 * np.abs(area2) / np.maximum(length, 1e-9), 0.0)


def build_map_tokens(scenario_map: ScenarioMap, cfg: FeatureConfig) -> MapTokens:
    """Map tokens and lane topology of ``scenario_map`` (vectorised over lanes and crosswalks)."""
    lanes = scenario_map.lanes
    p = cfg.lane_points
    lg = lanes.num_lanes
    if lg:
        cl = lanes.centerlines.resample(p)
        length = np.linalg.norm(np.diff(cl, axis=1), axis=-1).sum(axis=1)
        width = _mean_widths(lanes.left_boundaries, lanes.right_boundaries, length)
        lane_types = np.asarray(lanes.lane_types, dtype=np.int64)
        lane_attr = np.stack(
            [
                np.asarray(lanes.is_intersection, dtype=np.float64),
                (np.asarray(lanes.left_neighbors) >= 0).astype(np.float64),
                (np.asarray(lanes.right_neighbors) >= 0).astype(np.float64),
                width,
                (lane_types == LaneType.VEHICLE).astype(np.float64),
                (lane_types == LaneType.BIKE).astype(np.float64),
                (lane_types == LaneType.BUS).astype(np.float64),
                np.zeros(lg),
            ],
            axis=-1,
        )
    else:
        cl = np.zeros((0, p, 2))
        lane_attr = np.zeros((0, LANE_ATTR_DIM))
    samples, attr = cl, lane_attr
    cw = scenario_map.crosswalks
    if cfg.include_crosswalks and len(cw.ids):
        mid = 0.5 * (np.asarray(cw.edge1, dtype=np.float64) + np.asarray(cw.edge2, dtype=np.float64))  # [C, 2, 2]
        u = np.linspace(0.0, 1.0, p)[None, :, None]
        cw_samples = mid[:, :1] + u * (mid[:, 1:] - mid[:, :1])
        cw_width = np.linalg.norm(np.asarray(cw.edge1) - np.asarray(cw.edge2), axis=-1).mean(axis=1)
        cw_attr = np.zeros((len(cw.ids), LANE_ATTR_DIM))
        cw_attr[:, 3] = cw_width
        cw_attr[:, 7] = 1.0
        samples = np.concatenate([cl, cw_samples], axis=0)
        attr = np.concatenate([lane_attr, cw_attr], axis=0)
    pose = _polyline_pose(samples) if len(samples) else np.zeros((0, 3))
    points = _point_features(samples, pose) if len(samples) else np.zeros((0, p, LANE_POINT_FEAT_DIM))

    # --- topology for the route command ---
    seg_len = np.linalg.norm(np.diff(cl, axis=1), axis=-1)  # [Lg, P-1]
    lane_arc = np.concatenate([np.zeros((lg, 1)), np.cumsum(seg_len, axis=1)], axis=1)
    succ = np.zeros((lg, lg), dtype=bool)
    edges = np.asarray(lanes.successors, dtype=np.int64).reshape(-1, 2)
    ok = (edges >= 0).all(axis=1) & (edges < lg).all(axis=1)
    edges = edges[ok]
    succ[edges[:, 0], edges[:, 1]] = True
    neigh = np.zeros((lg, lg), dtype=bool)
    for side in (lanes.left_neighbors, lanes.right_neighbors):
        side = np.asarray(side, dtype=np.int64)
        has = (side >= 0) & (side < lg)
        neigh[np.flatnonzero(has), side[has]] = True
    neigh |= neigh.T
    one = (np.eye(lg, dtype=bool) | succ | neigh).astype(np.float32)
    reach = (one @ one) > 0
    succ_f = succ.astype(np.float32)
    succ2 = (succ_f @ succ_f) > 0

    # straightest successor per lane, then chains of them
    straight = np.full(lg, -1, dtype=np.int64)
    if len(edges):
        d_end = cl[:, -1] - cl[:, -2]
        d_start = cl[:, 1] - cl[:, 0]
        yaw_end = np.arctan2(d_end[:, 1], d_end[:, 0])
        yaw_start = np.arctan2(d_start[:, 1], d_start[:, 0])
        turn = np.abs(wrap_angle(yaw_start[edges[:, 1]] - yaw_end[edges[:, 0]]))
        order = np.lexsort((edges[:, 1], turn, edges[:, 0]))
        first_from, first_idx = np.unique(edges[order, 0], return_index=True)
        straight[first_from] = edges[order[first_idx], 1]
    lane_len = lane_arc[:, -1] if lg else np.zeros(0)
    hops = [straight]
    covered = np.where(straight >= 0, lane_len[np.maximum(straight, 0)], np.inf) if lg else np.zeros(0)
    # hop loop (not over lanes): extend every chain until it covers the route length or ends
    while lg and len(hops) < _MAX_CHAIN_HOPS and np.any((hops[-1] >= 0) & (covered < cfg.route_length_m)):
        nxt = np.where(hops[-1] >= 0, straight[np.maximum(hops[-1], 0)], -1)
        covered = covered + np.where(nxt >= 0, lane_len[np.maximum(nxt, 0)], np.inf)
        hops.append(nxt)
    chain = np.stack(hops, axis=1) if lg else np.zeros((0, 1), dtype=np.int64)

    return MapTokens(
        points=points,
        attr=attr,
        pose=pose,
        samples=samples,
        num_lanes=lg,
        lane_arc=lane_arc,
        reach=reach,
        successor=succ,
        successor2=succ2,
        chain=chain,
        lane_box=np.concatenate([cl.min(axis=1), cl.max(axis=1)], axis=-1) if lg else np.zeros((0, 4)),
    )


# ------------------------------------------------------------------------------------------------
# route command
# ------------------------------------------------------------------------------------------------


def _project_onto_lanes(
    tokens: MapTokens, lanes: np.ndarray, pts: np.ndarray, yaw: np.ndarray, cfg: FeatureConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matching cost, distance and arc position of points ``[S, 2]`` (headings ``[S]``) on ``lanes [C]``.

    Returns ``cost [S, C]``, ``dist [S, C]`` (m) and ``arc [S, C]`` (m along the lane).
    """
    a = tokens.samples[lanes, :-1]  # [C, P-1, 2]
    seg = tokens.samples[lanes, 1:] - a
    len2 = np.maximum((seg**2).sum(-1), 1e-12)  # [C, P-1]
    seg_len = np.sqrt(len2)
    rel = pts[:, None, None, :] - a[None]  # [S, C, P-1, 2]
    t = np.clip((rel * seg[None]).sum(-1) / len2[None], 0.0, 1.0)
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
    trans = np.where(tokens.reach[np.ix_(cand, cand)], 0.0, _BLOCKED_TRANSITION_COST_M)  # [prev, next]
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


# ------------------------------------------------------------------------------------------------
# relative pose embedding
# ------------------------------------------------------------------------------------------------


def _rpe_block(pose: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """RPE of a few scenes, float64 math, float32 result (see :func:`relative_pose_encoding`)."""
    x, y = pose[..., 0], pose[..., 1]
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    dx = x[:, None, :] - x[:, :, None]  # [b, i, j] = x_j - x_i
    dy = y[:, None, :] - y[:, :, None]
    ci, si = c[:, :, None], s[:, :, None]
    cj, sj = c[:, None, :], s[:, None, :]
    dist = np.sqrt(dx * dx + dy * dy)
    pair = mask[:, :, None] & mask[:, None, :]
    inv = np.divide(1.0, dist, out=np.zeros_like(dist), where=pair & (dist > RPE_MIN_DIST_M))
    return np.stack(
        [(ci * dx + si * dy) * inv, (ci * dy - si * dx) * inv, (ci * cj + si * sj) * pair, (ci * sj - si * cj) * pair, dist * pair],
        axis=-1,
        dtype=np.float32,
    )


def relative_pose_encoding(pose: np.ndarray | torch.Tensor, mask: np.ndarray | torch.Tensor) -> np.ndarray | torch.Tensor:
    """SIMPL-style RPE between all tokens (CPU; numpy or torch in, same kind out).

    Args:
        pose: ``[B, N, 3]`` token (x, y, yaw) in a common frame (m, rad); computed in float64.
        mask: bool ``[B, N]`` real tokens.
    Returns:
        float32 ``[B, N, N, RPE_DIM]``; entry ``[b, i, j]`` describes token ``j`` from token ``i``:
        (cos a1, sin a1, cos a2, sin a2, distance) with ``a1`` the direction of ``p_j - p_i`` in
        ``i``'s frame and ``a2 = yaw_j - yaw_i``. Zero where either token is padding;
        (cos a1, sin a1) = 0 for coincident tokens.
    """
    is_torch = isinstance(pose, torch.Tensor)
    p = pose.detach().cpu().numpy() if is_torch else np.asarray(pose)
    m = mask.detach().cpu().numpy() if isinstance(mask, torch.Tensor) else np.asarray(mask)
    p = p.astype(np.float64, copy=False)
    b, n = p.shape[:2]
    out = np.empty((b, n, n, RPE_DIM), dtype=np.float32)
    chunk = max(1, _RPE_CHUNK_PAIRS // max(n * n, 1))  # a few scenes at a time stay in cache
    for i in range(0, b, chunk):  # loop over chunks of scenes only
        out[i : i + chunk] = _rpe_block(p[i : i + chunk], m[i : i + chunk].astype(bool))
    return torch.from_numpy(out) if is_torch else out


# ------------------------------------------------------------------------------------------------
# assembly (vectorised over the batch, agents and lanes)
# ------------------------------------------------------------------------------------------------


def _finite_difference_velocity(pos: np.ndarray, valid: np.ndarray, dt_s: float) -> np.ndarray:
    """Velocities ``[..., H, 2]`` from positions: backward difference, else forward, else 0."""
    step = np.diff(pos, axis=-2) / dt_s  # [..., H-1, 2]
    both = valid[..., 1:] & valid[..., :-1]  # [..., H-1]
    zero = np.zeros_like(pos[..., :1, :])
    fals = np.zeros_like(valid[..., :1])
    back = np.concatenate([zero, step], axis=-2)
    back_ok = np.concatenate([fals, both], axis=-1)
    fwd = np.concatenate([step, zero], axis=-2)
    fwd_ok = np.concatenate([both, fals], axis=-1)
    return np.where(back_ok[..., None], back, np.where(fwd_ok[..., None], fwd, 0.0))


def _window(x: np.ndarray, length: int, axis: int, fill) -> np.ndarray:
    """The last ``length`` entries of ``x`` along ``axis`` (left-padded with ``fill``)."""
    n = x.shape[axis]
    if n >= length:
        return np.take(x, np.arange(n - length, n), axis=axis)
    pad_shape = list(x.shape)
    pad_shape[axis] = length - n
    return np.concatenate([np.full(pad_shape, fill, dtype=x.dtype), x], axis=axis)


def _select_map_tokens(tokens: MapTokens, ego_xy: np.ndarray, cfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray]:
    """Nearest map tokens within ``lane_radius_m`` for each ego position ``[M, 2]``.

    Returns ``index`` int64 ``[M, L]`` and ``mask`` bool ``[M, L]`` (``L`` = the most kept).
    """
    m = ego_xy.shape[0]
    if tokens.num_tokens == 0:
        return np.zeros((m, 0), dtype=np.int64), np.zeros((m, 0), dtype=bool)
    d = np.sqrt(((tokens.samples[None] - ego_xy[:, None, None]) ** 2).sum(-1)).min(-1)  # [M, T]
    inside = d <= cfg.lane_radius_m
    key = np.where(inside, np.round(d, _ORDER_DECIMALS), np.inf)
    count = np.minimum(inside.sum(axis=1), cfg.max_lanes)
    n = int(count.max()) if m else 0
    order = np.argsort(key, axis=1, kind="stable")[:, :n]
    return order, np.arange(n)[None] < count[:, None]


def _assemble(
    pos: np.ndarray,
    head: np.ndarray,
    vel: np.ndarray,
    valid: np.ndarray,
    agent_type: np.ndarray,
    track_index: np.ndarray,
    scored: np.ndarray,
    fut_pos: np.ndarray,
    fut_valid: np.ndarray,
    lane_points: np.ndarray,
    lane_attr: np.ndarray,
    lane_pose_map: np.ndarray,
    lane_mask: np.ndarray,
    route_points: np.ndarray,
    route_mask: np.ndarray,
    kind: np.ndarray,
) -> SceneInputs:
    """Frame transforms and RPE for stacked, padded arrays (map frame in, :class:`SceneInputs` out).

    Shapes: ``pos [B, A, H, 2]``, ``head/valid [B, A, H]``, ``vel [B, A, H, 2]``, ``agent_type /
    track_index / scored [B, A]``, ``fut_pos [B, A, F, 2]``, ``fut_valid [B, A, F]``, ``lane_points
    [B, L, P, 4]`` (token frame), ``lane_attr [B, L, D]``, ``lane_pose_map [B, L, 3]``, ``lane_mask
    [B, L]``, ``route_points [B, R, 2]`` (ego frame), ``route_mask [B]``, ``kind [B]``. Agent 0 must be
    valid at the last history step in every scene.
    """
    agent_mask = valid[..., -1]
    cur_pose = np.concatenate([pos[:, :, -1], head[:, :, -1:]], axis=-1)  # [B, A, 3]
    origin = cur_pose[:, 0]  # [B, 3]
    valid = valid & agent_mask[..., None]
    local = to_frame(pos, cur_pose[..., None, :])  # [B, A, H, 2]
    dyaw = head - cur_pose[..., 2:3]
    lvel = _rotate_into(vel, cur_pose[..., 2])
    v = valid.astype(np.float64)
    hist = np.concatenate([local, np.cos(dyaw)[..., None], np.sin(dyaw)[..., None], lvel, v[..., None]], axis=-1)
    hist = np.where(valid[..., None], hist, 0.0)  # unobserved values are undefined (maybe NaN)
    fut_valid = fut_valid & agent_mask[..., None]
    fut = np.where(fut_valid[..., None], to_frame(fut_pos, cur_pose[..., None, :]), 0.0)

    def scene_pose(pose_map: np.ndarray, mask: np.ndarray) -> np.ndarray:
        xy = to_frame(pose_map[..., :2], origin[..., None, :])
        yaw = wrap_angle(pose_map[..., 2] - origin[:, None, 2])
        return np.where(mask[..., None], np.concatenate([xy, yaw[..., None]], axis=-1), 0.0)

    agent_pose = scene_pose(cur_pose, agent_mask)
    lane_pose = scene_pose(lane_pose_map, lane_mask)
    rpe = relative_pose_encoding(
        np.concatenate([agent_pose, lane_pose], axis=1), np.concatenate([agent_mask, lane_mask], axis=1)
    )

    f32 = torch.float32
    return SceneInputs(
        agent_hist=torch.as_tensor(hist, dtype=f32),
        agent_type=torch.as_tensor(np.where(agent_mask, agent_type, PAD_AGENT_TYPE), dtype=torch.int64),
        agent_pose=torch.as_tensor(agent_pose, dtype=f32),
        agent_mask=torch.as_tensor(agent_mask),
        agent_track_index=torch.as_tensor(np.where(agent_mask, track_index, -1), dtype=torch.int64),
        lane_points=torch.as_tensor(lane_points * lane_mask[..., None, None], dtype=f32),
        lane_attr=torch.as_tensor(lane_attr * lane_mask[..., None], dtype=f32),
        lane_pose=torch.as_tensor(lane_pose, dtype=f32),
        lane_mask=torch.as_tensor(lane_mask),
        rpe=torch.from_numpy(rpe),
        route_points=torch.as_tensor(route_points * route_mask[:, None, None], dtype=f32),
        route_mask=torch.as_tensor(route_mask),
        fut_pos=torch.as_tensor(fut, dtype=f32),
        fut_valid=torch.as_tensor(fut_valid),
        scored_mask=torch.as_tensor(scored & agent_mask),
        origin=torch.as_tensor(origin, dtype=torch.float64),
        kind=torch.as_tensor(kind, dtype=torch.int64),
    )


def _kind_index(kind: ScenarioKind | str | int) -> int:
    if isinstance(kind, (int, np.integer)) and not isinstance(kind, bool):
        if not 0 <= int(kind) < len(KIND_INDEX):
            raise ValueError(f"kind index {kind} outside [0, {len(KIND_INDEX)})")
        return int(kind)
    return KIND_INDEX[ScenarioKind.parse(kind)]


# ------------------------------------------------------------------------------------------------
# public builders
# ------------------------------------------------------------------------------------------------


def build_from_states(
    tokens: MapTokens,
    positions: np.ndarray,
    headings: np.ndarray,
    valid: np.ndarray,
    agent_types: np.ndarray,
    cfg: FeatureConfig,
    *,
    velocities: np.ndarray | None = None,
    track_index: np.ndarray | None = None,
    scored: np.ndarray | None = None,
    future_positions: np.ndarray | None = None,
    future_valid: np.ndarray | None = None,
    route: np.ndarray | None = None,
    kind: ScenarioKind | str | int = ScenarioKind.STREET,
) -> SceneInputs:
    """Scene tensors for ``M`` pseudo-observations of one scene, vectorised over ``M`` as well.

    The agents are taken as given (no selection, no reordering): slot ``a`` of the output is
    slot ``a`` of the input, agent 0 is the ego, and a slot is real (``agent_mask``) where the
    agent is valid at the last history step. This is the entry used by tree builders, which
    shift a root scene's history by ``t_b`` steps and append predicted means (``M`` = branches
    x modes), and it is what :func:`build_scene_inputs` runs after selecting agents.

    Args:
        tokens: :func:`build_map_tokens` of the shared map (reuse it across calls).
        positions: float ``[M, A, H', 2]`` map frame; the last step is "now". ``H' >= H`` keeps the
            last ``cfg.history_steps``; shorter histories are left-padded as unobserved.
        headings: float ``[M, A, H']`` radians.
        valid: bool ``[M, A, H']``.
        agent_types: int ``[A]`` (or ``[M, A]``) :class:`ObjectType` values.
        cfg: feature settings.
        velocities: float ``[M, A, H', 2]`` m/s, map frame; ``None`` (or
            ``cfg.velocity_from_positions``) derives them from the positions.
        track_index: int ``[A]`` (or ``[M, A]``) index into the source tracks; default ``arange(A)``.
        scored: bool ``[A]`` (or ``[M, A]``); default all False.
        future_positions: float ``[M, A, F', 2]`` ground truth after "now" (map frame); ``None``
            gives zeros with ``fut_valid`` False. Longer futures are cut, shorter padded.
        future_valid: bool ``[M, A, F']`` (required with ``future_positions``).
        route: float ``[Q, 2]`` route polyline in the map frame shared by all ``M`` (e.g. the
            planner's route), or ``None`` for no route command.
        kind: scenario kind (enum, name or index).
    Returns:
        :class:`SceneInputs` with batch ``M``, ``A`` agents and the most map tokens kept over ``M``.
    Raises:
        ValueError: inconsistent shapes, or the ego (agent 0) unobserved at the last step.
    """
    positions = np.asarray(positions, dtype=np.float64)
    headings = np.asarray(headings, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    if positions.ndim != 4 or positions.shape[-1] != 2:
        raise ValueError(f"build_from_states: positions must be [M, A, H, 2], got {positions.shape}")
    m, a, h_in = positions.shape[:3]
    if headings.shape != (m, a, h_in) or valid.shape != (m, a, h_in):
        raise ValueError(
            f"build_from_states: headings {headings.shape} and valid {valid.shape} must be {(m, a, h_in)}"
        )
    if a == 0 or not valid[:, 0, -1].all():
        bad = np.flatnonzero(~valid[:, 0, -1]) if a else np.arange(m)
        raise ValueError(f"build_from_states: ego (agent 0) not observed at the last step in rows {bad[:8].tolist()}")

    def per_agent(x: np.ndarray | None, default: np.ndarray, name: str, dtype) -> np.ndarray:
        arr = default if x is None else np.asarray(x, dtype=dtype)
        if arr.shape == (a,):
            arr = np.broadcast_to(arr, (m, a))
        if arr.shape != (m, a):
            raise ValueError(f"build_from_states: {name} must be [A] or [M, A] = {(m, a)}, got {arr.shape}")
        return arr

    agent_types = per_agent(agent_types, np.zeros(a), "agent_types", np.int64)
    track_index = per_agent(track_index, np.arange(a), "track_index", np.int64)
    scored = per_agent(scored, np.zeros(a, dtype=bool), "scored", bool)

    h = cfg.history_steps
    pos = _window(positions, h, 2, 0.0)
    head = _window(headings, h, 2, 0.0)
    val = _window(valid, h, 2, False)
    if velocities is None or cfg.velocity_from_positions:
        vel = _finite_difference_velocity(pos, val, cfg.dt_s)
    else:
        velocities = np.asarray(velocities, dtype=np.float64)
        if velocities.shape != positions.shape:
            raise ValueError(f"build_from_states: velocities {velocities.shape} must match positions {positions.shape}")
        vel = _window(velocities, h, 2, 0.0)

    f = cfg.future_steps
    if future_positions is None:
        fut = np.zeros((m, a, f, 2))
        fut_val = np.zeros((m, a, f), dtype=bool)
    else:
        fut_in = np.asarray(future_positions, dtype=np.float64)
        fv_in = np.asarray(future_valid, dtype=bool) if future_valid is not None else None
        if fut_in.ndim != 4 or fut_in.shape[:2] != (m, a) or fv_in is None or fv_in.shape != fut_in.shape[:3]:
            raise ValueError(
                f"build_from_states: future_positions must be [M, A, F, 2] with future_valid [M, A, F]; got "
                f"{fut_in.shape} and {None if fv_in is None else fv_in.shape}"
            )
        n = min(f, fut_in.shape[2])
        fut = np.zeros((m, a, f, 2))
        fut_val = np.zeros((m, a, f), dtype=bool)
        fut[:, :, :n] = fut_in[:, :, :n]
        fut_val[:, :, :n] = fv_in[:, :, :n]

    ego_pose = np.concatenate([pos[:, 0, -1], head[:, 0, -1:]], axis=-1)  # [M, 3]
    idx, lmask = _select_map_tokens(tokens, ego_pose[:, :2], cfg)
    if route is not None:
        route_pts, route_ok = route_points_from_polyline(route, ego_pose, cfg)
    else:
        route_pts, route_ok = np.zeros((m, cfg.route_points, ROUTE_FEAT_DIM)), np.zeros(m, dtype=bool)
    return _assemble(
        pos, head, vel, val,
        agent_types, track_index, scored,
        fut, fut_val,
        tokens.points[idx], tokens.attr[idx], tokens.pose[idx], lmask,
        route_pts, route_ok,
        np.full(m, _kind_index(kind)),
    )  # fmt: skip


@dataclass(frozen=True)
class _SceneArrays:
    """Selected, windowed arrays of one scene before padding (``A`` agents, ``L`` tokens)."""

    pos: np.ndarray  # [A, H, 2]
    head: np.ndarray  # [A, H]
    vel: np.ndarray  # [A, H, 2]
    valid: np.ndarray  # [A, H]
    agent_type: np.ndarray  # [A]
    track_index: np.ndarray  # [A]
    scored: np.ndarray  # [A]
    fut_pos: np.ndarray  # [A, F, 2]
    fut_valid: np.ndarray  # [A, F]
    lane_points: np.ndarray  # [L, P, 4]
    lane_attr: np.ndarray  # [L, D]
    lane_pose: np.ndarray  # [L, 3]
    route_points: np.ndarray  # [R, 2]
    route_ok: bool
    kind: int


def _is_scored(categories: np.ndarray) -> np.ndarray:
    c = np.asarray(categories)
    return (c == _SCORED_CATEGORIES[0]) | (c == _SCORED_CATEGORIES[1])


def select_agents(scenario: Scenario, cfg: FeatureConfig) -> np.ndarray:
    """Track indices of the scene's agents: ego first, then by distance (see module docstring).

    Returns int64 ``[A]`` with ``A <= max_agents``.
    Raises:
        ScenarioError: the ego is not observed at the current step.
    """
    t = scenario.tracks
    cur = scenario.current_step
    ego = scenario.ego_index
    if not t.valid[ego, cur]:
        raise ScenarioError(f"{scenario.scenario_id}: ego track not observed at the current step {cur}")
    obs = t.valid[:, cur]
    dist = np.linalg.norm(t.positions[:, cur] - t.positions[ego, cur], axis=-1)
    key = np.round(np.where(obs, dist, np.inf), _ORDER_DECIMALS)
    scored = _is_scored(t.categories)
    cand = obs & ((dist <= cfg.agent_radius_m) | scored)
    cand[ego] = False
    idx = np.flatnonzero(cand)
    if len(idx) > cfg.max_agents - 1:  # keep scored agents first, then the nearest others
        pri = np.lexsort((idx, key[idx], ~scored[idx]))
        idx = np.sort(idx[pri[: cfg.max_agents - 1]])
    idx = idx[np.lexsort((idx, key[idx]))]
    return np.r_[ego, idx].astype(np.int64)


def _scene_arrays(
    scenario: Scenario, cfg: FeatureConfig, tokens: MapTokens, route: np.ndarray | None
) -> _SceneArrays:
    t = scenario.tracks
    cur = scenario.current_step
    sel = select_agents(scenario, cfg)
    h, f = cfg.history_steps, cfg.future_steps
    steps = np.arange(cur - h + 1, cur + 1)
    inside = steps >= 0
    steps_c = np.maximum(steps, 0)
    valid = t.valid[sel][:, steps_c] & inside[None]
    pos = t.positions[sel][:, steps_c]
    head = t.headings[sel][:, steps_c]
    if cfg.velocity_from_positions:
        vel = _finite_difference_velocity(pos, valid, cfg.dt_s)
    else:
        vel = t.velocities[sel][:, steps_c]
    fsteps = np.arange(cur + 1, cur + f + 1)
    finside = fsteps < t.num_steps
    fsteps_c = np.minimum(fsteps, t.num_steps - 1)
    fut_valid = t.valid[sel][:, fsteps_c] & finside[None]
    fut_pos = t.positions[sel][:, fsteps_c]
    ego_pose = np.array([[*t.positions[scenario.ego_index, cur], t.headings[scenario.ego_index, cur]]])
    idx, lmask = _select_map_tokens(tokens, ego_pose[:, :2], cfg)
    idx = idx[0][lmask[0]]
    if route is None:
        route = scenario_route_polyline(scenario, tokens, cfg)
    if route is None:
        route_pts, route_ok = np.zeros((cfg.route_points, ROUTE_FEAT_DIM)), False
    else:
        pts, ok = route_points_from_polyline(route, ego_pose, cfg)
        route_pts, route_ok = pts[0], bool(ok[0])
    return _SceneArrays(
        pos=pos, head=head, vel=vel, valid=valid,
        agent_type=np.asarray(t.object_types, dtype=np.int64)[sel],
        track_index=sel,
        scored=_is_scored(t.categories[sel]),
        fut_pos=fut_pos, fut_valid=fut_valid,
        lane_points=tokens.points[idx], lane_attr=tokens.attr[idx], lane_pose=tokens.pose[idx],
        route_points=route_pts, route_ok=route_ok,
        kind=KIND_INDEX[ScenarioKind.parse(scenario.kind)],
    )  # fmt: skip


def _pad_stack(arrays: Sequence[np.ndarray], length: int, fill) -> np.ndarray:
    """Stack ``[n_i, ...]`` arrays into ``[B, length, ...]`` padded with ``fill``."""
    first = arrays[0]
    out = np.full((len(arrays), length, *first.shape[1:]), fill, dtype=first.dtype)
    for i, arr in enumerate(arrays):  # loop over scenes of the batch only
        out[i, : len(arr)] = arr
    return out


def build_scene_inputs(
    scenarios: Sequence[Scenario],
    cfg: FeatureConfig,
    route_override: Sequence[np.ndarray | None] | None = None,
    map_tokens: Sequence[MapTokens] | None = None,
) -> SceneInputs:
    """Scene tensors of a batch of scenarios (padded to the batch's most agents / map tokens).

    Args:
        scenarios: ``B`` scenarios; each uses its own ``current_step``.
        cfg: feature settings.
        route_override: per scenario, a route polyline ``[Q, 2]`` in the map frame (e.g. a
            turn-left / straight / turn-right candidate, or the planner's route) that replaces
            the route derived from the ground-truth future, or ``None`` to derive it.
        map_tokens: per scenario, precomputed :func:`build_map_tokens` (else computed here).
    Returns:
        :class:`SceneInputs` with batch ``B``.
    Raises:
        ScenarioError: a scenario's ego is unobserved at the current step.
        ValueError: ``route_override`` / ``map_tokens`` length differs from ``scenarios``.
    """
    b = len(scenarios)
    if b == 0:
        raise ValueError("build_scene_inputs: no scenarios given")
    routes = list(route_override) if route_override is not None else [None] * b
    toks = list(map_tokens) if map_tokens is not None else [build_map_tokens(s.map, cfg) for s in scenarios]
    if len(routes) != b or len(toks) != b:
        raise ValueError(
            f"build_scene_inputs: {b} scenarios but {len(routes)} route overrides and {len(toks)} map tokens"
        )
    per = [_scene_arrays(s, cfg, tk, r) for s, tk, r in zip(scenarios, toks, routes)]
    a = max(len(p.track_index) for p in per)
    lanes = max(len(p.lane_pose) for p in per)
    if lanes == 0:
        lane_points = np.zeros((b, 0, cfg.lane_points, LANE_POINT_FEAT_DIM))
        lane_attr = np.zeros((b, 0, LANE_ATTR_DIM))
        lane_pose = np.zeros((b, 0, 3))
    else:
        lane_points = _pad_stack([p.lane_points for p in per], lanes, 0.0)
        lane_attr = _pad_stack([p.lane_attr for p in per], lanes, 0.0)
        lane_pose = _pad_stack([p.lane_pose for p in per], lanes, 0.0)
    lane_mask = np.arange(lanes)[None] < np.array([len(p.lane_pose) for p in per])[:, None]
    return _assemble(
        _pad_stack([p.pos for p in per], a, 0.0),
        _pad_stack([p.head for p in per], a, 0.0),
        _pad_stack([p.vel for p in per], a, 0.0),
        _pad_stack([p.valid for p in per], a, False),
        _pad_stack([p.agent_type for p in per], a, PAD_AGENT_TYPE),
        _pad_stack([p.track_index for p in per], a, -1),
        _pad_stack([p.scored for p in per], a, False),
        _pad_stack([p.fut_pos for p in per], a, 0.0),
        _pad_stack([p.fut_valid for p in per], a, False),
        lane_points, lane_attr, lane_pose, lane_mask,
        np.stack([p.route_points for p in per]),
        np.array([p.route_ok for p in per]),
        np.array([p.kind for p in per]),
    )  # fmt: skip


# ------------------------------------------------------------------------------------------------
# collation
# ------------------------------------------------------------------------------------------------

_AGENT_FIELDS: Final[dict[str, float | int | bool]] = {
    "agent_hist": 0.0,
    "agent_type": PAD_AGENT_TYPE,
    "agent_pose": 0.0,
    "agent_mask": False,
    "agent_track_index": -1,
    "fut_pos": 0.0,
    "fut_valid": False,
    "scored_mask": False,
}
_LANE_FIELDS: Final[dict[str, float | bool]] = {
    "lane_points": 0.0,
    "lane_attr": 0.0,
    "lane_pose": 0.0,
    "lane_mask": False,
}


def _pad_dim1(x: torch.Tensor, length: int, fill) -> torch.Tensor:
    if x.shape[1] == length:
        return x
    out = torch.full((x.shape[0], length, *x.shape[2:]), fill, dtype=x.dtype)
    out[:, : x.shape[1]] = x
    return out


def collate_scene_inputs(items: Sequence[SceneInputs]) -> SceneInputs:
    """Concatenate scene batches along ``B``, padding agents and map tokens to the largest.

    The RPE is padded block-wise (agent-agent, agent-lane, lane-agent, lane-lane), so a real
    entry keeps its value and every pair with a padding token is zero.
    """
    if not items:
        raise ValueError("collate_scene_inputs: empty list")
    a = max(x.num_agents for x in items)
    lanes = max(x.num_lanes for x in items)
    out: dict[str, torch.Tensor] = {}
    for name, fill in {**_AGENT_FIELDS, **_LANE_FIELDS}.items():
        length = a if name in _AGENT_FIELDS else lanes
        out[name] = torch.cat([_pad_dim1(getattr(x, name), length, fill) for x in items], dim=0)
    rpes = []
    for x in items:  # loop over the collated batches only
        rpe = torch.zeros((x.batch_size, a + lanes, a + lanes, RPE_DIM), dtype=x.rpe.dtype)
        ai, li = x.num_agents, x.num_lanes
        rpe[:, :ai, :ai] = x.rpe[:, :ai, :ai]
        rpe[:, :ai, a : a + li] = x.rpe[:, :ai, ai:]
        rpe[:, a : a + li, :ai] = x.rpe[:, ai:, :ai]
        rpe[:, a : a + li, a : a + li] = x.rpe[:, ai:, ai:]
        rpes.append(rpe)
    out["rpe"] = torch.cat(rpes, dim=0)
    for name in ("route_points", "route_mask", "origin", "kind"):
        out[name] = torch.cat([getattr(x, name) for x in items], dim=0)
    return SceneInputs(**out)


def trim_scene_inputs(inputs: SceneInputs) -> SceneInputs:
    """Drop trailing padding slots (agents and map tokens masked out in every scene)."""
    a = int(inputs.agent_mask.any(0).nonzero().max()) + 1 if inputs.agent_mask.any() else 0
    lanes = int(inputs.lane_mask.any(0).nonzero().max()) + 1 if inputs.lane_mask.any() else 0
    changes = {name: getattr(inputs, name)[:, :a] for name in _AGENT_FIELDS}
    changes.update({name: getattr(inputs, name)[:, :lanes] for name in _LANE_FIELDS})
    na = inputs.num_agents
    keep = torch.cat([torch.arange(a), na + torch.arange(lanes)])
    changes["rpe"] = inputs.rpe[:, keep][:, :, keep]
    return inputs.replace(**changes)


__all__ = [
    "AGENT_FEAT_DIM",
    "FEATURE_CODE_VERSION",
    "FeatureConfig",
    "MapTokens",
    "build_from_states",
    "build_map_tokens",
    "build_scene_inputs",
    "collate_scene_inputs",
    "relative_pose_encoding",
    "route_points_from_polyline",
    "route_polyline_from_path",
    "scenario_route_polyline",
    "select_agents",
    "trim_scene_inputs",
]
