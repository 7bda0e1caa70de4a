"""Scenario kind (intersection / street / highway) from the map around the ego path (DESIGN §3.1).

Applies to any scenario with a lane graph (AV2 or synthetic); :func:`mind.data.av2.load_scenario`
calls :func:`scenario_kind` when no kind is given. The rules and their thresholds are in
:func:`scenario_kind` and :class:`KindRule`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from mind.data.scenario import LaneGraph, Scenario
from mind.types import ScenarioKind, wrap_angle
from mind.utils.validate import check_numeric_fields

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class KindRule:
    """Thresholds of :func:`scenario_kind`.

    Attributes:
        min_parallel_lanes: same-direction lanes side by side (ego lane included) for a highway.
        highway_min_speed_mps: the ego's maximum speed must exceed this for a highway (m/s).
        max_heading_diff_rad: a lane counts as the ego's lane (or as running the same way as a
            neighbour) when its direction is within this angle (radians).
        max_neighbour_hops: how far left/right neighbour chains are followed.
    """

    min_parallel_lanes: int = 3
    highway_min_speed_mps: float = 15.0
    max_heading_diff_rad: float = np.pi / 4
    max_neighbour_hops: int = 8

    def __post_init__(self) -> None:
        check_numeric_fields(self, "KindRule")  # types before the range checks below
        if self.min_parallel_lanes < 1:
            raise ValueError(f"min_parallel_lanes={self.min_parallel_lanes} must be >= 1")
        if self.highway_min_speed_mps < 0:
            raise ValueError(f"highway_min_speed_mps={self.highway_min_speed_mps} must be >= 0")
        if not 0 < self.max_heading_diff_rad <= np.pi:
            raise ValueError(f"max_heading_diff_rad={self.max_heading_diff_rad} must be in (0, pi]")
        if self.max_neighbour_hops < 0:
            raise ValueError(f"max_neighbour_hops={self.max_neighbour_hops} must be >= 0")


def _points_in_lanes(lanes: LaneGraph, points: np.ndarray) -> np.ndarray:
    """bool ``[N, L]``: point ``n`` lies inside lane polygon ``l`` (left boundary + reversed right).

    Even-odd ray casting, vectorised over all points and all polygon edges.
    """
    left, right = lanes.left_boundaries, lanes.right_boundaries
    num_lanes = lanes.num_lanes
    if num_lanes == 0 or len(points) == 0:
        return np.zeros((len(points), num_lanes), dtype=bool)
    # polygon vertices per lane: left boundary, then right boundary reversed; closed implicitly
    lane_of_left = np.repeat(np.arange(num_lanes), left.lengths)
    lane_of_right = np.repeat(np.arange(num_lanes), right.lengths)
    # reverse each right boundary: position within its lane, counted from the end
    r_pos = np.arange(len(right.points)) - right.offsets[lane_of_right]
    r_rev = right.offsets[lane_of_right + 1] - 1 - r_pos
    verts = np.concatenate([left.points, right.points[r_rev]])
    lane_of = np.concatenate([lane_of_left, lane_of_right])
    order = np.argsort(lane_of, kind="stable")
    verts, lane_of = verts[order], lane_of[order]
    counts = np.bincount(lane_of, minlength=num_lanes)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    nxt = np.arange(len(verts)) + 1
    last = starts + counts - 1
    nxt[last[counts > 0]] = starts[counts > 0]  # close each ring
    a, b = verts, verts[nxt]  # edges [E, 2]
    px, py = points[:, 0:1], points[:, 1:2]  # [N, 1]
    crosses = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    dy = np.where(b[:, 1] == a[:, 1], 1e-12, b[:, 1] - a[:, 1])
    x_at = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / dy[None, :]
    hit = crosses & (px < x_at)  # [N, E]
    parity = np.add.reduceat(hit.astype(np.int64), starts, axis=1) if len(verts) else hit
    parity = np.where(counts[None, :] > 0, parity, 0)
    return (parity % 2) == 1


def _lane_headings_at(lanes: LaneGraph, points: np.ndarray) -> np.ndarray:
    """float ``[N, L]``: direction (rad) of each lane's centerline segment nearest to each point
    (NaN for a lane whose centerline has a single vertex)."""
    cl = lanes.centerlines
    seg_counts = np.maximum(cl.lengths - 1, 0)
    seg_lane = np.repeat(np.arange(lanes.num_lanes), seg_counts)  # sorted by lane
    keep = np.ones(max(len(cl.points) - 1, 0), dtype=bool)
    keep[cl.offsets[1:-1] - 1] = False  # segments joining two different lanes
    a = cl.points[:-1][keep]
    d = cl.points[1:][keep] - a
    out = np.full((len(points), lanes.num_lanes), np.nan)
    if len(seg_lane) == 0:
        return out
    seg_heading = np.arctan2(d[:, 1], d[:, 0])
    t = np.clip(((points[:, None, :] - a[None]) * d[None]).sum(-1) / np.maximum((d**2).sum(-1), 1e-12), 0, 1)
    dist = np.linalg.norm(points[:, None, :] - (a[None] + t[..., None] * d[None]), axis=-1)  # [N, S]
    # sort segments by (lane, distance): each lane's group keeps its position, nearest first
    order = np.lexsort((dist, np.broadcast_to(seg_lane, dist.shape)), axis=-1)
    seg_start = np.concatenate([[0], np.cumsum(seg_counts)[:-1]])
    has_seg = seg_counts > 0
    out[:, has_seg] = seg_heading[order[:, seg_start[has_seg]]]
    return out


def _parallel_lane_counts(lanes: LaneGraph, rule: KindRule) -> np.ndarray:
    """int ``[L]``: lanes side by side running the same way (the lane itself included)."""
    num_lanes = lanes.num_lanes
    first = lanes.centerlines.points[lanes.centerlines.offsets[:-1]]
    last = lanes.centerlines.points[lanes.centerlines.offsets[1:] - 1]
    d = last - first
    direction = np.arctan2(d[:, 1], d[:, 0])
    counts = np.ones(num_lanes, dtype=np.int64)
    for nb in (lanes.left_neighbors, lanes.right_neighbors):
        cur = np.arange(num_lanes)
        alive = np.ones(num_lanes, dtype=bool)
        for _ in range(rule.max_neighbour_hops):  # hops along neighbour chains, vectorised over lanes
            step = np.where(alive, nb[cur], -1)
            same_way = (
                np.abs(wrap_angle(direction[np.maximum(step, 0)] - direction)) < rule.max_heading_diff_rad
            )
            alive = (step >= 0) & same_way & (step != np.arange(num_lanes))
            counts += alive
            cur = np.where(alive, step, cur)
            if not alive.any():
                break
    return counts


@dataclass(frozen=True)
class KindDecision:
    """What :func:`classify_scenario_kind` decided and which rule decided it.

    Attributes:
        kind: the scenario kind.
        rule: the rule that fired: ``no_lanes`` / ``no_ego_positions`` (nothing to classify: street
            by default, with a warning), ``intersection``, ``slow`` (street: the ego never exceeds
            ``highway_min_speed_mps``), ``off_lane`` (street: no ego position on a lane running its
            way), ``parallel_lanes`` (highway) or ``few_lanes`` (street: too few same-direction lanes).
        detail: the numbers behind it, for the log.
    """

    kind: ScenarioKind
    rule: str
    detail: str

    @property
    def is_default(self) -> bool:
        """The map or ego path held nothing to classify; the kind is the street default."""
        return self.rule in ("no_lanes", "no_ego_positions")


def scenario_kind(scenario: Scenario, rule: KindRule | None = None) -> ScenarioKind:
    """Classify a scenario from the map around the ego path (DESIGN §3.1).

    The ego path is every valid ego position over the whole scenario (observed + future).
    A position lies on a lane when it is inside the lane polygon (left boundary followed by the
    reversed right boundary); it is on one of the *ego's lanes* when, in addition, the lane's
    nearest centerline direction is within ``rule.max_heading_diff_rad`` of the ego heading.

    1. **intersection** if any ego position lies inside a lane flagged ``is_intersection``;
    2. else **highway** if some ego lane has at least ``rule.min_parallel_lanes`` same-direction
       lanes side by side (itself plus its left/right neighbour chains, following a neighbour only
       while its direction stays within ``max_heading_diff_rad``) *and* the ego's maximum speed
       over valid steps exceeds ``rule.highway_min_speed_mps`` (15 m/s, a speed-limit proxy);
    3. else **street**.

    A map with no lanes, or an ego with no valid position, cannot be classified: the kind is
    **street** and a warning names the scenario. The rule that fired is logged at debug level
    (:func:`classify_scenario_kind` returns it).

    Args:
        scenario: a scenario with a lane graph (AV2 or synthetic).
        rule: thresholds; defaults to :class:`KindRule` ().
    Returns:
        The :class:`ScenarioKind`.
    """
    decision = classify_scenario_kind(scenario, rule)
    if decision.is_default:
        logger.warning(
            "scenario %s: %s; kind set to %s by default (rule %s), not from its map",
            scenario.scenario_id, decision.detail, decision.kind.value, decision.rule,
        )
    else:
        logger.debug(
            "scenario %s: kind %s (rule %s: %s)", scenario.scenario_id, decision.kind.value, decision.rule,
            decision.detail,
        )
    return decision.kind


def classify_scenario_kind(scenario: Scenario, rule: KindRule | None = None) -> KindDecision:
    """:func:`scenario_kind` with the rule that decided it (:class:`KindDecision`); logs nothing."""
    rule = rule or KindRule()
    lanes = scenario.map.lanes
    t = scenario.tracks
    ego_valid = t.valid[scenario.ego_index]
    points = t.positions[scenario.ego_index][ego_valid]
    if lanes.num_lanes == 0:
        return KindDecision(ScenarioKind.STREET, "no_lanes", "the map has no lanes")
    if len(points) == 0:
        return KindDecision(ScenarioKind.STREET, "no_ego_positions", "the ego track has no valid position")
    inside = _points_in_lanes(lanes, points)  # [N, L]
    on_intersection = inside & lanes.is_intersection[None, :]
    if on_intersection.any():
        return KindDecision(
            ScenarioKind.INTERSECTION, "intersection",
            f"{int(on_intersection.any(axis=1).sum())} of {len(points)} ego positions on intersection lanes",
        )
    speeds = np.linalg.norm(t.velocities[scenario.ego_index][ego_valid], axis=-1)
    max_speed = float(speeds.max()) if speeds.size else 0.0
    if max_speed <= rule.highway_min_speed_mps:
        return KindDecision(
            ScenarioKind.STREET, "slow",
            f"ego max speed {max_speed:.1f} m/s <= highway_min_speed_mps {rule.highway_min_speed_mps}",
        )
    lane_heading = _lane_headings_at(lanes, points)  # [N, L]
    ego_heading = t.headings[scenario.ego_index][ego_valid]
    aligned = np.abs(wrap_angle(lane_heading - ego_heading[:, None])) < rule.max_heading_diff_rad
    ego_lanes = (inside & aligned).any(axis=0)
    if not ego_lanes.any():
        return KindDecision(ScenarioKind.STREET, "off_lane", "no ego position on a lane running the ego's way")
    parallel = int(_parallel_lane_counts(lanes, rule)[ego_lanes].max())
    if parallel >= rule.min_parallel_lanes:
        return KindDecision(
            ScenarioKind.HIGHWAY, "parallel_lanes",
            f"{parallel} same-direction lanes >= min_parallel_lanes {rule.min_parallel_lanes}, "
            f"ego max speed {max_speed:.1f} m/s",
        )
    return KindDecision(
        ScenarioKind.STREET, "few_lanes",
        f"{parallel} same-direction lanes < min_parallel_lanes {rule.min_parallel_lanes}",
    )
