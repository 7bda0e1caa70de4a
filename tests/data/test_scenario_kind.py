"""Scenario kind from the map around the ego path, on hand-made maps: each rule fires as documented."""

from __future__ import annotations

import numpy as np
import pytest

from mind.data.scenario import Crosswalks, LaneGraph, Polylines, Scenario, ScenarioMap, Tracks
from mind.data.scenario_kind import KindRule, classify_scenario_kind, scenario_kind
from mind.types import ObjectType, ScenarioKind, TrackCategory


def _straight_map(
    num_lanes: int, opposite: tuple[int, ...] = (), intersection: tuple[int, ...] = ()
) -> ScenarioMap:
    """``num_lanes`` straight lanes 3.5 m wide along +x (lanes in ``opposite`` run along -x);
    lane ``k`` has left neighbour ``k+1``."""
    width, length = 3.5, 200.0
    cls, lbs, rbs = [], [], []
    for k in range(num_lanes):
        y = k * width
        xs = np.array([0.0, length / 2, length])
        c = np.stack([xs, np.full(3, y)], -1)
        lb, rb = c + [0, width / 2], c - [0, width / 2]
        if k in opposite:
            c, lb, rb = c[::-1], rb[::-1], lb[::-1]
        cls.append(c), lbs.append(lb), rbs.append(rb)
    n = num_lanes
    lanes = LaneGraph(
        lane_ids=np.arange(100, 100 + n, dtype=np.int64),
        centerlines=Polylines.from_list(cls),
        left_boundaries=Polylines.from_list(lbs),
        right_boundaries=Polylines.from_list(rbs),
        is_intersection=np.isin(np.arange(n), intersection),
        lane_types=np.zeros(n, dtype=np.int64),
        successors=np.zeros((0, 2), np.int64),
        predecessors=np.zeros((0, 2), np.int64),
        left_neighbors=np.where(np.arange(n) + 1 < n, np.arange(n) + 1, -1),
        right_neighbors=np.arange(n) - 1,
        left_mark_types=np.array(["DASHED_WHITE"] * n, dtype=object),
        right_mark_types=np.array(["DASHED_WHITE"] * n, dtype=object),
    )
    empty = Crosswalks(ids=np.zeros(0, np.int64), edge1=np.zeros((0, 2, 2)), edge2=np.zeros((0, 2, 2)))
    return ScenarioMap(lanes=lanes, crosswalks=empty)


def _ego_scenario(smap: ScenarioMap, speed_mps: float, lane_y: float = 0.0) -> Scenario:
    steps = 110
    x = 10.0 + speed_mps * 0.1 * np.arange(steps)
    pos = np.stack([x, np.full(steps, lane_y)], -1)[None]
    tracks = Tracks(
        track_ids=np.array(["AV"], dtype=object),
        object_types=np.array([ObjectType.VEHICLE]),
        categories=np.array([TrackCategory.FOCAL_TRACK]),
        positions=pos,
        headings=np.zeros((1, steps)),
        velocities=np.broadcast_to([speed_mps, 0.0], (1, steps, 2)).copy(),
        valid=np.ones((1, steps), dtype=bool),
    )
    return Scenario(
        scenario_id="hand-made",
        city="none",
        kind=ScenarioKind.STREET,
        timestamps_ns=np.arange(steps, dtype=np.int64) * 100_000_000,
        tracks=tracks,
        map=smap,
        ego_index=0,
        focal_index=0,
    ).validate()


@pytest.mark.parametrize(
    ("num_lanes", "opposite", "intersection", "speed", "lane_y", "expected"),
    [
        (3, (), (), 20.0, 3.5, ScenarioKind.HIGHWAY),
        (4, (), (), 25.0, 0.0, ScenarioKind.HIGHWAY),
        (3, (), (), 10.0, 3.5, ScenarioKind.STREET),  # too slow for a highway
        (2, (), (), 20.0, 0.0, ScenarioKind.STREET),  # too few lanes
        (3, (2,), (), 20.0, 0.0, ScenarioKind.STREET),  # third lane runs the other way
        (3, (), (1,), 20.0, 3.5, ScenarioKind.INTERSECTION),
        (3, (), (2,), 5.0, 0.0, ScenarioKind.STREET),  # intersection lane off the ego path
    ],
    ids=[
        "highway3",
        "highway4",
        "slow",
        "two-lanes",
        "opposite-lane",
        "intersection",
        "intersection-elsewhere",
    ],
)
def test_scenario_kind_rule(num_lanes, opposite, intersection, speed, lane_y, expected):
    scen = _ego_scenario(_straight_map(num_lanes, opposite, intersection), speed, lane_y)
    assert scenario_kind(scen) == expected


@pytest.mark.parametrize(
    ("num_lanes", "opposite", "intersection", "speed", "lane_y", "rule"),
    [
        (3, (), (), 20.0, 3.5, "parallel_lanes"),
        (3, (), (), 10.0, 3.5, "slow"),
        (2, (), (), 20.0, 0.0, "few_lanes"),
        (3, (), (1,), 20.0, 3.5, "intersection"),
        (3, (), (), 20.0, 30.0, "off_lane"),  # driving beside the road
    ],
    ids=["highway", "slow", "two-lanes", "intersection", "off-lane"],
)
def test_scenario_kind_names_the_rule_that_fired(num_lanes, opposite, intersection, speed, lane_y, rule, caplog):
    scen = _ego_scenario(_straight_map(num_lanes, opposite, intersection), speed, lane_y)
    decision = classify_scenario_kind(scen)
    assert decision.rule == rule and not decision.is_default
    with caplog.at_level("DEBUG", logger="mind.data.scenario_kind"):
        assert scenario_kind(scen) == decision.kind
    (message,) = [r.getMessage() for r in caplog.records if r.name == "mind.data.scenario_kind"]
    assert f"scenario hand-made: kind {decision.kind.value} (rule {rule}: " in message
    assert not [r for r in caplog.records if r.levelname == "WARNING"]


def test_a_map_without_lanes_is_street_with_a_warning(caplog):
    lanes = _straight_map(3).lanes
    none = np.zeros(0, dtype=np.int64)
    no_lanes = LaneGraph(
        lane_ids=none,
        centerlines=Polylines.from_list([]),
        left_boundaries=Polylines.from_list([]),
        right_boundaries=Polylines.from_list([]),
        is_intersection=np.zeros(0, dtype=bool),
        lane_types=none,
        successors=lanes.successors,
        predecessors=lanes.predecessors,
        left_neighbors=none,
        right_neighbors=none,
        left_mark_types=np.zeros(0, dtype=object),
        right_mark_types=np.zeros(0, dtype=object),
    )
    empty_map = ScenarioMap(lanes=no_lanes, crosswalks=_straight_map(1).crosswalks)
    scen = _ego_scenario(empty_map, 20.0)
    assert classify_scenario_kind(scen).rule == "no_lanes"
    with caplog.at_level("WARNING", logger="mind.data.scenario_kind"):
        assert scenario_kind(scen) == ScenarioKind.STREET
    (warning,) = [r for r in caplog.records if r.levelname == "WARNING"]
    assert warning.getMessage() == (
        "scenario hand-made: the map has no lanes; kind set to street by default (rule no_lanes), not from its map"
    )


def test_kind_rule_thresholds():
    scen = _ego_scenario(_straight_map(3), 20.0, 3.5)
    assert scenario_kind(scen, KindRule(highway_min_speed_mps=25.0)) == ScenarioKind.STREET
    assert scenario_kind(scen, KindRule(min_parallel_lanes=4)) == ScenarioKind.STREET
    with pytest.raises(ValueError, match="min_parallel_lanes"):
        KindRule(min_parallel_lanes=0)
    with pytest.raises(ValueError, match="max_heading_diff_rad"):
        KindRule(max_heading_diff_rad=0.0)
    with pytest.raises(ValueError, match=r"KindRule\.highway_min_speed_mps: must be a number, got 'fast'"):
        KindRule(highway_min_speed_mps="fast")
