"""Which lane chain a route command follows: left / straight / right routes from the lane graph.

From the ego's current lane (:func:`current_lane`: nearest centerline segment with a heading
penalty) follow the lane successors; at the first fork whose options differ in heading change by
more than ``fork_threshold_rad``, *turn left* takes the left-most connector (largest
counter-clockwise heading change), *go straight* the straightest (smallest absolute change),
*turn right* the right-most; every other step takes the straightest successor. The routes cover
``route_length_m`` from the ego's projection on its lane. They are map-frame polylines, given to
:func:`~mind.data.features.scenario_inputs.build_scene_inputs` as ``route_override`` to condition
a prediction on each command (paper Fig. 8, :mod:`mind.viz.conditioned`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from mind.core.geometry import polyline_length
from mind.data.scenario import LaneGraph, Scenario, ScenarioError
from mind.types import wrap_angle
from mind.utils.validate import check_numeric_fields

#: The route commands, in display order.
COMMANDS: Final[tuple[str, ...]] = ("left", "straight", "right")


@dataclass(frozen=True)
class RouteSettings:
    """How :func:`command_routes` follows the lane graph.

    Attributes:
        route_length_m: length of each route from the ego's projection on its lane (m).
        fork_threshold_rad: a fork counts when its options' heading changes span more than this.
        heading_weight_m: lane matching cost of a heading mismatch, metres per radian.
        max_lanes: most lane segments followed (guards against cycles in the graph).
    """

    route_length_m: float = 100.0
    fork_threshold_rad: float = 0.35
    heading_weight_m: float = 4.0
    max_lanes: int = 64

    def __post_init__(self) -> None:
        check_numeric_fields(self, "RouteSettings")  # types before the range checks below
        for key in ("route_length_m", "fork_threshold_rad"):
            if not getattr(self, key) > 0:
                raise ValueError(f"RouteSettings.{key}={getattr(self, key)} must be > 0")
        if self.heading_weight_m < 0:
            raise ValueError(f"RouteSettings.heading_weight_m={self.heading_weight_m} must be >= 0")
        if self.max_lanes < 1:
            raise ValueError(f"RouteSettings.max_lanes={self.max_lanes} must be >= 1")


def lane_heading_change(lanes: LaneGraph) -> np.ndarray:
    """Signed heading change (rad, counter-clockwise positive) from the first to the last segment of
    every centerline, float64 ``[L]`` (0 for lanes with fewer than 2 distinct points)."""
    c = lanes.centerlines
    start, end = c.offsets[:-1], c.offsets[1:] - 1
    ok = (end - start) >= 1
    s0, s1 = c.points[start], c.points[np.minimum(start + 1, end)]
    e0, e1 = c.points[np.maximum(end - 1, start)], c.points[end]
    h0 = np.arctan2(s1[:, 1] - s0[:, 1], s1[:, 0] - s0[:, 0])
    h1 = np.arctan2(e1[:, 1] - e0[:, 1], e1[:, 0] - e0[:, 0])
    return np.where(ok, wrap_angle(h1 - h0), 0.0)


def current_lane(lanes: LaneGraph, xy: np.ndarray, heading: float, heading_weight_m: float = 4.0) -> tuple[int, int]:
    """The lane the ego drives on: the centerline segment minimising ``distance + w * |heading error|``.

    Only segments within 90 degrees of ``heading`` compete (vectorised over all segments).

    Returns:
        ``(lane_index, segment_index_within_lane)``.
    Raises:
        ValueError: no centerline segment runs within 90 degrees of ``heading``.
    """
    c = lanes.centerlines
    if len(c.points) < 2:
        raise ValueError("current_lane: the map has no lane centerlines")
    seg_lane = np.repeat(np.arange(lanes.num_lanes), np.maximum(c.lengths - 1, 0))
    keep = np.ones(len(c.points) - 1, dtype=bool)
    keep[c.offsets[1:-1] - 1] = False  # no segment across polylines
    a, b = c.points[:-1][keep], c.points[1:][keep]
    first = np.flatnonzero(keep)
    ab = b - a
    u = np.clip(((xy - a) * ab).sum(-1) / np.maximum((ab**2).sum(-1), 1e-12), 0.0, 1.0)
    dist = np.linalg.norm(a + u[:, None] * ab - xy, axis=-1)
    err = np.abs(wrap_angle(np.arctan2(ab[:, 1], ab[:, 0]) - heading))
    cost = np.where(err < np.pi / 2, dist + heading_weight_m * err, np.inf)
    best = int(np.argmin(cost))
    if not np.isfinite(cost[best]):
        raise ValueError("current_lane: no lane segment runs in the ego's direction")
    lane = int(seg_lane[best])
    return lane, int(first[best] - c.offsets[lane])


def command_routes(scenario: Scenario, settings: RouteSettings | None = None) -> dict[str, np.ndarray]:
    """Route polylines (map frame, float64 ``[Q, 2]``) of the commands left / straight / right.

    Raises:
        ValueError: the ego's lane leads to no fork within the route length (the three routes
            would coincide), naming the scenario.
    """
    settings = settings or RouteSettings()
    lanes = scenario.map.lanes
    t, ego, cur = scenario.tracks, scenario.ego_index, scenario.current_step
    if not t.valid[ego, cur]:
        raise ScenarioError(f"{scenario.scenario_id}: the ego is not observed at the current step")
    xy, heading = t.positions[ego, cur], float(t.headings[ego, cur])
    start_lane, start_seg = current_lane(lanes, xy, heading, settings.heading_weight_m)
    change = lane_heading_change(lanes)
    succ = lanes.successors
    routes: dict[str, np.ndarray] = {}
    forked: dict[str, bool] = {}
    for command in COMMANDS:
        lane = start_lane
        points = [xy[None], lanes.centerlines[lane][start_seg + 1 :]]
        length = polyline_length(np.concatenate(points))
        applied = False
        visited = {lane}
        while length < settings.route_length_m and len(visited) < settings.max_lanes:
            options = succ[succ[:, 0] == lane, 1]
            options = np.array([o for o in options if o not in visited], dtype=np.int64)
            if len(options) == 0:
                break
            dh = change[options]
            if not applied and len(options) > 1 and np.ptp(dh) > settings.fork_threshold_rad:
                pick = {"left": np.argmax(dh), "right": np.argmin(dh)}.get(command, np.argmin(np.abs(dh)))
                applied = True
            else:
                pick = np.argmin(np.abs(dh))
            lane = int(options[pick])
            visited.add(lane)
            line = lanes.centerlines[lane]
            points.append(line)
            length += polyline_length(np.concatenate([points[-2][-1:], line]))
        routes[command] = _dedupe(np.concatenate(points))
        forked[command] = applied
    same = [(a, b) for i, a in enumerate(COMMANDS) for b in COMMANDS[i + 1 :]
            if routes[a].shape == routes[b].shape and np.allclose(routes[a], routes[b])]
    if not any(forked.values()) or same:
        raise ValueError(
            f"{scenario.scenario_id}: the ego's lane reaches no fork with a left, a straight and a right "
            f"option within {settings.route_length_m} m (coinciding routes: {same or 'all'})"
        )
    return routes


def _dedupe(points: np.ndarray) -> np.ndarray:
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=-1) > 1e-6
    return points[keep]
