"""AV2 boundary: the loader agrees with the official av2 readers on the four real samples,
derives a scenario kind (mind.data.scenario_kind), and turns bad files into one clear error."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from av2.datasets.motion_forecasting.scenario_serialization import load_argoverse_scenario_parquet
from av2.map.map_api import ArgoverseStaticMap

from mind.data.av2 import ScenarioFiles, load_scenario
from mind.data.scenario import (
    ScenarioError,
)
from mind.data.scenario_kind import scenario_kind
from mind.types import EGO_TRACK_ID, LaneType, ObjectType, ScenarioKind, TrackCategory

SAMPLE_IDS = (
    "08a8b0c9-f93f-4ade-bcaa-e5348aeca381",
    "24520ce8-038f-4e5e-a455-8c06877504ab",
    "624a047f-598b-4d2f-ba4b-27e6699896dc",
    "f4eaa49a-74a1-4829-81b2-052a650878c3",
)
# Kinds the documented rule gives these samples: every ego path here drives through lanes
# flagged is_intersection (see README of the samples folder).
EXPECTED_KINDS = {sid: ScenarioKind.INTERSECTION for sid in SAMPLE_IDS}


def _av2_track_arrays(av2_scenario, num_steps: int):
    """Dense arrays from av2's per-state objects (reference implementation, loops allowed in tests)."""
    n = len(av2_scenario.tracks)
    pos = np.full((n, num_steps, 2), np.nan)
    vel = np.full((n, num_steps, 2), np.nan)
    head = np.full((n, num_steps), np.nan)
    valid = np.zeros((n, num_steps), dtype=bool)
    for a, track in enumerate(av2_scenario.tracks):
        for st in track.object_states:
            pos[a, st.timestep] = st.position
            vel[a, st.timestep] = st.velocity
            head[a, st.timestep] = st.heading
            valid[a, st.timestep] = True
    return pos, vel, head, valid


@pytest.fixture(scope="module", params=SAMPLE_IDS)
def sample(request, av2_samples_dir: Path):
    folder = av2_samples_dir / request.param
    files = ScenarioFiles.of(folder)
    return (
        request.param,
        load_scenario(folder),
        load_argoverse_scenario_parquet(files.parquet),
        ArgoverseStaticMap.from_json(files.map_json),
        json.loads(files.map_json.read_text()),
    )


def test_tracks_equal_av2_loader(sample):
    sid, scen, ref, _, _ = sample
    t = scen.tracks
    assert scen.scenario_id == ref.scenario_id == sid
    assert scen.city == ref.city_name
    assert t.num_agents == len(ref.tracks)
    np.testing.assert_array_equal(t.track_ids, [tr.track_id for tr in ref.tracks])
    np.testing.assert_array_equal(
        t.object_types, [ObjectType.from_av2_name(tr.object_type.value) for tr in ref.tracks]
    )
    np.testing.assert_array_equal(t.categories, [tr.category.value for tr in ref.tracks])
    np.testing.assert_allclose(scen.timestamps_ns, ref.timestamps_ns, rtol=0, atol=1e3)
    pos, vel, head, valid = _av2_track_arrays(ref, t.num_steps)
    np.testing.assert_array_equal(t.valid, valid)
    np.testing.assert_array_equal(t.positions[valid], pos[valid])
    np.testing.assert_array_equal(t.velocities[valid], vel[valid])
    np.testing.assert_array_equal(t.headings[valid], head[valid])
    # the AV trajectory explicitly: every step of the 11 s present, same states as av2
    av = next(tr for tr in ref.tracks if tr.track_id == EGO_TRACK_ID)
    e = scen.ego_index
    assert t.track_ids[e] == EGO_TRACK_ID
    np.testing.assert_array_equal(np.flatnonzero(t.valid[e]), [st.timestep for st in av.object_states])
    np.testing.assert_array_equal(t.positions[e][t.valid[e]], [st.position for st in av.object_states])
    np.testing.assert_array_equal(t.headings[e][t.valid[e]], [st.heading for st in av.object_states])
    np.testing.assert_array_equal(t.velocities[e][t.valid[e]], [st.velocity for st in av.object_states])
    assert t.num_steps == 110 and scen.num_observed_steps == 50 and scen.current_step == 49
    # focal track
    assert t.track_ids[scen.focal_index] == ref.focal_track_id
    assert t.categories[scen.focal_index] == TrackCategory.FOCAL_TRACK
    assert (t.categories == TrackCategory.FOCAL_TRACK).sum() == 1


def test_lane_graph_equals_av2_static_map(sample):
    _, scen, _, static_map, raw = sample
    lanes = scen.map.lanes
    ids = static_map.get_scenario_lane_segment_ids()
    assert lanes.num_lanes == len(ids) == len(raw["lane_segments"])
    np.testing.assert_array_equal(lanes.lane_ids, ids)
    id_set = set(ids)
    raw_by_id = {ls["id"]: ls for ls in raw["lane_segments"].values()}
    succ = {(int(a), int(b)) for a, b in lanes.lane_ids[lanes.successors]}
    pred = {(int(a), int(b)) for a, b in lanes.lane_ids[lanes.predecessors]}
    ref_succ = {(i, s) for i in ids for s in static_map.get_lane_segment_successor_ids(i) if s in id_set}
    ref_pred = {(i, p) for i in ids for p in static_map.vector_lane_segments[i].predecessors if p in id_set}
    assert succ == ref_succ and len(succ) == len(lanes.successors)
    assert pred == ref_pred
    for i, lid in enumerate(ids):
        seg = static_map.vector_lane_segments[lid]
        # centerline: the JSON's own, which matches av2's midpoint line at both ends
        cl = np.array([[p["x"], p["y"]] for p in raw_by_id[lid]["centerline"]])
        np.testing.assert_array_equal(lanes.centerlines[i], cl)
        mid = static_map.get_lane_segment_centerline(lid)[:, :2]
        np.testing.assert_allclose(lanes.centerlines[i][[0, -1]], mid[[0, -1]], atol=0.05)
        np.testing.assert_array_equal(lanes.left_boundaries[i], seg.left_lane_boundary.xyz[:, :2])
        np.testing.assert_array_equal(lanes.right_boundaries[i], seg.right_lane_boundary.xyz[:, :2])
        assert lanes.is_intersection[i] == static_map.lane_is_in_intersection(lid)
        assert lanes.lane_types[i] == LaneType[seg.lane_type.value]
        assert lanes.left_mark_types[i] == seg.left_mark_type.value
        assert lanes.right_mark_types[i] == seg.right_mark_type.value
        for nb, ref_nb in (
            (lanes.left_neighbors[i], seg.left_neighbor_id),
            (lanes.right_neighbors[i], seg.right_neighbor_id),
        ):
            if ref_nb is None or ref_nb not in id_set:
                assert nb == -1
            else:
                assert lanes.lane_ids[nb] == ref_nb
    crossings = static_map.get_scenario_ped_crossings()
    cw = scen.map.crosswalks
    assert len(cw.ids) == len(crossings)
    for c, pc in enumerate(crossings):
        e1, e2 = pc.get_edges_2d()
        np.testing.assert_array_equal(cw.edge1[c], e1)
        np.testing.assert_array_equal(cw.edge2[c], e2)
    areas = static_map.get_scenario_vector_drivable_areas()
    assert len(scen.map.drivable_areas) == len(areas)
    for a, da in enumerate(areas):
        np.testing.assert_array_equal(scen.map.drivable_areas[a], da.xyz[:, :2])


def test_sample_kind(sample, record_property):
    sid, scen, _, _, _ = sample
    record_property("scenario_kind", scen.kind.value)
    print(f"{sid}: {scen.kind.value}")
    assert scen.kind == EXPECTED_KINDS[sid]
    assert scenario_kind(scen) == scen.kind
    # ego path enters at least one intersection lane: the reason for the label
    assert scen.map.lanes.is_intersection.any()


def test_given_kind_is_kept(av2_samples_dir):
    scen = load_scenario(av2_samples_dir / SAMPLE_IDS[0], kind="highway")
    assert scen.kind is ScenarioKind.HIGHWAY


# ------------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------------


@pytest.fixture
def sample_copy(tmp_path, av2_samples_dir) -> ScenarioFiles:
    sid = SAMPLE_IDS[0]
    dst = tmp_path / sid
    shutil.copytree(av2_samples_dir / sid, dst)
    for f in dst.iterdir():
        f.chmod(0o644)
    dst.chmod(0o755)
    return ScenarioFiles.of(dst)


def test_truncated_parquet(sample_copy):
    data = sample_copy.parquet.read_bytes()
    sample_copy.parquet.write_bytes(data[: len(data) // 2])
    with pytest.raises(ScenarioError, match="cannot read scenario parquet") as exc:
        load_scenario(sample_copy.folder)
    assert sample_copy.parquet.name in str(exc.value)
    assert exc.value.__cause__ is not None


def test_missing_map_json(sample_copy):
    sample_copy.map_json.unlink()
    with pytest.raises(FileNotFoundError, match="file not found") as exc:
        load_scenario(sample_copy.folder)
    assert sample_copy.map_json.name in str(exc.value)


def test_missing_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="folder not found") as exc:
        load_scenario(tmp_path / "nope")
    assert "nope" in str(exc.value)


def test_corrupt_map_json(sample_copy):
    sample_copy.map_json.write_text(sample_copy.map_json.read_text()[:1000])
    with pytest.raises(ScenarioError, match="not valid JSON") as exc:
        load_scenario(sample_copy.folder)
    assert sample_copy.map_json.name in str(exc.value)
    assert exc.value.__cause__ is not None


def test_map_json_missing_field(sample_copy):
    raw = json.loads(sample_copy.map_json.read_text())
    first = next(iter(raw["lane_segments"].values()))
    del first["left_lane_boundary"]
    sample_copy.map_json.write_text(json.dumps(raw))
    with pytest.raises(ScenarioError, match="malformed AV2 map.*left_lane_boundary") as exc:
        load_scenario(sample_copy.folder)
    assert sample_copy.map_json.name in str(exc.value)


def test_no_av_track(sample_copy):
    df = pd.read_parquet(sample_copy.parquet)
    df[df.track_id != EGO_TRACK_ID].to_parquet(sample_copy.parquet)
    with pytest.raises(ScenarioError, match="no 'AV' \\(ego\\) track") as exc:
        load_scenario(sample_copy.folder)
    assert sample_copy.parquet.name in str(exc.value)


def test_nan_positions(sample_copy):
    df = pd.read_parquet(sample_copy.parquet)
    df.loc[df.index[:3], "position_x"] = np.nan
    df.to_parquet(sample_copy.parquet)
    with pytest.raises(ScenarioError, match="3 valid track states have NaN/inf positions") as exc:
        load_scenario(sample_copy.folder)
    assert sample_copy.parquet.name in str(exc.value)


def test_missing_column(sample_copy):
    pd.read_parquet(sample_copy.parquet).drop(columns=["heading"]).to_parquet(sample_copy.parquet)
    with pytest.raises(ScenarioError, match="lacks AV2 columns \\['heading'\\]") as exc:
        load_scenario(sample_copy.folder)
    assert sample_copy.parquet.name in str(exc.value)


def test_unknown_object_type(sample_copy):
    df = pd.read_parquet(sample_copy.parquet)
    df.loc[df.track_id == df.track_id.iloc[0], "object_type"] = "spaceship"
    df.to_parquet(sample_copy.parquet)
    with pytest.raises(ScenarioError, match="unknown AV2 object type 'spaceship'") as exc:
        load_scenario(sample_copy.folder)
    assert sample_copy.parquet.name in str(exc.value)


def test_unknown_kind(sample_copy):
    with pytest.raises(ScenarioError, match="unknown scenario kind 'motorway'") as exc:
        load_scenario(sample_copy.folder, kind="motorway")
    assert sample_copy.folder.name in str(exc.value)
