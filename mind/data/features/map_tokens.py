"""Map tokens of a :class:`~mind.data.scenario.ScenarioMap`, independent of any ego pose.

One token per lane segment (its centerline resampled to ``lane_points`` points equally spaced by
arc length), followed by one per crosswalk (the line midway between its two edges) when
``include_crosswalks`` is set. A token's pose is its arc-length midpoint and the direction of the
centerline there. ``lane_points`` holds (x, y, dx, dy) per point in that frame, ``dx, dy`` being
the step to the next point (the last point repeats the previous step). ``lane_attr`` =
(is_intersection, has_left_neighbor, has_right_neighbor, width_m, is_vehicle_lane, is_bike_lane,
is_bus_lane, is_crosswalk). :func:`select_map_tokens` keeps the tokens whose nearest resampled
point is within ``lane_radius_m`` of the ego, nearest first, capped at ``max_lanes``.

:class:`MapTokens` also carries the lane topology the route command needs (reachability for
map matching, successor chains); it is computed once per map and reused for every ego pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from mind.core.geometry import to_frame
from mind.data.batch import LANE_ATTR_DIM, LANE_POINT_FEAT_DIM
from mind.data.features.config import ORDER_DECIMALS, FeatureConfig
from mind.data.scenario import LaneGraph, Polylines, ScenarioMap
from mind.types import LaneType, wrap_angle

#: Most straightest-successor hops in a lane's chain.
MAX_CHAIN_HOPS: Final[int] = 64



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
    cl, samples, attr = _token_samples(scenario_map, cfg)
    pose = _polyline_pose(samples) if len(samples) else np.zeros((0, 3))
    points = _point_features(samples, pose) if len(samples) else np.zeros((0, p, LANE_POINT_FEAT_DIM))
    lane_arc, reach, succ, succ2, edges = _lane_topology(lanes, cl)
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
        chain=_straightest_chains(cl, edges, lane_arc, cfg.route_length_m),
        lane_box=np.concatenate([cl.min(axis=1), cl.max(axis=1)], axis=-1) if lg else np.zeros((0, 4)),
    )


def _token_samples(scenario_map: ScenarioMap, cfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Resampled token polylines and attributes: lanes first, then the crosswalks.

    Returns ``centerlines`` float64 ``[Lg, P, 2]`` (lanes only), ``samples`` float64 ``[T, P, 2]``
    and ``attr`` float64 ``[T, LANE_ATTR_DIM]``, map frame (m).
    """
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
    return cl, samples, attr


def _lane_topology(
    lanes: LaneGraph, cl: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Topology for the route command, from centerlines ``cl`` float64 ``[Lg, P, 2]``.

    Returns ``lane_arc`` float64 ``[Lg, P]`` (m), ``reach``, ``successor`` and ``successor2`` bool
    ``[Lg, Lg]`` (see :class:`MapTokens`) and the valid successor ``edges`` int64 ``[E, 2]``.
    """
    lg = lanes.num_lanes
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
    return lane_arc, reach, succ, succ2, edges


def _straightest_chains(cl: np.ndarray, edges: np.ndarray, lane_arc: np.ndarray, route_length_m: float) -> np.ndarray:
    """Straightest successor per lane, then chains of them: int64 ``[Lg, C]`` (``-1`` ends a chain).

    A chain grows until it covers ``route_length_m`` beyond its lane or ends (at most
    :data:`MAX_CHAIN_HOPS` hops).
    """
    lg = len(cl)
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
    while lg and len(hops) < MAX_CHAIN_HOPS and np.any((hops[-1] >= 0) & (covered < route_length_m)):
        nxt = np.where(hops[-1] >= 0, straight[np.maximum(hops[-1], 0)], -1)
        covered = covered + np.where(nxt >= 0, lane_len[np.maximum(nxt, 0)], np.inf)
        hops.append(nxt)
    return np.stack(hops, axis=1) if lg else np.zeros((0, 1), dtype=np.int64)


def select_map_tokens(tokens: MapTokens, ego_xy: np.ndarray, cfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray]:
    """Nearest map tokens within ``lane_radius_m`` for each ego position ``[M, 2]``.

    Returns ``index`` int64 ``[M, L]`` and ``mask`` bool ``[M, L]`` (``L`` = the most kept).
    """
    m = ego_xy.shape[0]
    if tokens.num_tokens == 0:
        return np.zeros((m, 0), dtype=np.int64), np.zeros((m, 0), dtype=bool)
    d = np.sqrt(((tokens.samples[None] - ego_xy[:, None, None]) ** 2).sum(-1)).min(-1)  # [M, T]
    inside = d <= cfg.lane_radius_m
    key = np.where(inside, np.round(d, ORDER_DECIMALS), np.inf)
    count = np.minimum(inside.sum(axis=1), cfg.max_lanes)
    n = int(count.max()) if m else 0
    order = np.argsort(key, axis=1, kind="stable")[:, :n]
    return order, np.arange(n)[None] < count[:, None]
