"""Scene tensors: invariance, analytic values, padding/collation, the state-level builder."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pytest
import torch

from mind.data.batch import LANE_ATTR_DIM, SceneInputs
from mind.data.features import (
    KIND_INDEX,
    PAD_AGENT_TYPE,
    FeatureConfig,
    build_from_states,
    build_map_tokens,
    build_scene_inputs,
    collate_scene_inputs,
    relative_pose_encoding,
    scenario_route_polyline,
    select_agents,
    trim_scene_inputs,
)
from mind.data.scenario import (
    Crosswalks,
    LaneGraph,
    Polylines,
    Scenario,
    ScenarioError,
    ScenarioMap,
    Tracks,
)
from mind.types import DT_S, EGO_TRACK_ID, LaneType, ObjectType, ScenarioKind, TrackCategory

T_STEPS = 110
CUR = 49
LANE_WIDTH = 3.5


@dataclass(frozen=True)
class AgentSpec:
    """Constant-velocity agent: position/heading at the current step, speed (m/s)."""

    track_id: str
    xy: tuple[float, float]
    heading: float
    speed: float
    object_type: ObjectType = ObjectType.VEHICLE
    category: TrackCategory = TrackCategory.UNSCORED_TRACK
    first_step: int = 0
    last_step: int = T_STEPS - 1


def straight_map(lanes_y=(0.0, LANE_WIDTH, 2 * LANE_WIDTH), seg_len=40.0, n_seg=6, x0=-80.0) -> ScenarioMap:
    """Parallel straight lanes along +x, each cut into ``n_seg`` segments chained by successors."""
    ny = len(lanes_y)
    cl, left, right, succ = [], [], [], []
    for i, y in enumerate(lanes_y):
        for k in range(n_seg):
            xs = np.linspace(x0 + k * seg_len, x0 + (k + 1) * seg_len, 5)
            cl.append(np.stack([xs, np.full(5, y)], -1))
            left.append(np.stack([xs, np.full(5, y + LANE_WIDTH / 2)], -1))
            right.append(np.stack([xs, np.full(5, y - LANE_WIDTH / 2)], -1))
            if k + 1 < n_seg:
                succ.append((i * n_seg + k, i * n_seg + k + 1))
    n = ny * n_seg
    idx = np.arange(n)
    lane_row = idx // n_seg
    left_n = np.where(lane_row + 1 < ny, idx + n_seg, -1)
    right_n = np.where(lane_row > 0, idx - n_seg, -1)
    succ = np.array(succ, dtype=np.int64)
    lane_types = np.full(n, int(LaneType.VEHICLE))
    lane_types[lane_row == ny - 1] = int(LaneType.BIKE)
    lanes = LaneGraph(
        lane_ids=1000 + idx,
        centerlines=Polylines.from_list(cl),
        left_boundaries=Polylines.from_list(left),
        right_boundaries=Polylines.from_list(right),
        is_intersection=np.zeros(n, dtype=bool),
        lane_types=lane_types,
        successors=succ,
        predecessors=succ[:, ::-1].copy(),
        left_neighbors=left_n,
        right_neighbors=right_n,
        left_mark_types=np.array(["DASHED_WHITE"] * n),
        right_mark_types=np.array(["DASHED_WHITE"] * n),
    )
    crosswalks = Crosswalks(
        ids=np.array([7]),
        edge1=np.array([[[28.0, -4.0], [28.0, 11.0]]]),
        edge2=np.array([[[31.0, -4.0], [31.0, 11.0]]]),
    )
    return ScenarioMap(lanes=lanes, crosswalks=crosswalks)


def make_scene(specs: list[AgentSpec], scenario_map: ScenarioMap | None = None, scenario_id="hand-made") -> Scenario:
    steps = np.arange(T_STEPS)
    n = len(specs)
    pos = np.zeros((n, T_STEPS, 2))
    head = np.zeros((n, T_STEPS))
    vel = np.zeros((n, T_STEPS, 2))
    valid = np.zeros((n, T_STEPS), dtype=bool)
    for i, s in enumerate(specs):
        d = np.array([np.cos(s.heading), np.sin(s.heading)])
        pos[i] = np.asarray(s.xy) + ((steps - CUR) * DT_S * s.speed)[:, None] * d
        head[i] = s.heading
        vel[i] = s.speed * d
        valid[i, s.first_step : s.last_step + 1] = True
    ids = np.array([s.track_id for s in specs])
    tracks = Tracks(
        track_ids=ids,
        object_types=np.array([int(s.object_type) for s in specs]),
        categories=np.array([int(s.category) for s in specs]),
        positions=pos,
        headings=head,
        velocities=vel,
        valid=valid,
    )
    ego = int(np.flatnonzero(ids == EGO_TRACK_ID)[0])
    focal = [i for i, s in enumerate(specs) if s.category == TrackCategory.FOCAL_TRACK]
    return Scenario(
        scenario_id=scenario_id,
        city="test",
        kind=ScenarioKind.HIGHWAY,
        timestamps_ns=(steps * 1e8).astype(np.int64),
        tracks=tracks,
        map=scenario_map or straight_map(),
        ego_index=ego,
        focal_index=focal[0] if focal else ego,
        num_observed_steps=CUR + 1,
    ).validate()


def base_specs() -> list[AgentSpec]:
    """Ego at the origin heading +x at 5 m/s; track order deliberately not the feature order."""
    return [
        AgentSpec("ahead", (10.0, 0.0), 0.0, 5.0, category=TrackCategory.FOCAL_TRACK),
        AgentSpec("left-behind", (-6.0, LANE_WIDTH), 0.0, 8.0, category=TrackCategory.SCORED_TRACK),
        AgentSpec(EGO_TRACK_ID, (0.0, 0.0), 0.0, 5.0),
        AgentSpec("oncoming", (20.0, 2 * LANE_WIDTH), np.pi, 3.0),
        AgentSpec("ped", (25.0, -6.0), np.pi / 2, 1.2, ObjectType.PEDESTRIAN, first_step=30),
        AgentSpec("gone", (5.0, 3.0), 0.0, 5.0, last_step=40),
        AgentSpec("far", (400.0, 0.0), 0.0, 5.0),
        AgentSpec("far-scored", (300.0, LANE_WIDTH), 0.0, 5.0, category=TrackCategory.SCORED_TRACK),
    ]


@pytest.fixture(scope="module")
def scene() -> Scenario:
    return make_scene(base_specs())


@pytest.fixture(scope="module")
def cfg() -> FeatureConfig:
    return FeatureConfig(max_agents=16, max_lanes=64, lane_points=9, route_points=11, route_length_m=50.0)


@pytest.fixture(scope="module")
def av2_scenarios(av2_samples_dir):
    from mind.data.index import ScenarioIndex

    return ScenarioIndex(av2_samples_dir).load_all().scenarios


# ------------------------------------------------------------------------------------------------
# rigid motion of a whole scene
# ------------------------------------------------------------------------------------------------


def rigid_motion(s: Scenario, angle: float, shift: tuple[float, float]) -> Scenario:
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    tr = np.asarray(shift)
    t = s.tracks
    tracks = Tracks(
        track_ids=t.track_ids,
        object_types=t.object_types,
        categories=t.categories,
        positions=t.positions @ rot.T + tr,
        headings=t.headings + angle,
        velocities=t.velocities @ rot.T,
        valid=t.valid,
    )
    lanes = s.map.lanes
    lanes = LaneGraph(
        **{
            **{f.name: getattr(lanes, f.name) for f in fields(lanes)},
            "centerlines": lanes.centerlines.transform(rot, tr),
            "left_boundaries": lanes.left_boundaries.transform(rot, tr),
            "right_boundaries": lanes.right_boundaries.transform(rot, tr),
        }
    )
    cw = s.map.crosswalks
    crosswalks = Crosswalks(ids=cw.ids, edge1=cw.edge1 @ rot.T + tr, edge2=cw.edge2 @ rot.T + tr)
    return s.replace(tracks=tracks, map=ScenarioMap(lanes=lanes, crosswalks=crosswalks))


INVARIANT_FIELDS = ("agent_hist", "lane_points", "lane_attr", "rpe", "route_points", "fut_pos", "agent_pose", "lane_pose")
EXACT_FIELDS = ("agent_mask", "lane_mask", "agent_track_index", "fut_valid", "route_mask", "scored_mask", "agent_type")


def assert_same_features(a: SceneInputs, b: SceneInputs, names=INVARIANT_FIELDS, atol=1e-5) -> None:
    for name in EXACT_FIELDS:
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        if name in ("agent_pose", "lane_pose"):  # yaw may wrap at +-pi
            x = torch.cat([x[..., :2], torch.cos(x[..., 2:]), torch.sin(x[..., 2:])], -1)
            y = torch.cat([y[..., :2], torch.cos(y[..., 2:]), torch.sin(y[..., 2:])], -1)
        torch.testing.assert_close(x, y, atol=atol, rtol=1e-6, msg=name)


@pytest.mark.parametrize("angle, shift", [(0.7, (1234.5, -987.25)), (-2.9, (-40.0, 3.0)), (np.pi, (0.0, 0.0))])
def test_rigid_motion_invariance_hand_made(scene, cfg, angle, shift):
    moved = rigid_motion(scene, angle, shift)
    a, b = build_scene_inputs([scene], cfg), build_scene_inputs([moved], cfg)
    assert bool(a.route_mask.all())
    assert_same_features(a, b)
    o = b.origin[0].numpy()
    np.testing.assert_allclose(o[:2], shift, atol=1e-9)
    np.testing.assert_allclose(np.cos(o[2] - angle), 1.0, atol=1e-12)


def test_rigid_motion_invariance_av2(av2_scenarios):
    cfg = FeatureConfig()
    scs = list(av2_scenarios)
    moved = [rigid_motion(s, 1.1 + i, (-300.0 * i, 150.0)) for i, s in enumerate(scs)]
    a, b = build_scene_inputs(scs, cfg), build_scene_inputs(moved, cfg)
    assert bool(a.route_mask.all())
    assert_same_features(a, b)


@pytest.mark.parametrize("kind", ["highway", "street", "intersection"])
def test_rigid_motion_invariance_synthetic(kind):
    synthetic = pytest.importorskip("mind.data.synthetic")
    s = synthetic.generate_scenario(kind, 3)
    cfg = FeatureConfig()
    a, b = build_scene_inputs([s], cfg), build_scene_inputs([rigid_motion(s, -1.3, (250.0, -75.5))], cfg)
    assert bool(a.route_mask.all()) and int(a.agent_mask.sum()) > 3
    assert_same_features(a, b)


# ------------------------------------------------------------------------------------------------
# analytic values
# ------------------------------------------------------------------------------------------------


def test_agent_order_selection_and_track_index(scene, cfg):
    x = build_scene_inputs([scene], cfg)
    ids = scene.tracks.track_ids[x.agent_track_index[0][x.agent_mask[0]].numpy()].tolist()
    # ego first, then by distance; "gone" is unobserved now, "far" is out of radius, "far-scored" kept
    assert ids == [EGO_TRACK_ID, "left-behind", "ahead", "oncoming", "ped", "far-scored"]
    assert x.scored_mask[0, : len(ids)].tolist() == [False, True, True, False, False, True]
    assert x.agent_type[0, 4].item() == ObjectType.PEDESTRIAN
    # round trip: the scene-frame pose is the track's current state relative to the ego
    ti = x.agent_track_index[0, : len(ids)].numpy()
    np.testing.assert_allclose(
        x.agent_pose[0, : len(ids), :2].numpy(), scene.tracks.positions[ti, CUR], atol=1e-5
    )  # the ego sits at the map origin heading +x, so scene frame == map frame here
    np.testing.assert_allclose(x.agent_pose[0, : len(ids), 2].numpy(), np.array([0, 0, 0, -np.pi, np.pi / 2, 0]), atol=1e-6)
    assert x.kind.item() == KIND_INDEX[ScenarioKind.HIGHWAY]


def test_cap_keeps_scored_agents(scene):
    x = build_scene_inputs([scene], FeatureConfig(max_agents=3))
    ids = scene.tracks.track_ids[x.agent_track_index[0].numpy()].tolist()
    assert ids == [EGO_TRACK_ID, "left-behind", "ahead"]
    x = build_scene_inputs([scene], FeatureConfig(max_agents=4, agent_radius_m=5.0))
    ids = scene.tracks.track_ids[x.agent_track_index[0].numpy()].tolist()
    assert ids == [EGO_TRACK_ID, "left-behind", "ahead", "far-scored"]


def test_local_history_and_future_values(scene, cfg):
    x = build_scene_inputs([scene], cfg)
    h = cfg.history_steps
    k = np.arange(h)
    back = (h - 1 - k) * DT_S
    for slot, speed in ((0, 5.0), (2, 5.0), (1, 8.0), (3, 3.0)):  # ego, ahead, left-behind, oncoming
        hist = x.agent_hist[0, slot].numpy()
        np.testing.assert_allclose(hist[:, 0], -speed * back, atol=1e-5)
        np.testing.assert_allclose(hist[:, 1], 0.0, atol=1e-5)
        np.testing.assert_allclose(hist[:, 2:4], np.tile([1.0, 0.0], (h, 1)), atol=1e-6)
        np.testing.assert_allclose(hist[:, 4:6], np.tile([speed, 0.0], (h, 1)), atol=1e-5)
        np.testing.assert_array_equal(hist[:, 6], 1.0)
        fut = x.fut_pos[0, slot].numpy()
        np.testing.assert_allclose(fut[:, 0], speed * DT_S * np.arange(1, cfg.future_steps + 1), atol=1e-4)
        np.testing.assert_allclose(fut[:, 1], 0.0, atol=1e-5)
    assert bool(x.fut_valid[0, :6].all())
    # the pedestrian is observed from step 30 only: earlier history rows are all-zero
    ped = x.agent_hist[0, 4].numpy()
    first = 30 - (CUR - h + 1)
    assert (ped[:first] == 0).all() and (ped[first:, 6] == 1).all()
    np.testing.assert_allclose(ped[-1, :6], [0, 0, 1, 0, 1.2, 0], atol=1e-6)


def test_rpe_values(scene, cfg):
    x = build_scene_inputs([scene], cfg)
    rpe = x.rpe[0].numpy()
    # "ahead" (slot 2) is 10 m in front of the ego with the same heading
    np.testing.assert_allclose(rpe[0, 2], [1, 0, 1, 0, 10], atol=1e-6)
    # seen from "ahead", the ego is straight behind
    np.testing.assert_allclose(rpe[2, 0], [-1, 0, 1, 0, 10], atol=1e-6)
    # oncoming (slot 3) at (20, 7) heading -x
    d = np.hypot(20, 7)
    np.testing.assert_allclose(rpe[0, 3], [20 / d, 7 / d, -1, 0, d], atol=1e-5)
    np.testing.assert_allclose(rpe[3, 0], [20 / d, 7 / d, -1, 0, d], atol=1e-5)  # ego is ahead-left of it too
    # pedestrian (slot 4) heading +y: heading difference +90 deg
    np.testing.assert_allclose(rpe[0, 4, 2:4], [0, 1], atol=1e-6)
    # the diagonal: no direction, same heading, zero distance
    a = int(x.agent_mask[0].sum())
    np.testing.assert_allclose(rpe[np.arange(a), np.arange(a)], np.tile([0, 0, 1, 0, 0], (a, 1)), atol=1e-6)
    # antisymmetry of distance / heading difference
    np.testing.assert_allclose(rpe[..., 4], rpe[..., 4].T, atol=1e-5)
    np.testing.assert_allclose(rpe[..., 3], -rpe[..., 3].T, atol=1e-6)


def test_lane_tokens(scene, cfg):
    x = build_scene_inputs([scene], cfg)
    p = cfg.lane_points
    real = int(x.lane_mask[0].sum())
    attr = x.lane_attr[0, :real].numpy()
    pts = x.lane_points[0, :real].numpy()
    pose = x.lane_pose[0, :real].numpy()
    lane = attr[:, 7] == 0
    assert attr[:, 7].sum() == 1  # the crosswalk
    # straight 40 m lanes along +x: local points from -20 to 20 on the x axis, steps of 40/(P-1)
    np.testing.assert_allclose(pts[lane, :, 0], np.tile(np.linspace(-20, 20, p), (lane.sum(), 1)), atol=1e-5)
    np.testing.assert_allclose(pts[lane, :, 1], 0.0, atol=1e-5)
    np.testing.assert_allclose(pts[lane, :, 2], 40 / (p - 1), atol=1e-5)
    np.testing.assert_allclose(pose[lane, 2], 0.0, atol=1e-6)
    np.testing.assert_allclose(attr[lane, 3], LANE_WIDTH, atol=1e-5)
    y = pose[lane, 1]
    np.testing.assert_array_equal(attr[lane, 1], (y < 2 * LANE_WIDTH - 1).astype(float))  # has left
    np.testing.assert_array_equal(attr[lane, 2], (y > 1).astype(float))  # has right
    np.testing.assert_array_equal(attr[lane, 5], (y > 2 * LANE_WIDTH - 1).astype(float))  # bike lane
    np.testing.assert_array_equal(attr[lane, 4] + attr[lane, 5], 1.0)
    # the crosswalk: a 15 m line along +y through x = 29.5, 3 m wide
    cw = ~lane
    np.testing.assert_allclose(pose[cw], [[29.5, 3.5, np.pi / 2]], atol=1e-5)
    np.testing.assert_allclose(attr[cw, 3], 3.0, atol=1e-6)
    np.testing.assert_allclose(pts[cw, :, 0][0], np.linspace(-7.5, 7.5, p), atol=1e-5)
    # nearest first: the token distance to the ego never decreases along the order
    toks = build_map_tokens(scene.map, cfg)
    d = np.linalg.norm(toks.samples, axis=-1).min(-1)
    kept = np.sort(d[d <= cfg.lane_radius_m])
    assert real == len(kept)
    lane_xy = x.lane_pose[0, :real, :2].numpy()
    token_d = np.array([d[np.argmin(np.linalg.norm(toks.pose[:, :2] - q, axis=-1))] for q in lane_xy])
    np.testing.assert_allclose(token_d, kept, atol=1e-5)


def test_lane_radius_and_cap(scene):
    # within 25 m: the segments [-40, 0] and [0, 40] of each of the 3 rows; the crosswalk is 29.5 m away
    assert int(build_scene_inputs([scene], FeatureConfig(lane_radius_m=25.0)).lane_mask.sum()) == 6
    x = build_scene_inputs([scene], FeatureConfig(lane_radius_m=30.0))
    assert int(x.lane_mask.sum()) == 7 and float(x.lane_attr[0, -1, 7]) == 1.0
    x = build_scene_inputs([scene], FeatureConfig(max_lanes=3))
    assert x.num_lanes == 3 and bool(x.lane_mask.all())
    np.testing.assert_allclose(np.abs(x.lane_pose[0, :, 0].numpy()), 20.0, atol=1e-5)


# ------------------------------------------------------------------------------------------------
# route command
# ------------------------------------------------------------------------------------------------


def test_route_straight_follows_lane_and_continues(scene, cfg):
    x = build_scene_inputs([scene], cfg)
    assert bool(x.route_mask[0])
    r = x.route_points[0].numpy()
    np.testing.assert_allclose(r[:, 0], np.linspace(0, cfg.route_length_m, cfg.route_points), atol=1e-5)
    np.testing.assert_allclose(r[:, 1], 0.0, atol=1e-5)


def test_route_lane_change_ends_in_target_lane(cfg):
    s = make_scene(base_specs())
    t = s.tracks
    pos = t.positions.copy()
    ego = s.ego_index
    # the ego moves over to the left lane between 1 s and 3 s into the future
    tau = np.clip((np.arange(T_STEPS) - CUR - 10) / 20.0, 0.0, 1.0)
    pos[ego, :, 1] = LANE_WIDTH * (3 * tau**2 - 2 * tau**3)
    s = s.replace(tracks=Tracks(t.track_ids, t.object_types, t.categories, pos, t.headings, t.velocities, t.valid))
    x = build_scene_inputs([s], cfg)
    r = x.route_points[0].numpy()
    assert bool(x.route_mask[0])
    np.testing.assert_allclose(r[0], [0, 0], atol=1e-5)
    np.testing.assert_allclose(r[-3:, 1], LANE_WIDTH, atol=1e-5)  # ends in the left lane
    assert (np.diff(r[:, 0]) > 0).all()


def test_route_override_and_unknown_future(scene, cfg):
    # a left turn given in the map frame: 10 m ahead, then up along +y
    turn = np.array([[-5.0, 0.0], [10.0, 0.0], [10.0, 60.0]])
    x = build_scene_inputs([scene], cfg, route_override=[turn])
    r = x.route_points[0].numpy()
    s = np.linspace(0, cfg.route_length_m, cfg.route_points)
    expect = np.where(s[:, None] <= 10, np.stack([s, 0 * s], -1), np.stack([0 * s + 10, s - 10], -1))
    np.testing.assert_allclose(r, expect, atol=1e-5)
    # without a future and without an override there is no route
    past = scene.replace(tracks=scene.tracks.slice_time(0, CUR + 1), timestamps_ns=scene.timestamps_ns[: CUR + 1])
    y = build_scene_inputs([past], cfg)
    assert not bool(y.route_mask[0]) and float(y.route_points.abs().sum()) == 0.0
    assert not bool(y.fut_valid.any())
    # the same override gives the same route without a future
    z = build_scene_inputs([past], cfg, route_override=[turn])
    torch.testing.assert_close(z.route_points, x.route_points)


def test_av2_route_tracks_ground_truth(av2_scenarios):
    """The lane-matched route stays within a lane width of the ego's ground-truth future."""
    cfg = FeatureConfig()
    x = build_scene_inputs(list(av2_scenarios), cfg)
    for b in range(x.batch_size):
        fut = x.fut_pos[b, 0][x.fut_valid[b, 0]].numpy()
        fut = fut[np.linalg.norm(fut, axis=-1) > 1.0]
        route = x.route_points[b].numpy()
        dense = np.stack([np.interp(np.linspace(0, 1, 400), np.linspace(0, 1, len(route)), route[:, i]) for i in (0, 1)], -1)
        gap = np.linalg.norm(fut[:, None] - dense[None], axis=-1).min(1)
        assert gap.max() < 2.5, (av2_scenarios[b].scenario_id, gap.max())


# ------------------------------------------------------------------------------------------------
# padding, collation, state-level builder
# ------------------------------------------------------------------------------------------------


def test_padding_and_collate(scene, cfg, av2_scenarios):
    scs = [scene, av2_scenarios[0], av2_scenarios[1]]
    singles = [build_scene_inputs([s], cfg) for s in scs]
    batch = build_scene_inputs(scs, cfg)
    collated = collate_scene_inputs(singles)
    for f in fields(SceneInputs):
        torch.testing.assert_close(getattr(collated, f.name), getattr(batch, f.name), atol=1e-6, rtol=0, msg=f.name)
    a_max, l_max = batch.num_agents, batch.num_lanes
    for b, single in enumerate(singles):
        a, lanes = single.num_agents, single.num_lanes
        assert bool(single.agent_mask.all()) and bool(single.lane_mask.all())
        torch.testing.assert_close(batch.index(slice(b, b + 1)).agent_hist[:, :a], single.agent_hist)
        torch.testing.assert_close(batch.lane_points[b, :lanes], single.lane_points[0])
        # padded slots: masked out and zero / sentinel
        assert not batch.agent_mask[b, a:].any() and not batch.lane_mask[b, lanes:].any()
        assert (batch.agent_track_index[b, a:] == -1).all() and (batch.agent_type[b, a:] == PAD_AGENT_TYPE).all()
        assert float(batch.agent_hist[b, a:].abs().sum()) == 0 and float(batch.lane_points[b, lanes:].abs().sum()) == 0
        assert not batch.fut_valid[b, a:].any() and not batch.scored_mask[b, a:].any()
        tok = torch.cat([torch.arange(a), a_max + torch.arange(lanes)])
        pad = torch.ones(a_max + l_max, dtype=torch.bool)
        pad[tok] = False
        torch.testing.assert_close(batch.rpe[b][tok][:, tok], single.rpe[0], atol=1e-6, rtol=0)
        assert float(batch.rpe[b][pad].abs().sum() + batch.rpe[b][:, pad].abs().sum()) == 0
        # trimming a padded row gives back the single build
        trimmed = trim_scene_inputs(batch.index(slice(b, b + 1)))
        for f in fields(SceneInputs):
            torch.testing.assert_close(getattr(trimmed, f.name), getattr(single, f.name), atol=1e-6, rtol=0)
        # track index round trip on real data
        s = scs[b]
        ti = single.agent_track_index[0].numpy()
        assert ti[0] == s.ego_index and len(set(ti.tolist())) == len(ti)
        assert s.tracks.valid[ti, s.current_step].all()


def test_build_from_states_equals_build_scene_inputs(av2_scenarios):
    cfg = FeatureConfig()
    s = av2_scenarios[2]
    t = s.tracks
    cur, h, f = s.current_step, cfg.history_steps, cfg.future_steps
    tb = 10
    sel = select_agents(s, cfg)
    tokens = build_map_tokens(s.map, cfg)
    route = scenario_route_polyline(s, tokens, cfg)
    # row 0: the scene now; row 1: the history shifted by tb steps (ground truth appended)
    hist = [np.arange(cur - h + 1, cur + 1), np.arange(cur - h + 1 + tb, cur + 1 + tb)]
    futs = [np.arange(cur + 1, cur + f + 1), np.arange(cur + 1 + tb, cur + f + 1 + tb)]
    fut_idx = np.stack([np.minimum(fs, t.num_steps - 1) for fs in futs])
    fut_ok = np.stack([fs < t.num_steps for fs in futs])
    states = build_from_states(
        tokens,
        positions=np.stack([t.positions[sel][:, hs] for hs in hist]),
        headings=np.stack([t.headings[sel][:, hs] for hs in hist]),
        valid=np.stack([t.valid[sel][:, hs] for hs in hist]),
        agent_types=t.object_types[sel],
        cfg=cfg,
        velocities=np.stack([t.velocities[sel][:, hs] for hs in hist]),
        track_index=sel,
        scored=np.isin(t.categories[sel], [TrackCategory.SCORED_TRACK, TrackCategory.FOCAL_TRACK]),
        future_positions=np.stack([t.positions[sel][:, fi] for fi in fut_idx]),
        future_valid=np.stack([t.valid[sel][:, fi] & ok[None] for fi, ok in zip(fut_idx, fut_ok)]),
        route=route,
        kind=s.kind,
    )
    now = build_scene_inputs([s], cfg)
    row0 = trim_scene_inputs(states.index(slice(0, 1)))
    for fl in fields(SceneInputs):
        torch.testing.assert_close(getattr(row0, fl.name), getattr(now, fl.name), atol=1e-6, rtol=0, msg=fl.name)

    # row 1 against the scenario whose current step is tb later, matched by track index
    later = build_scene_inputs([s.replace(num_observed_steps=s.num_observed_steps + tb)], cfg, route_override=[route])
    ti_states = states.agent_track_index[1].numpy()
    ti_later = later.agent_track_index[0].numpy()
    common = [i for i in ti_later if i in set(ti_states[ti_states >= 0])]
    assert len(common) >= 10 and common[0] == s.ego_index
    slot_s = np.array([np.flatnonzero(ti_states == i)[0] for i in common])
    slot_l = np.array([np.flatnonzero(ti_later == i)[0] for i in common])
    for name in ("agent_hist", "agent_pose", "fut_pos", "fut_valid", "scored_mask", "agent_type"):
        torch.testing.assert_close(getattr(states, name)[1, slot_s], getattr(later, name)[0, slot_l], atol=1e-5, rtol=0, msg=name)
    torch.testing.assert_close(states.route_points[1], later.route_points[0], atol=1e-5, rtol=0)
    nl = int(later.lane_mask.sum())
    assert int(states.lane_mask[1].sum()) == nl
    torch.testing.assert_close(states.lane_pose[1, :nl], later.lane_pose[0, :nl], atol=1e-5, rtol=0)
    tok_s = np.r_[slot_s, states.num_agents + np.arange(nl)]
    tok_l = np.r_[slot_l, later.num_agents + np.arange(nl)]
    torch.testing.assert_close(states.rpe[1][tok_s][:, tok_s], later.rpe[0][tok_l][:, tok_l], atol=2e-5, rtol=0)


def test_build_from_states_finite_difference_and_errors(scene):
    cfg = FeatureConfig(velocity_from_positions=True, max_lanes=8)
    tokens = build_map_tokens(scene.map, cfg)
    sel = select_agents(scene, cfg)
    t = scene.tracks
    m = 3
    pos = np.broadcast_to(t.positions[sel][:, :CUR + 1], (m, len(sel), CUR + 1, 2)).copy()
    pos[1] += [2.0, 0.0]  # the whole pseudo-observation shifted 2 m ahead
    out = build_from_states(tokens, pos, np.broadcast_to(t.headings[sel][:, :CUR + 1], pos.shape[:3]),
                            np.broadcast_to(t.valid[sel][:, :CUR + 1], pos.shape[:3]), t.object_types[sel], cfg)
    assert out.batch_size == m
    # finite-difference velocities of constant-velocity agents equal their speeds
    np.testing.assert_allclose(out.agent_hist[0, 0, :, 4].numpy(), 5.0, atol=1e-4)
    np.testing.assert_allclose(out.agent_hist[0, 1, :, 4].numpy(), 8.0, atol=1e-4)
    torch.testing.assert_close(out.agent_hist[1], out.agent_hist[0])
    # the shifted ego sees the lanes 2 m further back
    assert not torch.equal(out.lane_pose[1], out.lane_pose[0])
    with pytest.raises(ValueError, match="ego"):
        bad = np.broadcast_to(t.valid[sel][:, :CUR + 1], pos.shape[:3]).copy()
        bad[2, 0, -1] = False
        build_from_states(tokens, pos, pos[..., 0], bad, t.object_types[sel], cfg)
    with pytest.raises(ValueError, match="headings"):
        build_from_states(tokens, pos, pos[..., 0, 0], pos[..., 0] > -1e9, t.object_types[sel], cfg)


def test_relative_pose_encoding_rotation_equivariance_torch():
    g = torch.Generator().manual_seed(0)
    pose = torch.rand(2, 7, 3, generator=g, dtype=torch.float64) * torch.tensor([50.0, 50.0, 6.0], dtype=torch.float64)
    mask = torch.ones(2, 7, dtype=torch.bool)
    mask[1, 5:] = False
    ang = 0.8
    rot = torch.tensor([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]], dtype=torch.float64)
    moved = torch.cat([pose[..., :2] @ rot.T + 3.0, pose[..., 2:] + ang], -1)
    a, b = relative_pose_encoding(pose, mask), relative_pose_encoding(moved, mask)
    torch.testing.assert_close(a, b)
    assert float(a[1, 5:].abs().sum() + a[1, :, 5:].abs().sum()) == 0
    np.testing.assert_allclose(a[..., :2].norm(dim=-1)[mask[:, :, None] & mask[:, None] & (a[..., 4] > 0)], 1.0)


def test_config_validation_names_key():
    with pytest.raises(ValueError, match="max_agents"):
        FeatureConfig(max_agents=0)
    with pytest.raises(ValueError, match="lane_radius_m"):
        FeatureConfig(lane_radius_m=-1.0)
    with pytest.raises(ValueError, match="lane_points"):
        FeatureConfig(lane_points=2.5)
    with pytest.raises(ValueError, match="include_crosswalks"):
        FeatureConfig(include_crosswalks="yes")
    assert FeatureConfig(route_length_m=80).route_length_m == 80.0
    assert LANE_ATTR_DIM == 8


def test_ego_unobserved_raises(scene, cfg):
    t = scene.tracks
    valid = t.valid.copy()
    valid[scene.ego_index, CUR] = False
    bad = scene.replace(tracks=Tracks(t.track_ids, t.object_types, t.categories, t.positions, t.headings, t.velocities, valid))
    with pytest.raises(ScenarioError, match="hand-made: ego track not observed"):
        build_scene_inputs([bad], cfg)
    with pytest.raises(ValueError, match="empty"):
        collate_scene_inputs([])


def test_history_shorter_than_window(cfg):
    s = make_scene(base_specs())
    s = s.replace(num_observed_steps=10)  # only 10 observed steps: the window is left-padded
    x = build_scene_inputs([s], cfg)
    hist = x.agent_hist[0, 0].numpy()
    assert (hist[: cfg.history_steps - 10] == 0).all()
    np.testing.assert_allclose(hist[-10:, 0], -5.0 * DT_S * np.arange(9, -1, -1), atol=1e-5)
    np.testing.assert_allclose(x.fut_pos[0, 0, :, 0].numpy(), 5.0 * DT_S * np.arange(1, 61), atol=1e-4)
