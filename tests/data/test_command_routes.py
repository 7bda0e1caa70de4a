"""Route commands from the lane graph: heading change, current lane, left / straight / right routes."""

from __future__ import annotations

import numpy as np
import pytest

from mind.data.features.command_routes import command_routes, current_lane, lane_heading_change
from mind.data.scenario import LaneGraph, Polylines
from mind.data.synthetic import generate_scenario


def _arc(start: np.ndarray, heading: float, turn: float, length: float, n: int = 12) -> np.ndarray:
    """Points of a constant-curvature arc turning by ``turn`` rad over ``length`` m."""
    s = np.linspace(0.0, length, n)
    h = heading + turn * s / length
    step = np.diff(s, prepend=0.0)
    return start + np.cumsum(np.stack([np.cos(h) * step, np.sin(h) * step], -1), axis=0)


def _junction(approach_only: bool = False) -> LaneGraph:
    """Lane 0 drives +x from (-40, 0) to (0, 0); successors 1 (left turn), 2 (straight), 3 (right turn)."""
    approach = np.stack([np.linspace(-40.0, 0.0, 9), np.zeros(9)], -1)
    left = _arc(np.zeros(2), 0.0, np.pi / 2, 20.0)
    straight = _arc(np.zeros(2), 0.0, 0.0, 20.0)
    right = _arc(np.zeros(2), 0.0, -np.pi / 2, 15.0)
    lines = [approach] if approach_only else [approach, left, straight, right]
    n = len(lines)
    edges = np.zeros((0, 2), dtype=np.int64) if approach_only else np.array([[0, 3], [0, 1], [0, 2]])
    return LaneGraph(
        lane_ids=np.arange(10, 10 + n, dtype=np.int64),
        centerlines=Polylines.from_list(lines),
        left_boundaries=Polylines.from_list(lines),
        right_boundaries=Polylines.from_list(lines),
        is_intersection=np.arange(n) > 0,
        lane_types=np.zeros(n, dtype=np.int64),
        successors=edges.astype(np.int64),  # not sorted by turn: the order must not matter
        predecessors=edges[:, ::-1].astype(np.int64),
        left_neighbors=np.full(n, -1),
        right_neighbors=np.full(n, -1),
        left_mark_types=np.array(["NONE"] * n),
        right_mark_types=np.array(["NONE"] * n),
    )


def test_heading_change_and_current_lane_on_a_constructed_junction() -> None:
    lanes = _junction()
    np.testing.assert_allclose(lane_heading_change(lanes), [0.0, np.pi / 2, 0.0, -np.pi / 2], atol=0.2)
    assert current_lane(lanes, np.array([-22.0, 0.5]), 0.0) == (0, 3)
    # near the end of the left turn, heading north: the left-turn lane, not the nearby straight one
    end_left = lanes.centerlines[1][-2]
    assert current_lane(lanes, end_left + [0.5, 0.0], np.pi / 2)[0] == 1
    # a lane running the other way never matches
    with pytest.raises(ValueError, match="direction"):
        current_lane(_junction(approach_only=True), np.array([-22.0, 0.5]), np.pi)


def test_routes_on_the_constructed_junction() -> None:
    base = generate_scenario("intersection", 2_000_001)
    t = base.tracks
    ego, cur = base.ego_index, base.current_step
    positions, headings = t.positions.copy(), t.headings.copy()
    positions[ego, cur], headings[ego, cur] = (-30.0, 0.2), 0.0
    scenario = base.replace(
        tracks=type(t)(t.track_ids, t.object_types, t.categories, positions, headings, t.velocities, t.valid),
        map=base.map.__class__(lanes=_junction(), crosswalks=base.map.crosswalks),
    )
    routes = command_routes(scenario)
    np.testing.assert_allclose(routes["left"][-1], _junction().centerlines[1][-1])
    np.testing.assert_allclose(routes["straight"][-1], _junction().centerlines[2][-1])
    np.testing.assert_allclose(routes["right"][-1], _junction().centerlines[3][-1])
    for route in routes.values():
        np.testing.assert_allclose(route[0], [-30.0, 0.2])  # starts at the ego
        assert np.all(np.linalg.norm(np.diff(route, axis=0), axis=-1) > 0)
