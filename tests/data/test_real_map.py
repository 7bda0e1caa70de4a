"""Synthetic traffic on the real AV2 sample maps: av2 reads the scenes back and they pass the sanity
checks of procedural scenes; route tables follow the real lane graph; settings fail loudly; the CLI.

Only the sample MAPS are read (their tracks are the real test set and are never used here).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from av2.datasets.motion_forecasting.scenario_serialization import load_argoverse_scenario_parquet
from av2.map.map_api import ArgoverseStaticMap

from mind.data.synthetic import export_av2, finite_difference_accel, oriented_box_overlaps
from mind.data.synthetic.real_map import RealMapConfig
from mind.data.synthetic.real_map_layout import RealMapRoutes, RouteClass, real_map_layout, resolve_map_file
from mind.data.synthetic.real_map_output import generate_real_map_scenario, generate_real_map_scene
from mind.data.synthetic.route_tables import Relation
from mind.types import DT_S, EGO_TRACK_ID, ObjectType, TrackCategory

SAMPLE_IDS = (
    "08a8b0c9-f93f-4ade-bcaa-e5348aeca381",
    "24520ce8-038f-4e5e-a455-8c06877504ab",
    "624a047f-598b-4d2f-ba4b-27e6699896dc",
    "f4eaa49a-74a1-4829-81b2-052a650878c3",
)
SEEDS = (0, 1)
# plausible-speed bounds per type (m/s): urban traffic, cyclists, walkers
MAX_SPEED_MPS = {ObjectType.VEHICLE: 20.0, ObjectType.CYCLIST: 8.0, ObjectType.PEDESTRIAN: 2.5}
LANE_MARGIN_M = 0.3  # route smoothing may cut a corner by this much beyond the lane boundary


@pytest.fixture(scope="module", params=SAMPLE_IDS)
def sample_map(request, av2_samples_dir: Path) -> Path:
    return av2_samples_dir / request.param


def _lane_area(m) -> shapely.Geometry:
    ln = m.lanes
    polys = [shapely.Polygon(np.concatenate([ln.left_boundaries[i], ln.right_boundaries[i][::-1]])).buffer(0)
             for i in range(ln.num_lanes)]
    return shapely.union_all(polys).buffer(LANE_MARGIN_M)


def test_scenes_on_each_sample_map_read_back_and_pass_the_sanity_checks(sample_map, tmp_path):
    map_file = resolve_map_file(sample_map)
    real_lane_ids = set(ArgoverseStaticMap.from_json(map_file).vector_lane_segments)
    for seed in SEEDS:
        scene = generate_real_map_scene(sample_map, seed)
        sc = scene.scenario
        folder = export_av2(sc, tmp_path)
        av = load_argoverse_scenario_parquet(folder / f"scenario_{sc.scenario_id}.parquet")
        static = ArgoverseStaticMap.from_json(folder / f"log_map_archive_{sc.scenario_id}.json")
        # av2 reads back the tracks and the real lane graph
        assert av.scenario_id == sc.scenario_id and av.focal_track_id == sc.tracks.track_ids[sc.focal_index]
        assert [tr.track_id for tr in av.tracks] == list(sc.tracks.track_ids)
        for a, tr in enumerate(av.tracks):
            steps = np.array([st.timestep for st in tr.object_states])
            assert np.array_equal(steps, np.flatnonzero(sc.tracks.valid[a]))
            pos = np.array([st.position for st in tr.object_states])
            np.testing.assert_allclose(pos, sc.tracks.positions[a, steps], atol=1e-9)
        assert set(static.vector_lane_segments) == real_lane_ids
        assert len(static.vector_pedestrian_crossings) == len(sc.map.crosswalks.ids)
        t = sc.tracks
        # ego present at every step, a focal track fully observed
        assert t.track_ids[sc.ego_index] == EGO_TRACK_ID and t.valid[sc.ego_index].all()
        assert t.valid[sc.focal_index].all() and t.categories[sc.focal_index] == TrackCategory.FOCAL_TRACK
        # collision-free ground truth (true footprints)
        assert len(oriented_box_overlaps(t.positions, t.headings, t.valid, scene.footprint_m)) == 0
        # plausible speeds and accelerations
        speed = np.linalg.norm(t.velocities, axis=-1)
        for otype, vmax in MAX_SPEED_MPS.items():
            sel = (t.object_types == otype)[:, None] & t.valid
            assert speed[sel].max(initial=0.0) <= vmax, (otype, speed[sel].max())
        assert finite_difference_accel(t.positions, t.valid).max() <= RealMapConfig().max_abs_accel_mps2
        step = np.linalg.norm(np.diff(t.positions, axis=1), axis=-1) / DT_S
        both = t.valid[:, 1:] & t.valid[:, :-1]
        np.testing.assert_allclose(step[both], 0.5 * (speed[:, 1:] + speed[:, :-1])[both], atol=0.15)
        # vehicles and cyclists on the real lanes
        on_road = np.isin(t.object_types, [ObjectType.VEHICLE, ObjectType.CYCLIST])[:, None] & t.valid
        xy = t.positions[on_road]
        assert shapely.contains_xy(_lane_area(sc.map), xy[:, 0], xy[:, 1]).all()


def test_a_bare_map_json_gives_the_scene_of_its_folder_and_scenes_are_pure_functions_of_the_seed(av2_samples_dir):
    folder = av2_samples_dir / SAMPLE_IDS[1]
    a = generate_real_map_scenario(folder, 3)
    b = generate_real_map_scenario(resolve_map_file(folder), 3)
    c = generate_real_map_scenario(folder, 4)
    assert a.scenario_id == b.scenario_id == f"av2map-{SAMPLE_IDS[1]}-000003"
    for name in ("positions", "headings", "velocities", "valid", "categories", "object_types"):
        np.testing.assert_array_equal(getattr(a.tracks, name), getattr(b.tracks, name))
    assert a.tracks.positions.shape != c.tracks.positions.shape or not np.allclose(a.tracks.positions,
                                                                                    c.tracks.positions)


def test_routes_follow_the_lane_graph_and_conflicts_are_real(av2_samples_dir):
    rl = real_map_layout(str(av2_samples_dir / SAMPLE_IDS[1]))
    ln, rt, pt = rl.map.lanes, rl.layout.routes, rl.layout.pairs
    succ = {(int(a), int(b)) for a, b in ln.successors}
    neigh = {(i, int(n)) for i in range(ln.num_lanes) for n in (ln.left_neighbors[i], ln.right_neighbors[i]) if n >= 0}
    lane_changes = 0
    for r in np.flatnonzero(rl.route_class != RouteClass.WALK):
        lanes = rt.lanes_of(r)
        for a, b in zip(lanes[:-1], lanes[1:]):
            assert (int(a), int(b)) in succ | neigh
            lane_changes += (int(a), int(b)) in neigh - succ
        # the route runs along its lanes: every sample within a lane width of their centerlines
        pts = np.concatenate([ln.centerlines[i] for i in lanes])
        dense = rt.xy[r, : int(rt.length_m[r] / rt.ds_m)]
        d = np.min(np.linalg.norm(dense[:, None] - pts[None], axis=-1), axis=1)
        assert d.max() < 4.0
    assert lane_changes > 0
    walks = np.flatnonzero(rl.route_class == RouteClass.WALK)
    assert len(walks) == 2 * len(rl.map.crosswalks.ids)
    veh = np.flatnonzero(rl.route_class == RouteClass.VEHICLE)
    # walks cross vehicle routes and pedestrians yield; relations are symmetric in who interacts
    cross = pt.relation[np.ix_(walks, veh)] == Relation.CROSS
    assert cross.any() and (pt.priority[np.ix_(walks, veh)][cross] == -1).all()
    assert np.array_equal(pt.relation == Relation.NONE, pt.relation.T == Relation.NONE)
    # vehicle routes that cross at the intersection conflict
    assert (pt.relation[np.ix_(veh, veh)] == Relation.CROSS).any()


@pytest.mark.parametrize(("cls", "kw", "match"), [
    (RealMapConfig, {"min_vehicles": 5, "max_vehicles": 2}, "min_vehicles=5 exceeds max_vehicles"),
    (RealMapConfig, {"cyclist_prob": "abc"}, "RealMapConfig.cyclist_prob"),
    (RealMapConfig, {"conflict_share": 1.5}, "conflict_share"),
    (RealMapRoutes, {"min_route_length_m": 300.0}, "min_route_length_m"),
    (RealMapRoutes, {"max_routes": 0}, "RealMapRoutes.max_routes"),
], ids=["range", "type", "probability", "route-lengths", "max-routes"])
def test_settings_fail_naming_the_key(cls, kw, match):
    with pytest.raises(ValueError, match=match):
        cls(**kw)


def test_a_missing_map_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no AV2 map"):
        resolve_map_file(tmp_path / "nowhere.json")
    with pytest.raises(FileNotFoundError, match="expected one log_map_archive"):
        resolve_map_file(tmp_path)


def test_cli_writes_real_map_scenes(av2_samples_dir, tmp_path):
    from hydra import compose, initialize_config_dir

    from mind.data.generate import CONFIG_DIR, run

    folder = av2_samples_dir / SAMPLE_IDS[0]
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(config_name="generate", overrides=[
            "kind=av2_map", f"map={resolve_map_file(folder)}", "num_scenes=2", "seed=5", f"out_dir={tmp_path / 'out'}"])
        assert run(cfg) == (2, 0)
        cfg = compose(config_name="generate", overrides=["kind=av2_map", f"out_dir={tmp_path / 'none'}"])
        with pytest.raises(ValueError, match="map: kind=av2_map needs map="):
            run(cfg)
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == [f"av2map-{SAMPLE_IDS[0]}-{s:06d}" for s in (5, 6)]
    ref = generate_real_map_scenario(folder, 5)
    av = load_argoverse_scenario_parquet(tmp_path / "out" / names[0] / f"scenario_{names[0]}.parquet")
    assert [tr.track_id for tr in av.tracks] == list(ref.tracks.track_ids)
    assert not (tmp_path / "none").exists()


def test_training_data_mixes_procedural_and_real_map_scenes(av2_samples_dir, tmp_path):
    from mind.data.datamodule import SceneDataModule
    from mind.data.features import FeatureConfig
    from mind.data.sources import REAL_MAP_KIND as DM_KIND
    from mind.data.sources import SyntheticSource
    from mind.data.synthetic.real_map_layout import REAL_MAP_KIND

    assert DM_KIND == REAL_MAP_KIND
    with pytest.raises(ValueError, match="SyntheticSource.real_maps"):
        SyntheticSource(kinds=("intersection", REAL_MAP_KIND), mix=(1.0, 1.0))
    src = SyntheticSource(kinds=("intersection", REAL_MAP_KIND), mix=(1.0, 3.0), real_maps=(str(av2_samples_dir),),
                          num_train=4, num_val=1, num_test=0)
    assert [k for k, _ in src.plan("train")].count(REAL_MAP_KIND) == 3
    feats = FeatureConfig(max_agents=8, max_lanes=24, lane_points=7, route_points=6)
    mod = SceneDataModule(source="synthetic", features=feats, synthetic=src, cache_dir=tmp_path, batch_size=2)
    mod.prepare_data()
    mod.setup("fit")
    keys = mod.datasets["train"].scene_keys
    assert len(keys) == 4 and sum(k.startswith(f"synthetic-{REAL_MAP_KIND}-") for k in keys) == 3
    batch = next(iter(mod.train_dataloader()))
    assert batch.batch_size == 2 and bool(batch.agent_mask[:, 0].all())
    # the default source plans no real-map scene and its cache key does not see the new options
    default = SceneDataModule(source="synthetic", cache_dir=tmp_path)
    assert "real_maps" not in default._cache_description() and mod.cache.key != default.cache.key
