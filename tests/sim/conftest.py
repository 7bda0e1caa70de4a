"""Hand-made scenarios for the simulator tests."""

from __future__ import annotations

import numpy as np
import pytest

from mind.data.scenario import Crosswalks, LaneGraph, Polylines, Scenario, ScenarioMap, Tracks
from mind.types import EGO_TRACK_ID, LaneType, ObjectType, ScenarioKind, TrackCategory

NUM_STEPS = 110
DT = 0.1


def straight_lanes() -> LaneGraph:
    """Two consecutive eastbound lanes along y = 0 (x in [-50, 100] and [100, 300]) and one
    northbound lane crossing at x = 60."""
    c0 = np.stack([np.linspace(-50, 100, 31), np.zeros(31)], -1)
    c1 = np.stack([np.linspace(100, 300, 41), np.zeros(41)], -1)
    c2 = np.stack([np.full(21, 60.0), np.linspace(-60, 60, 21)], -1)
    up = np.array([0.0, 1.75])
    side = np.array([1.75, 0.0])
    cl = [c0, c1, c2]
    left = [c0 + up, c1 + up, c2 - side]
    right = [c0 - up, c1 - up, c2 + side]
    return LaneGraph(
        lane_ids=np.array([10, 11, 12], dtype=np.int64),
        centerlines=Polylines.from_list(cl),
        left_boundaries=Polylines.from_list(left),
        right_boundaries=Polylines.from_list(right),
        is_intersection=np.array([False, False, False]),
        lane_types=np.full(3, int(LaneType.VEHICLE), dtype=np.int64),
        successors=np.array([[0, 1]], dtype=np.int64),
        predecessors=np.array([[1, 0]], dtype=np.int64),
        left_neighbors=np.full(3, -1, dtype=np.int64),
        right_neighbors=np.full(3, -1, dtype=np.int64),
        left_mark_types=np.array(["NONE"] * 3),
        right_mark_types=np.array(["NONE"] * 3),
    )


def make_scenario(
    ego_speed: float = 6.0,
    leader_gap: float = 40.0,
    leader_speed: float = 4.0,
    follower_gap: float | None = None,
    follower_speed: float = 8.0,
) -> Scenario:
    """Ego eastbound on y = 0 from x = 0 at ``ego_speed``; a leader ``leader_gap`` m ahead at
    ``leader_speed``; a crossing car northbound on x = 60 (appears at step 20, vanishes at 90); a
    pedestrian standing at (30, 8); optionally a car ``follower_gap`` m behind the ego."""
    t = np.arange(NUM_STEPS) * DT
    rows = []

    def straight(x0, y0, vx, vy):
        pos = np.stack([x0 + vx * t, y0 + vy * t], -1)
        head = np.full(NUM_STEPS, np.arctan2(vy, vx) if vx or vy else 0.0)
        vel = np.tile([vx, vy], (NUM_STEPS, 1))
        return pos, head, vel

    rows.append((EGO_TRACK_ID, ObjectType.VEHICLE, *straight(0.0, 0.0, ego_speed, 0.0), np.ones(NUM_STEPS, bool)))
    rows.append(("lead", ObjectType.VEHICLE, *straight(leader_gap, 0.0, leader_speed, 0.0), np.ones(NUM_STEPS, bool)))
    cross_valid = (np.arange(NUM_STEPS) >= 20) & (np.arange(NUM_STEPS) < 90)
    rows.append(("cross", ObjectType.VEHICLE, *straight(60.0, -40.0, 0.0, 5.0), cross_valid))
    rows.append(("ped", ObjectType.PEDESTRIAN, *straight(30.0, 8.0, 0.0, 0.0), np.ones(NUM_STEPS, bool)))
    if follower_gap is not None:
        rows.append(
            ("follow", ObjectType.VEHICLE, *straight(-follower_gap, 0.0, follower_speed, 0.0), np.ones(NUM_STEPS, bool))
        )
    ids = np.array([r[0] for r in rows])
    tracks = Tracks(
        track_ids=ids,
        object_types=np.array([int(r[1]) for r in rows], dtype=np.int64),
        categories=np.full(len(rows), int(TrackCategory.SCORED_TRACK), dtype=np.int64),
        positions=np.stack([r[2] for r in rows]),
        headings=np.stack([r[3] for r in rows]),
        velocities=np.stack([r[4] for r in rows]),
        valid=np.stack([r[5] for r in rows]),
    )
    cw = Crosswalks(ids=np.zeros(0, dtype=np.int64), edge1=np.zeros((0, 2, 2)), edge2=np.zeros((0, 2, 2)))
    return Scenario(
        scenario_id="handmade-straight",
        city="synthetic",
        kind=ScenarioKind.STREET,
        timestamps_ns=(np.arange(NUM_STEPS) * 100_000_000).astype(np.int64),
        tracks=tracks,
        map=ScenarioMap(lanes=straight_lanes(), crosswalks=cw),
        ego_index=0,
        focal_index=1,
    ).validate()


@pytest.fixture
def handmade() -> Scenario:
    return make_scenario()
