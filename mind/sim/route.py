"""Routes: polylines with arc length, projection onto them, and lane-graph matching of a driven path.

The ego route on AV2 is the chain of lanes its logged future drives. The lanes are found by a
Viterbi match of the logged positions onto the lane graph: at each logged step the emission cost of
a lane is the squared lateral distance to its centerline plus a heading penalty; a transition is free
when the lane stays the same or goes to a successor, costs ``lane_change_cost`` to a left/right
neighbour, and is forbidden otherwise. The decoded lane chain is joined into one polyline and
extended along the straightest successors (and finally straight ahead) until it is at least
``min_length_m`` long, so that a planner never runs off its route.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from mind.core.geometry import Route, dedupe_points, extend_straight, polyline_length, project_to_polyline
from mind.data.scenario import LaneGraph
from mind.types import wrap_angle
from mind.utils.validate import check_numeric_fields

logger = logging.getLogger(__name__)


# ------------------------------------------------------------------------------------------------
# lane graph matching
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MatchConfig:
    """Settings of the lane matching.

    Attributes:
        heading_weight: emission cost per rad² of heading difference (m² per rad²).
        max_lateral_m: a lane farther than this from a point is not a candidate for it.
        lane_change_cost: transition cost to a left/right neighbour (m²).
        min_length_m: extend the matched route to at least this length.
        extension_m: final straight extension after the last lane.
        backward_m: straight extension before the first point.
    """

    heading_weight: float = 20.0
    max_lateral_m: float = 4.0
    lane_change_cost: float = 25.0
    min_length_m: float = 150.0
    extension_m: float = 30.0
    backward_m: float = 10.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "MatchConfig")
        for key in ("heading_weight", "max_lateral_m", "lane_change_cost", "min_length_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"MatchConfig.{key}={getattr(self, key)} must be > 0")
        for key in ("extension_m", "backward_m"):
            if getattr(self, key) < 0:
                raise ValueError(f"MatchConfig.{key}={getattr(self, key)} must be >= 0")


def _lane_point_costs(lanes: LaneGraph, points: np.ndarray, headings: np.ndarray, cfg: MatchConfig) -> np.ndarray:
    """Emission costs ``[N, L]`` of points ``[N, 2]`` with headings ``[N]`` on every lane."""
    cl = lanes.centerlines
    seg_keep = np.ones(max(len(cl.points) - 1, 0), dtype=bool)
    seg_keep[cl.offsets[1:-1] - 1] = False
    a = cl.points[:-1][seg_keep]
    b = cl.points[1:][seg_keep]
    seg_lane = np.repeat(np.arange(lanes.num_lanes), np.maximum(cl.lengths - 1, 0))
    ab = b - a
    t = np.clip(np.sum((points[:, None] - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-18), 0.0, 1.0)
    d2 = np.sum((points[:, None] - (a + t[..., None] * ab)) ** 2, -1)  # [N, S]
    dh = wrap_angle(headings[:, None] - np.arctan2(ab[:, 1], ab[:, 0]))
    cost = d2 + cfg.heading_weight * dh**2
    cost = np.where(d2 <= cfg.max_lateral_m**2, cost, np.inf)
    out = np.full((len(points), lanes.num_lanes), np.inf)
    np.minimum.at(out, (slice(None), seg_lane), cost)
    return out


def _transition_costs(lanes: LaneGraph, cfg: MatchConfig) -> np.ndarray:
    """``[L, L]`` transition cost from lane i to lane j."""
    n = lanes.num_lanes
    trans = np.full((n, n), np.inf)
    trans[np.arange(n), np.arange(n)] = 0.0
    if len(lanes.successors):
        trans[lanes.successors[:, 0], lanes.successors[:, 1]] = 0.0
    for nb in (lanes.left_neighbors, lanes.right_neighbors):
        has = np.flatnonzero(nb >= 0)
        trans[has, nb[has]] = np.minimum(trans[has, nb[has]], cfg.lane_change_cost)
    return trans


def match_lanes(
    lanes: LaneGraph, points: np.ndarray, headings: np.ndarray, cfg: MatchConfig | None = None
) -> np.ndarray:
    """Lane chain driven by a path: Viterbi decode (module docstring), consecutive repeats removed.

    Args:
        lanes: the lane graph.
        points: ``[N, 2]`` path positions (time order).
        headings: ``[N]`` radians.
    Returns:
        int64 ``[R]`` lane indices (empty when no lane is near the path).
    """
    cfg = cfg or MatchConfig()
    if lanes.num_lanes == 0 or len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    emis = _lane_point_costs(lanes, points, headings, cfg)
    usable = np.isfinite(emis).any(axis=1)
    emis = emis[usable]
    if len(emis) == 0:
        return np.zeros(0, dtype=np.int64)
    trans = _transition_costs(lanes, cfg)
    # Viterbi over the path samples (a one-off set-up computation, not on a per-step path)
    cost = emis[0]
    back = np.zeros(emis.shape, dtype=np.int64)
    for k in range(1, len(emis)):
        total = cost[:, None] + trans  # [L_from, L_to]
        back[k] = np.argmin(total, axis=0)
        cost = total[back[k], np.arange(lanes.num_lanes)] + emis[k]
    state = int(np.argmin(cost))
    if not np.isfinite(cost[state]):
        return np.zeros(0, dtype=np.int64)
    path = [state]
    for k in range(len(emis) - 1, 0, -1):
        state = int(back[k, state])
        path.append(state)
    seq = np.array(path[::-1], dtype=np.int64)
    keep = np.concatenate([[True], seq[1:] != seq[:-1]])
    return seq[keep]


def lane_turn(lanes: LaneGraph, index: np.ndarray) -> np.ndarray:
    """Total heading change (rad, left positive) from start to end of lanes ``[K]``."""
    cl = lanes.centerlines
    i = np.asarray(index, dtype=np.int64)
    start, end = cl.offsets[i], cl.offsets[i + 1] - 1
    d0 = cl.points[np.minimum(start + 1, end)] - cl.points[start]
    d1 = cl.points[end] - cl.points[np.maximum(end - 1, start)]
    return wrap_angle(np.arctan2(d1[:, 1], d1[:, 0]) - np.arctan2(d0[:, 1], d0[:, 0]))


def extend_lane_chain(
    lanes: LaneGraph, chain: np.ndarray, min_length_m: float, maneuver: str = "straight", max_lanes: int = 32
) -> np.ndarray:
    """Append successors to ``chain`` until its centerlines reach ``min_length_m``; at each fork the
    successor with the smallest absolute turn (``"straight"``), the largest left turn (``"left"``) or
    the largest right turn (``"right"``) is taken."""
    chain = list(np.asarray(chain, dtype=np.int64))
    if not chain:
        return np.zeros(0, dtype=np.int64)
    lengths = np.array([polyline_length(lanes.centerlines[i]) for i in chain])
    total = float(lengths.sum())
    while total < min_length_m and len(chain) < max_lanes:
        succ = lanes.successors[lanes.successors[:, 0] == chain[-1], 1] if len(lanes.successors) else []
        succ = [s for s in succ if s not in chain]
        if not succ:
            break
        nxt = int(pick_branch(lanes, np.asarray(succ), maneuver))
        chain.append(nxt)
        total += polyline_length(lanes.centerlines[nxt])
    return np.asarray(chain, dtype=np.int64)


def pick_branch(lanes: LaneGraph, candidates: np.ndarray, maneuver: str) -> int:
    """One of ``candidates`` (lane indices) by manoeuvre ``straight | left | right``."""
    turns = lane_turn(lanes, candidates)
    if maneuver == "straight":
        return int(candidates[np.argmin(np.abs(turns))])
    if maneuver == "left":
        return int(candidates[np.argmax(turns)])
    if maneuver == "right":
        return int(candidates[np.argmin(turns)])
    raise ValueError(f"unknown manoeuvre {maneuver!r}; expected straight, left or right")


def chain_polyline(lanes: LaneGraph, chain: np.ndarray) -> np.ndarray:
    """Concatenated centerlines of a lane chain ``[R]`` -> ``[P, 2]`` (joints deduplicated)."""
    return dedupe_points(np.concatenate([lanes.centerlines[int(i)] for i in chain]))


def route_from_path(
    lanes: LaneGraph,
    points: np.ndarray,
    headings: np.ndarray,
    cfg: MatchConfig | None = None,
    maneuver: str = "straight",
) -> Route:
    """The route a driven path follows on the lane graph (module docstring).

    Falls back to the path itself (extended straight) when no lane matches it.

    Args:
        points: ``[N, 2]`` path positions in time order; headings: ``[N]``.
        maneuver: branch choice used when extending beyond the path's last lane.
    """
    cfg = cfg or MatchConfig()
    chain = match_lanes(lanes, points, headings, cfg)
    if len(chain) == 0:
        logger.info("route: no lane matches the path; using the path itself")
        pts = dedupe_points(points, 0.1)
        if len(pts) < 2:  # standing still: a straight line along the heading
            d = np.array([np.cos(headings[0]), np.sin(headings[0])])
            pts = np.stack([points[0], points[0] + d])
        return Route.from_points(extend_straight(pts, max(cfg.extension_m, cfg.min_length_m), cfg.backward_m))
    chain = extend_lane_chain(lanes, chain, cfg.min_length_m, maneuver)
    poly = chain_polyline(lanes, chain)
    # start the route at the path's first point projected onto the chain (minus the backward margin)
    s_all = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    s0, _ = project_to_polyline(points[0], poly, s_all)
    keep = s_all > s0
    poly = np.concatenate([np.stack([np.interp(s0, s_all, poly[:, 0]), np.interp(s0, s_all, poly[:, 1])])[None], poly[keep]])
    if len(dedupe_points(poly)) < 2:
        poly = np.concatenate([poly, poly[-1:] + np.array([[np.cos(headings[-1]), np.sin(headings[-1])]])])
    return Route.from_points(extend_straight(poly, cfg.extension_m, cfg.backward_m), chain)
