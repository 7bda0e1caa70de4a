"""Synthetic traffic generator: physical plausibility, AV2 conventions, determinism, multimodality."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from mind.data.scenario import Polylines, ScenarioError
from mind.data.synthetic import (
    SyntheticConfig,
    finite_difference_accel,
    generate_scenario,
    generate_scene,
    oriented_box_overlaps,
    step,
)
from mind.types import (
    DT_S,
    NUM_OBSERVED_STEPS,
    NUM_TOTAL_STEPS,
    ObjectType,
    ScenarioKind,
    TrackCategory,
    box_sizes,
)

KINDS = ("intersection", "street", "highway")
SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def scenes():
    return {(k, s): generate_scene(k, s) for k in KINDS for s in SEEDS}


def _each(scenes):
    return [(key, sc) for key, sc in scenes.items()]


def test_collision_free_with_av2_boxes_and_true_footprints(scenes):
    for (kind, seed), sc in _each(scenes):
        t = sc.scenario.tracks
        for sizes in (box_sizes(t.object_types), sc.footprint_m):
            hits = oriented_box_overlaps(t.positions, t.headings, t.valid, sizes)
            assert len(hits) == 0, f"{kind} seed {seed}: boxes overlap {hits[:3]}"


def test_box_overlap_detects_known_cases():
    # box 0 spans x in [-2.3, 2.3], y in [-0.95, 0.95]; box 1 stands across (heading 90 deg);
    # box 2 is above box 0; box 3 is diagonal: its bounding circle reaches box 0, the box does not
    pos = np.array([[[0.0, 0.0]], [[4.0, 0.0]], [[0.0, 3.5]], [[-3.3, -2.6]]])
    hdg = np.array([[0.0], [np.pi / 2], [0.0], [-np.pi / 4]])
    sizes = np.array([[4.6, 1.9]] * 4)
    valid = np.ones((4, 1), bool)
    assert oriented_box_overlaps(pos, hdg, valid, sizes).tolist() == []
    pos[1, 0, 0] = 3.0  # now spans x in [2.05, 3.95]: overlaps box 0
    assert oriented_box_overlaps(pos, hdg, valid, sizes).tolist() == [[0, 1, 0]]
    valid[1] = False
    assert oriented_box_overlaps(pos, hdg, valid, sizes).tolist() == []


def test_box_overlaps_of_new_rows_are_the_all_pairs_result_restricted_to_them():
    """``first_new=a``: the pairs with a row from ``a`` on, in the all-pairs order (the scenery and walker
    placement read only those)."""
    rng = np.random.default_rng(0)
    pos = rng.uniform(0.0, 12.0, (14, 6, 2))
    hdg = rng.uniform(-np.pi, np.pi, (14, 6))
    valid = rng.random((14, 6)) < 0.9
    sizes = np.tile([4.6, 1.9], (14, 1))
    every = oriented_box_overlaps(pos, hdg, valid, sizes)
    assert len(every) > 10  # a crowded scene: the test has pairs of each kind to drop and keep
    for first_new in (0, 1, 5, 13, 14):
        expected = every[every[:, 1] >= first_new]
        assert oriented_box_overlaps(pos, hdg, valid, sizes, first_new=first_new).tolist() == expected.tolist()


def test_accelerations_speeds_and_velocity_consistency(scenes):
    for (kind, seed), sc in _each(scenes):
        t = sc.scenario.tracks
        acc = finite_difference_accel(t.positions, t.valid)
        assert acc.max() <= 6.0, f"{kind} seed {seed}: |a| = {acc.max():.2f}"
        speed = np.linalg.norm(t.velocities, axis=-1)[t.valid]
        assert speed.max() < 40.0
        ped = t.object_types == ObjectType.PEDESTRIAN
        if ped.any():
            assert np.linalg.norm(t.velocities[ped], axis=-1)[t.valid[ped]].max() < 2.5
        static = t.object_types == ObjectType.STATIC
        assert np.all(np.linalg.norm(t.velocities[static], axis=-1)[t.valid[static]] == 0.0)
        # reported velocity matches the motion (central difference)
        ok = t.valid[:, 2:] & t.valid[:, :-2]
        fd = (t.positions[:, 2:] - t.positions[:, :-2]) / (2 * DT_S)
        err = np.linalg.norm(fd - t.velocities[:, 1:-1], axis=-1)[ok]
        assert err.max() < 0.6, f"{kind} seed {seed}: velocity off by {err.max():.2f} m/s"


def test_headings_follow_motion(scenes):
    for (kind, seed), sc in _each(scenes):
        t = sc.scenario.tracks
        disp = t.positions[:, 1:] - t.positions[:, :-1]
        moving = t.valid[:, 1:] & t.valid[:, :-1] & (np.linalg.norm(disp, axis=-1) > 0.1)
        ang = np.arctan2(disp[..., 1], disp[..., 0])
        mid = t.headings[:, :-1] + 0.5 * np.angle(np.exp(1j * (t.headings[:, 1:] - t.headings[:, :-1])))
        diff = np.abs(np.angle(np.exp(1j * (ang - mid))))[moving]
        assert diff.max() < 0.05, f"{kind} seed {seed}: heading off motion by {diff.max():.3f} rad"


def _dense(poly: Polylines) -> np.ndarray:
    return np.concatenate([Polylines.from_list([poly[i]]).resample(max(int(len(poly[i]) * 8), 2))[0]
                           for i in range(len(poly))])


def test_vehicles_stay_in_their_lanes_unless_maneuvering(scenes):
    saw_maneuver = {k: False for k in KINDS}
    for (kind, seed), sc in _each(scenes):
        t = sc.scenario.tracks
        lanes = sc.scenario.map.lanes
        tree = cKDTree(_dense(lanes.centerlines))
        half_w = 0.5 * sc.layout.lane_width_m
        veh = t.object_types == ObjectType.VEHICLE
        cyc = t.object_types == ObjectType.CYCLIST
        dist = tree.query(t.positions.reshape(-1, 2))[0].reshape(t.valid.shape)
        calm = t.valid & ~sc.maneuvering
        # a vehicle keeps to its lane centre; a cyclist rides at the right of its lane
        assert dist[veh[:, None] & calm].max() < 0.35, f"{kind} seed {seed}: off lane centre"
        if cyc.any():
            assert dist[cyc[:, None] & calm].max() < 1.0
        # lane changes and passes stay on the road (within a half lane of some lane centre)
        assert dist[(veh | cyc)[:, None] & t.valid].max() < half_w + 0.3
        saw_maneuver[kind] |= bool(sc.maneuvering[veh].any())
    assert saw_maneuver["highway"] and saw_maneuver["street"]
    assert not saw_maneuver["intersection"]


def test_route_lanes_contain_the_vehicle(scenes):
    """Intersection vehicles are on the lanes of their chosen route (lateral offset ~ 0)."""
    for (kind, seed), sc in _each(scenes):
        if kind != "intersection":
            continue
        t = sc.scenario.tracks
        lanes = sc.scenario.map.lanes
        for a in np.flatnonzero(t.object_types == ObjectType.VEHICLE)[:4]:
            steps = np.flatnonzero(t.valid[a])
            route = sc.route[a, steps[-1]]
            lane_idx = sc.layout.routes.lanes_of(route)
            pts = _dense(Polylines.from_list([lanes.centerlines[i] for i in lane_idx]))
            d = cKDTree(pts).query(t.positions[a, steps])[0]
            assert d.max() < 0.35, f"seed {seed} agent {a}: {d.max():.2f} m off its route"


def test_scene_sizes_types_and_categories(scenes):
    types_seen: set[int] = set()
    fragments = 0
    for (kind, seed), sc in _each(scenes):
        s = sc.scenario
        t = s.tracks
        assert s.scenario_id == f"synthetic-{kind}-{seed:06d}"
        assert s.city == "synthetic" and s.kind == ScenarioKind(kind)
        assert s.num_observed_steps == NUM_OBSERVED_STEPS
        assert s.timestamps_ns.dtype == np.int64 and len(s.timestamps_ns) == NUM_TOTAL_STEPS
        assert np.all(np.diff(s.timestamps_ns) == 100_000_000)
        assert t.track_ids[s.ego_index] == "AV" and t.valid[s.ego_index].all()
        assert t.categories[s.ego_index] == TrackCategory.UNSCORED_TRACK
        assert list(t.track_ids) == sorted(t.track_ids)  # the order AV2's groupby gives
        others = np.arange(t.num_agents) != s.ego_index
        ot = t.object_types[others]
        n_veh = int(np.sum((ot == ObjectType.VEHICLE) | (ot == ObjectType.CYCLIST)))
        n_ped = int(np.sum(ot == ObjectType.PEDESTRIAN))
        if kind == "intersection":
            assert 4 <= n_veh <= 12 and 0 <= n_ped <= 4
        elif kind == "street":
            assert 5 <= int(others.sum()) <= 15 and np.any(ot == ObjectType.STATIC)
        else:
            assert 10 <= n_veh <= 30
        cat = t.categories
        full = t.valid.all(axis=1)
        assert np.sum(cat == TrackCategory.FOCAL_TRACK) == 1 and s.focal_index != s.ego_index
        assert cat[s.focal_index] == TrackCategory.FOCAL_TRACK and full[s.focal_index]
        assert np.all(full[cat >= TrackCategory.UNSCORED_TRACK])
        assert np.all(cat[~full] == TrackCategory.TRACK_FRAGMENT)
        assert np.all(t.object_types[cat >= TrackCategory.SCORED_TRACK] != ObjectType.STATIC)
        types_seen |= set(int(x) for x in ot)
        fragments += int((~full).sum())
    assert {ObjectType.VEHICLE, ObjectType.PEDESTRIAN, ObjectType.STATIC} <= types_seen
    assert fragments > 0  # agents enter or leave mid-scenario


def test_deterministic_by_seed():
    a = generate_scenario("intersection", 11)
    b = generate_scenario(ScenarioKind.INTERSECTION, 11)
    c = generate_scenario("intersection", 12)
    for f in ("positions", "headings", "velocities", "valid", "categories", "object_types"):
        assert np.array_equal(getattr(a.tracks, f), getattr(b.tracks, f))
    assert np.array_equal(a.map.lanes.centerlines.points, b.map.lanes.centerlines.points)
    assert a.tracks.positions.shape != c.tracks.positions.shape or not np.allclose(
        a.tracks.positions, c.tracks.positions)
    assert not np.allclose(a.map.lanes.centerlines.points[:5], c.map.lanes.centerlines.points[:5])


def test_intent_seed_keeps_history_and_changes_future():
    changed = 0
    for seed in range(4):
        base = generate_scene("intersection", seed)
        alt = generate_scene("intersection", seed, intent_seed=5)
        assert base.attempt == alt.attempt
        bt, at = base.scenario.tracks, alt.scenario.tracks
        common, ib, ia = np.intersect1d(bt.track_ids, at.track_ids, return_indices=True)
        hist = slice(0, NUM_OBSERVED_STEPS)
        for f in ("positions", "headings", "velocities", "valid"):
            assert np.array_equal(getattr(bt, f)[ib, hist], getattr(at, f)[ia, hist]), f
        fut = slice(NUM_OBSERVED_STEPS, None)
        both = bt.valid[ib, fut] & at.valid[ia, fut]
        changed += int(np.abs(bt.positions[ib, fut] - at.positions[ia, fut])[both].max() > 0.5)
    assert changed >= 2


def _who_first(positions: np.ndarray, valid: np.ndarray, ego: int, threshold_m: float = 2.0) -> dict[int, int]:
    """For each agent whose future path comes within ``threshold_m`` of the ego's future path:
    +1 if the ego reaches the closest-approach point first, -1 if the agent does."""
    cur = NUM_OBSERVED_STEPS - 1
    pe, ve = positions[ego, cur:], valid[ego, cur:]
    out = {}
    for a in range(len(positions)):
        if a == ego or not valid[a, cur]:
            continue
        pa, va = positions[a, cur:], valid[a, cur:]
        d = np.linalg.norm(pe[:, None] - pa[None, :], axis=-1)
        d = np.where(ve[:, None] & va[None, :], d, np.inf)
        i, j = np.unravel_index(np.argmin(d), d.shape)
        if d[i, j] < threshold_m and i != j:
            out[a] = 1 if i < j else -1
    return out


def test_resampled_intents_change_who_passes_first():
    n, differ = 20, 0
    for seed in range(n):
        sigs = []
        for intent in (None, 1, 2):
            sc = generate_scene("intersection", seed, intent_seed=intent)
            t = sc.scenario.tracks
            first = _who_first(t.positions, t.valid, sc.scenario.ego_index)
            sigs.append({t.track_ids[a]: v for a, v in first.items()})
        base = sigs[0]
        differ += any(
            any(base.get(k, 0) != other.get(k, 0) for k in set(base) | set(other)) for other in sigs[1:]
        )
    assert differ >= 0.2 * n, f"interaction differs in only {differ}/{n} scenes"


def test_step_is_pure():
    sc = generate_scene("street", 4)
    state = sc.state_at_current
    before = state.s.copy(), state.v.copy(), state.order.copy()
    a = step(state, sc.world, sc.params)
    b = step(state, sc.world, sc.params)
    assert np.array_equal(state.s, before[0]) and np.array_equal(state.v, before[1])
    assert np.array_equal(state.order, before[2])
    assert np.array_equal(a.s, b.s) and a.step == state.step + 1
    moving = state.active & ~sc.params.is_static & (state.v > 0.5)
    assert np.all(a.s[moving] > state.s[moving])


def test_config_validation_and_bad_input():
    with pytest.raises(ValueError, match="street_min_agents"):
        SyntheticConfig(street_min_agents=9, street_max_agents=5)
    with pytest.raises(ValueError, match="cyclist_prob"):
        SyntheticConfig(cyclist_prob=1.5)
    with pytest.raises(ValueError, match="style_prob"):
        SyntheticConfig(style_prob_timid=0.5)
    with pytest.raises(ValueError, match="highway.*street.*intersection"):
        generate_scenario("roundabout", 0)
    with pytest.raises(ValueError, match="seed"):
        generate_scenario("street", -1)


def test_failed_draws_are_redrawn_then_reported(monkeypatch):
    from mind.data.synthetic import generator

    calls = []

    def reject_first(setup, ro, cfg):
        calls.append(1)
        return "rejected for the test" if len(calls) == 1 else None

    monkeypatch.setattr(generator, "check_rollout", reject_first)
    sc = generate_scene("street", 3)
    assert sc.attempt == 1 and len(calls) == 2
    monkeypatch.setattr(generator, "check_rollout", lambda *a: "always rejected")
    with pytest.raises(ScenarioError, match="synthetic-street-000003.*always rejected"):
        generate_scenario("street", 3, replace(SyntheticConfig(), max_attempts=2))


def test_nearest_path_distance_is_the_norm_table_minimum_to_the_bit():
    from mind.data.synthetic.scenery import _nearest_distance

    rng = np.random.default_rng(1)
    paths, points = rng.normal(0.0, 30.0, (7, 40, 2)), rng.normal(0.0, 30.0, (25, 2))
    table = np.linalg.norm(paths[:, :, None] - points[None, None], axis=-1).min(axis=(1, 2), initial=np.inf)
    assert np.array_equal(_nearest_distance(paths, points), table)
    assert np.isinf(_nearest_distance(paths, points[:0])).all()


@pytest.mark.parametrize("lanes", [(1, 1), (2, 1)])
def test_route_pair_zones_are_those_of_each_pair_s_own_nearest_sample_query(lanes):
    """``pair_table`` queries each route's samples once per kind of route; every pair's conflict zone
    (where it starts and ends along route i) is that of querying the pair alone."""
    from mind.data.synthetic.layouts import intersection_layout
    from mind.data.synthetic.route_tables import (
        PED_ROUTE_WIDTH_M,
        VEH_PED_ZONE_MARGIN_M,
        VEH_VEH_ZONE_MARGIN_M,
        VEHICLE_ROUTE_WIDTH_M,
        first_run,
        pair_table,
    )

    rt = intersection_layout(*lanes, 3.5).routes
    table = pair_table(rt)
    stride = max(int(round(1.0 / rt.ds_m)), 1)
    pts = [rt.xy[i, : int(np.floor(rt.length_m[i] / rt.ds_m)) + 1 : stride] for i in range(rt.num_routes)]
    width = np.where(rt.is_ped, PED_ROUTE_WIDTH_M, VEHICLE_ROUTE_WIDTH_M)
    assert rt.is_ped.any() and (~rt.is_ped).any()  # both kinds of route, so both thresholds are used
    checked = 0
    for i in range(rt.num_routes):
        for j in range(rt.num_routes):
            if i == j or table.relation[i, j] == 0:
                continue
            margin = VEH_PED_ZONE_MARGIN_M if (rt.is_ped[i] or rt.is_ped[j]) else VEH_VEH_ZONE_MARGIN_M
            dist, _ = cKDTree(pts[j]).query(pts[i], distance_upper_bound=0.5 * (width[i] + width[j]) + margin)
            a, _ = first_run(np.isfinite(dist))
            assert table.zone_start_m[i, j] == a * rt.ds_m * stride
            checked += 1
    assert checked > 10
