"""The AV2-like synthetic world: defaults unchanged, preset scenes plausible, tracker noise on the history only."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from benchmarks.realism import kind_sequence, load_preset
from mind.data.synthetic import SyntheticConfig, generate_scenario, generate_scene, oriented_box_overlaps
from mind.data.synthetic.checks import MIN_VALID_STEPS
from mind.data.synthetic.tracker import apply_tracker_noise
from mind.types import BOX_SIZE_M, NUM_OBSERVED_STEPS, ObjectType, TrackCategory, box_sizes

KINDS = ("intersection", "street", "highway")


@pytest.fixture(scope="module")
def preset() -> SyntheticConfig:
    return load_preset("av2_like")[0]


def _clean(cfg: SyntheticConfig) -> SyntheticConfig:
    """``cfg`` without its tracker noise (the ground truth)."""
    return replace(cfg, **{f.name: 0.0 for f in fields(cfg) if f.name.startswith("tracker_") and f.name.endswith(
        ("_m", "_mps", "_rad", "_prob")) and f.name != "tracker_velocity_noise_full_mps"})


def test_new_settings_default_to_the_original_world():
    cfg = SyntheticConfig()
    for kind in KINDS:
        a, b = generate_scenario(kind, 5), generate_scenario(kind, 5, cfg)
        np.testing.assert_array_equal(a.tracks.positions, b.tracks.positions)
        assert (a.tracks.categories == b.tracks.categories).all()
    with pytest.raises(ValueError, match="partial_track_prob"):
        SyntheticConfig(partial_track_prob=1.5)
    with pytest.raises(ValueError, match="lane_width_offset_m"):
        SyntheticConfig(lane_width_offset_m=-2.0)


def test_kind_sequence_interleaves_by_share():
    assert kind_sequence(6, ("a", "b", "c"), (1.0, 1.0, 1.0)) == ["a", "b", "c"] * 2
    seq = kind_sequence(100, ("a", "b"), (1.0, 3.0))
    assert seq.count("a") == 25 and seq[:4].count("b") == 3


@pytest.mark.parametrize("kind", KINDS)
def test_preset_ground_truth_passes_the_checks(preset, kind):
    cfg = _clean(preset)
    for seed in (0, 1):
        sc = generate_scene(kind, seed, cfg)
        t, s = sc.scenario.tracks, sc.scenario
        # collision-free with the AV2 boxes and the true footprints
        for sizes in (box_sizes(t.object_types), sc.footprint_m):
            assert len(oriented_box_overlaps(t.positions, t.headings, t.valid, sizes)) == 0
        # plausible speeds; scenery (sim_index -1) never moves
        speed = np.linalg.norm(t.velocities, axis=-1)
        assert speed[t.valid].max() < 1.15 * max(preset.highway_desired_speed_mps, preset.intersection_desired_speed_mps,
                                                 preset.street_desired_speed_mps) * 1.12 * 1.08
        scenery = sc.sim_index < 0  # standing scenery (-1) and sidewalk walkers (-2)
        assert speed[sc.sim_index == -1].max(initial=0.0) == 0.0
        # moving vehicles on a lane, scenery beside the lanes
        centre = s.map.lanes.centerlines.resample(200).reshape(-1, 2)
        dist = cKDTree(centre).query(t.positions[t.valid])[0]
        rows = np.broadcast_to(np.arange(t.num_agents)[:, None], t.valid.shape)[t.valid]
        veh = (np.asarray(t.object_types)[rows] == ObjectType.VEHICLE) & ~scenery[rows]
        assert dist[veh].max() < 2.5, f"{kind} {seed}: a driving vehicle {dist[veh].max():.2f} m off its lane"
        assert (dist[scenery[rows]] > 1.5).all()
        # the ego and the focal track fully observed; every track at least MIN_VALID_STEPS
        assert t.valid[s.ego_index].all() and t.valid[s.focal_index].all()
        assert (t.valid.sum(axis=1) >= MIN_VALID_STEPS).all()
        frag = t.categories == int(TrackCategory.TRACK_FRAGMENT)
        assert (~t.valid[frag].all(axis=1)).all()


def test_preset_has_parked_vehicles_and_fragments(preset):
    sc = generate_scene("street", 3, preset)
    t = sc.scenario.tracks
    parked = (sc.sim_index < 0) & (np.asarray(t.object_types) == ObjectType.VEHICLE)
    assert parked.sum() >= 2
    assert (t.categories == int(TrackCategory.TRACK_FRAGMENT)).sum() >= 2


def test_tracker_noise_only_on_the_observed_history(preset):
    clean = generate_scenario("intersection", 2, _clean(preset))
    noisy = apply_tracker_noise(clean, preset, np.random.default_rng(0))
    a, b = clean.tracks, noisy.tracks
    h = NUM_OBSERVED_STEPS
    for x, y in ((a.positions, b.positions), (a.velocities, b.velocities), (a.headings, b.headings)):
        np.testing.assert_array_equal(x[:, h:], y[:, h:])  # the future is the ground truth
        np.testing.assert_array_equal(x[clean.ego_index], y[clean.ego_index])  # the ego is not tracked
        np.testing.assert_array_equal(x[~a.valid], y[~b.valid])  # invalid steps stay zero
    others = np.ones(a.num_agents, bool)
    others[clean.ego_index] = False
    obs = a.valid[:, :h] & others[:, None]
    moved = np.linalg.norm(a.positions[:, :h] - b.positions[:, :h], axis=-1)[obs]
    assert 0 < np.median(moved) < 1.0
    # a stopped object keeps reporting velocity 0
    stopped = obs & (np.linalg.norm(a.velocities[:, :h], axis=-1) == 0)
    assert np.abs(b.velocities[:, :h][stopped]).max(initial=0.0) == 0.0
    # the same stream gives the same noise; all-zero settings give the scenario itself
    again = apply_tracker_noise(clean, preset, np.random.default_rng(0))
    np.testing.assert_array_equal(again.tracks.positions, b.positions)
    assert apply_tracker_noise(clean, SyntheticConfig(), np.random.default_rng(0)) is clean


def test_heading_jitter_wanders_from_the_current_heading(preset):
    clean = generate_scenario("street", 3, _clean(preset))
    cfg = replace(SyntheticConfig(), tracker_heading_jitter_rad=1e-3, tracker_heading_jitter_spread=4.0)
    noisy = apply_tracker_noise(clean, cfg, np.random.default_rng(0))
    a, b = clean.tracks, noisy.tracks
    h = NUM_OBSERVED_STEPS
    types = np.asarray(a.object_types)
    static = np.isin(types, [int(ObjectType.STATIC), int(ObjectType.BACKGROUND), int(ObjectType.CONSTRUCTION),
                             int(ObjectType.RIDERLESS_BICYCLE), int(ObjectType.UNKNOWN)])
    np.testing.assert_array_equal(a.headings[static], b.headings[static])  # static objects keep their heading
    np.testing.assert_array_equal(a.positions, b.positions)  # heading only
    np.testing.assert_array_equal(a.headings[:, h - 1:], b.headings[:, h - 1:])  # zero at the current step
    moving_rows = ~static
    moving_rows[clean.ego_index] = False
    obs = a.valid[:, : h - 1] & moving_rows[:, None]
    parked = obs & (np.linalg.norm(a.velocities[:, : h - 1], axis=-1) == 0)
    assert parked.any()
    d = np.abs(np.angle(np.exp(1j * (b.headings[:, : h - 1] - a.headings[:, : h - 1]))))
    assert 0 < np.median(d[parked]) < 0.1  # stopped objects' headings wander too (random walk, mrad)
    with pytest.raises(ValueError, match="tracker_heading_jitter_spread"):
        SyntheticConfig(tracker_heading_jitter_spread=0.5)


def test_cyclist_noise_scale_multiplies_only_cyclist_positions(preset):
    clean = next(sc for seed in range(20) for sc in [generate_scenario("intersection", seed, _clean(preset))]
                 if (np.asarray(sc.tracks.object_types) == ObjectType.CYCLIST).any())
    base = replace(preset, tracker_cyclist_noise_scale=1.0)
    one = apply_tracker_noise(clean, base, np.random.default_rng(0)).tracks
    three = apply_tracker_noise(clean, replace(base, tracker_cyclist_noise_scale=3.0), np.random.default_rng(0)).tracks
    cyc = np.asarray(clean.tracks.object_types) == ObjectType.CYCLIST
    p0 = clean.tracks.positions
    np.testing.assert_allclose(three.positions[cyc] - p0[cyc], 3.0 * (one.positions[cyc] - p0[cyc]), atol=1e-9)
    np.testing.assert_array_equal(three.positions[~cyc], one.positions[~cyc])
    np.testing.assert_array_equal(three.velocities, one.velocities)
    np.testing.assert_array_equal(three.headings, one.headings)


def _lane_clearance_m(lanes, xy: np.ndarray) -> np.ndarray:
    """float ``[N]``: distance from each point to the nearest lane's area (m; negative inside a lane)."""
    centre = lanes.centerlines.resample(200)  # [L, K, 2]
    half = 0.5 * np.linalg.norm(lanes.left_boundaries.resample(200) - lanes.right_boundaries.resample(200), axis=-1)
    d = np.linalg.norm(xy[:, None, None] - centre[None], axis=-1) - half[None]  # [N, L, K]
    return d.min(axis=(1, 2))


def test_sidewalk_walkers_walk_beside_the_lanes(preset):
    """Sidewalk walkers (sim_index -2): pedestrians at walking speed, off every lane, overlapping nothing."""
    cfg = _clean(preset)
    assert cfg.sidewalk_walkers_per_100m > 0
    n_walkers = 0
    for kind, seed in (("intersection", 0), ("intersection", 4), ("street", 1), ("street", 3)):
        sc = generate_scene(kind, seed, cfg)
        t = sc.scenario.tracks
        walker = sc.sim_index == -2
        n_walkers += int(walker.sum())
        if not walker.any():
            continue
        assert (np.asarray(t.object_types)[walker] == ObjectType.PEDESTRIAN).all()
        assert (t.valid[walker].sum(axis=1) >= MIN_VALID_STEPS).all()
        assert not (t.categories[walker] == int(TrackCategory.FOCAL_TRACK)).any()
        speed = np.linalg.norm(t.velocities[walker], axis=-1)[t.valid[walker]]
        # after a turn off the sidewalk the sideways sway runs along the walk: its speed amplitude adds
        sway_mps = 2.0 * np.pi * cfg.sidewalk_walker_sway_m / cfg.sidewalk_walker_sway_period_s
        assert speed.min() >= 0.95 * cfg.sidewalk_walker_min_speed_mps - sway_mps and speed.max() < 3.0
        # the reported velocity is the motion itself (central differences of the positions)
        pos = t.positions[walker]
        both = t.valid[walker][:, 2:] & t.valid[walker][:, :-2]
        fd = np.linalg.norm(pos[:, 2:] - pos[:, :-2], axis=-1) / 0.2
        np.testing.assert_allclose(fd[both], np.linalg.norm(t.velocities[walker][:, 1:-1], axis=-1)[both], atol=0.05)
        # off every lane: the pedestrian's box (its half diagonal) never reaches a lane's area
        ped_l, ped_w = BOX_SIZE_M[ObjectType.PEDESTRIAN]
        clearance = _lane_clearance_m(sc.scenario.map.lanes, pos[t.valid[walker]])
        assert clearance.min() > 0.5 * np.hypot(ped_l, ped_w), f"{kind} {seed}: a walker {clearance.min():.2f} m from a lane"
        # never overlapping any agent, scenery object or other walker (AV2 boxes and true footprints)
        for sizes in (box_sizes(t.object_types), sc.footprint_m):
            assert len(oriented_box_overlaps(t.positions, t.headings, t.valid, sizes)) == 0
    assert n_walkers >= 3
    # off by default: the default world has none
    assert not (generate_scene("street", 1).sim_index == -2).any()


def test_sidewalk_walker_settings_are_checked():
    with pytest.raises(ValueError, match="sidewalk_walker_sway_m"):
        SyntheticConfig(sidewalk_walker_sway_m=2.0)
    with pytest.raises(ValueError, match="sidewalk_walkers_per_100m"):
        SyntheticConfig(sidewalk_walkers_per_100m=25.0)
    with pytest.raises(ValueError, match="sidewalk_walker_speed_mps"):
        SyntheticConfig(sidewalk_walker_speed_mps=0.0)


def test_turning_walkers_leave_the_sidewalk_away_from_the_road(preset):
    """With ``sidewalk_walker_turn_prob`` 1 every walker turns a quarter circle off the sidewalk, away
    from the lanes, and still overlaps nothing."""
    cfg = replace(_clean(preset), sidewalk_walker_turn_prob=1.0)
    turned = 0
    for kind, seed in (("intersection", 0), ("intersection", 4), ("street", 1), ("street", 3)):
        sc = generate_scene(kind, seed, cfg)
        t = sc.scenario.tracks
        for row in np.flatnonzero(sc.sim_index == -2):
            v = t.valid[row]
            head = np.unwrap(t.headings[row][v])
            assert np.ptp(head) < 0.5 * np.pi + 0.35  # at most a quarter turn (plus the sway)
            if np.ptp(head) < np.radians(85):
                continue  # it turns (all of it) outside the steps it is seen
            turned += 1
            clearance = _lane_clearance_m(sc.scenario.map.lanes, t.positions[row][v])
            k = int(np.argmax(np.abs(head - head[0]) > np.radians(80)))  # after the turn
            assert clearance[-1] > clearance[k] - 0.05  # moving away from the road, not into it
        for sizes in (box_sizes(t.object_types), sc.footprint_m):
            assert len(oriented_box_overlaps(t.positions, t.headings, t.valid, sizes)) == 0
    assert turned >= 1
    with pytest.raises(ValueError, match="sidewalk_walker_turn_prob"):
        SyntheticConfig(sidewalk_walker_turn_prob=1.5)


def _with_pedestrians(preset):
    return next(sc for seed in range(20) for sc in [generate_scenario("intersection", seed, _clean(preset))]
                if (np.asarray(sc.tracks.object_types) == ObjectType.PEDESTRIAN).sum() >= 2)


def test_pedestrian_heading_walk_holds_standing_pedestrians_and_leaves_others(preset):
    clean = _with_pedestrians(preset)
    cfg = replace(SyntheticConfig(), tracker_pedestrian_heading_jitter_rad=0.01)
    noisy = apply_tracker_noise(clean, cfg, np.random.default_rng(0)).tracks
    a, h = clean.tracks, NUM_OBSERVED_STEPS
    ped = np.asarray(a.object_types) == ObjectType.PEDESTRIAN
    np.testing.assert_array_equal(noisy.headings[~ped], a.headings[~ped])  # only pedestrians
    np.testing.assert_array_equal(noisy.positions, a.positions)  # headings only
    np.testing.assert_array_equal(noisy.headings[:, h - 1:], a.headings[:, h - 1:])  # zero at the current step
    speed = np.linalg.norm(a.velocities[:, :h], axis=-1)
    d = np.abs(np.angle(np.exp(1j * (noisy.headings[:, :h] - a.headings[:, :h]))))
    obs = a.valid[:, :h] & ped[:, None]
    standing = np.flatnonzero(ped & (np.where(a.valid[:, :h], speed, 0.0).max(axis=1) == 0))
    walking = obs & (speed >= 1.0)
    assert walking.any()
    assert d[walking].max() > 0.01  # a walking pedestrian's heading wanders
    np.testing.assert_array_equal(d[standing], 0.0)  # a standing one's holds


def test_moving_heading_jitter_leaves_parked_tracks_as_they_were(preset):
    clean = generate_scenario("street", 3, _clean(preset))
    base = replace(SyntheticConfig(), tracker_heading_jitter_rad=1e-3)
    plain = apply_tracker_noise(clean, base, np.random.default_rng(0)).tracks
    more = apply_tracker_noise(clean, replace(base, tracker_heading_jitter_moving_rad=4e-3), np.random.default_rng(0)).tracks
    a, h = clean.tracks, NUM_OBSERVED_STEPS
    speed = np.linalg.norm(a.velocities[:, :h], axis=-1)
    parked = np.flatnonzero(np.where(a.valid[:, :h], speed, 0.0).max(axis=1) == 0)
    fast = np.flatnonzero(np.where(a.valid[:, :h], speed, np.inf).min(axis=1) >= base.tracker_velocity_noise_full_mps)
    fast = fast[fast != clean.ego_index]
    assert len(parked) and len(fast)
    np.testing.assert_allclose(more.headings[parked], plain.headings[parked], atol=1e-12)
    # at full speed the same draws scaled by 4 (steps before the current one)
    step = lambda x: np.angle(np.exp(1j * (np.diff(x[fast, :h], axis=1) - np.diff(a.headings[fast, :h], axis=1))))  # noqa: E731
    pair = a.valid[fast, 1:h] & a.valid[fast, : h - 1]
    np.testing.assert_allclose(step(more.headings)[pair], 4.0 * step(plain.headings)[pair], rtol=1e-6, atol=1e-12)
    with pytest.raises(ValueError, match="tracker_heading_jitter_moving_rad"):
        SyntheticConfig(tracker_heading_jitter_moving_rad=3e-3)  # nothing to scale without the heading walk


def test_jitter_spread_scales_only_the_white_jitter(preset):
    clean = generate_scenario("street", 3, _clean(preset))
    base = replace(SyntheticConfig(), tracker_drift_speed_mps=0.05, tracker_track_spread=2.0)
    one = apply_tracker_noise(clean, base, np.random.default_rng(0)).tracks
    spread = apply_tracker_noise(clean, replace(base, tracker_jitter_spread=15.0), np.random.default_rng(0)).tracks
    np.testing.assert_array_equal(spread.positions, one.positions)  # no white jitter: the drift is unchanged
    noisy = replace(base, tracker_position_jitter_m=0.01)
    p1 = apply_tracker_noise(clean, noisy, np.random.default_rng(0)).tracks.positions
    p15 = apply_tracker_noise(clean, replace(noisy, tracker_jitter_spread=15.0), np.random.default_rng(0)).tracks.positions
    second = lambda p: np.linalg.norm(p[:, 2:NUM_OBSERVED_STEPS] - 2 * p[:, 1:NUM_OBSERVED_STEPS - 1] + p[:, :NUM_OBSERVED_STEPS - 2], axis=-1)  # noqa: E731
    obs = clean.tracks.valid[:, :NUM_OBSERVED_STEPS - 2] & clean.tracks.valid[:, 2:NUM_OBSERVED_STEPS]
    obs[clean.ego_index] = False
    per_track_1 = np.array([np.median(second(p1)[r][obs[r]]) for r in np.flatnonzero(obs.any(axis=1))])
    per_track_15 = np.array([np.median(second(p15)[r][obs[r]]) for r in np.flatnonzero(obs.any(axis=1))])
    # one factor per track: the spread of the tracks' jitter widens (log std of a log-uniform in [1/15, 15] is 1.56)
    assert np.std(np.log(per_track_15)) > np.std(np.log(per_track_1)) + 0.8


@pytest.mark.parametrize("kind", KINDS)
def test_lane_clearance_agrees_with_the_full_distance_table(kind):
    """The KD-tree search of ``_clear_of_lanes`` gives the answer of every point against every lane sample."""
    from mind.data.synthetic.scenery import _POINTS_PER_LANE, LANE_CLEARANCE_M, _clear_of_lanes

    lanes = generate_scenario(kind, 2).map.lanes
    centre = lanes.centerlines.resample(_POINTS_PER_LANE)
    half = 0.5 * np.linalg.norm(lanes.left_boundaries.resample(_POINTS_PER_LANE)
                                - lanes.right_boundaries.resample(_POINTS_PER_LANE), axis=-1)
    rng = np.random.default_rng(0)
    lo, hi = centre.reshape(-1, 2).min(0) - 10.0, centre.reshape(-1, 2).max(0) + 10.0
    xy = rng.uniform(lo, hi, (3000, 2))
    width = rng.uniform(0.2, 1.5, len(xy))
    margin = (np.linalg.norm(xy[:, None, None] - centre[None], axis=-1) - half[None]).min(axis=(1, 2))
    expected = margin - width - LANE_CLEARANCE_M > 0
    assert 0.05 < expected.mean() < 0.95  # both answers occur
    np.testing.assert_array_equal(_clear_of_lanes(lanes, xy, width), expected)
    assert _clear_of_lanes(lanes, xy[:0], width[:0]).shape == (0,)
