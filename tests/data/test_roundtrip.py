"""generate -> export_av2 -> official av2 readers (and mind.data.av2) -> the same scenario; the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from av2.datasets.motion_forecasting.scenario_serialization import load_argoverse_scenario_parquet
from av2.map.map_api import ArgoverseStaticMap

from mind.data.synthetic import export_av2, generate_scenario
from mind.types import NUM_OBSERVED_STEPS, LaneType, ObjectType, TrackCategory

REPO = Path(__file__).resolve().parents[2]
KINDS = ("intersection", "street", "highway")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("av2_export")
    return {k: (sc, export_av2(sc, out)) for k in KINDS for sc in [generate_scenario(k, 7)]}


def _files(sc, folder: Path) -> tuple[Path, Path]:
    return folder / f"scenario_{sc.scenario_id}.parquet", folder / f"log_map_archive_{sc.scenario_id}.json"


def _edge_set(edges: np.ndarray, ids: np.ndarray) -> set[tuple[int, int]]:
    return {(int(ids[a]), int(ids[b])) for a, b in edges}


@pytest.mark.parametrize("kind", KINDS)
def test_official_av2_readers_read_back_the_scenario(exported, kind):
    sc, folder = exported[kind]
    assert folder.name == sc.scenario_id
    pq_path, map_path = _files(sc, folder)
    assert sorted(p.name for p in folder.iterdir()) == sorted([pq_path.name, map_path.name])  # no temp files
    av = load_argoverse_scenario_parquet(pq_path)
    t = sc.tracks
    assert av.scenario_id == sc.scenario_id and av.city_name == "synthetic"
    assert av.focal_track_id == t.track_ids[sc.focal_index]
    np.testing.assert_array_equal(np.asarray(av.timestamps_ns), sc.timestamps_ns.astype(np.float64))
    assert [tr.track_id for tr in av.tracks] == list(t.track_ids)
    for a, tr in enumerate(av.tracks):
        assert tr.object_type.value == ObjectType(int(t.object_types[a])).av2_name
        assert tr.category.value == int(t.categories[a])
        steps = np.array([st.timestep for st in tr.object_states])
        np.testing.assert_array_equal(steps, np.flatnonzero(t.valid[a]))
        pos = np.array([st.position for st in tr.object_states])
        vel = np.array([st.velocity for st in tr.object_states])
        np.testing.assert_allclose(pos, t.positions[a, steps], atol=1e-6, rtol=0)
        np.testing.assert_allclose(vel, t.velocities[a, steps], atol=1e-6, rtol=0)
        np.testing.assert_allclose([st.heading for st in tr.object_states], t.headings[a, steps], atol=1e-9)
        assert [st.observed for st in tr.object_states] == list(steps < NUM_OBSERVED_STEPS)
    assert av.tracks[sc.ego_index].category.value == TrackCategory.UNSCORED_TRACK

    m = ArgoverseStaticMap.from_json(map_path)
    ln = sc.map.lanes
    assert list(m.vector_lane_segments) == [int(i) for i in ln.lane_ids]
    succ = _edge_set(ln.successors, ln.lane_ids)
    pred = _edge_set(ln.predecessors, ln.lane_ids)
    for i, lid in enumerate(ln.lane_ids):
        seg = m.vector_lane_segments[int(lid)]
        np.testing.assert_allclose(seg.left_lane_boundary.xyz[:, :2], ln.left_boundaries[i], atol=1e-6)
        np.testing.assert_allclose(seg.right_lane_boundary.xyz[:, :2], ln.right_boundaries[i], atol=1e-6)
        assert seg.is_intersection == bool(ln.is_intersection[i])
        assert seg.lane_type.value == LaneType(int(ln.lane_types[i])).name
        assert seg.left_mark_type.value == ln.left_mark_types[i]
        assert seg.right_mark_type.value == ln.right_mark_types[i]
        assert {(int(lid), s) for s in seg.successors} == {e for e in succ if e[0] == lid}
        assert {(int(lid), p) for p in seg.predecessors} == {e for e in pred if e[0] == lid}
        nb = ln.left_neighbors[i]
        assert seg.left_neighbor_id == (int(ln.lane_ids[nb]) if nb >= 0 else None)
    raw = json.loads(map_path.read_text())
    for i, lid in enumerate(ln.lane_ids):
        cl = np.array([[p["x"], p["y"]] for p in raw["lane_segments"][str(lid)]["centerline"]])
        np.testing.assert_allclose(cl, ln.centerlines[i], atol=1e-6)
    cws = list(m.vector_pedestrian_crossings.values())
    assert len(cws) == len(sc.map.crosswalks.ids)
    for c, e1, e2 in zip(cws, sc.map.crosswalks.edge1, sc.map.crosswalks.edge2):
        np.testing.assert_allclose(c.edge1.xyz[:, :2], e1, atol=1e-6)
        np.testing.assert_allclose(c.edge2.xyz[:, :2], e2, atol=1e-6)
    areas = list(m.vector_drivable_areas.values())
    assert len(areas) == len(sc.map.drivable_areas) >= 1
    for area, ours in zip(areas, sc.map.drivable_areas.to_list()):  # av2 closes the ring on reading
        np.testing.assert_allclose(area.xyz[:-1, :2], ours, atol=1e-6)
        np.testing.assert_allclose(area.xyz[-1], area.xyz[0])


def test_files_follow_the_real_av2_schema(exported, av2_samples_dir):
    real = next(p for p in sorted(av2_samples_dir.iterdir()) if p.is_dir())
    real_pq = next(real.glob("scenario_*.parquet"))
    real_map = json.loads(next(real.glob("log_map_archive_*.json")).read_text())
    sc, folder = exported["intersection"]
    pq_path, map_path = _files(sc, folder)
    ours, theirs = pq.read_schema(pq_path), pq.read_schema(real_pq)
    assert ours.names == theirs.names
    assert [str(f.type) for f in ours] == [str(f.type) for f in theirs]
    mine = json.loads(map_path.read_text())
    assert list(mine) == list(real_map)
    for section in ("lane_segments", "pedestrian_crossings", "drivable_areas"):
        assert set(next(iter(mine[section].values()))) == set(next(iter(real_map[section].values())))
    assert set(mine["lane_segments"][next(iter(mine["lane_segments"]))]["centerline"][0]) == {"x", "y", "z"}


@pytest.mark.parametrize("kind", KINDS)
def test_project_loader_reads_back_the_same_scenario(exported, kind):
    av2_loader = pytest.importorskip("mind.data.av2")
    sc, folder = exported[kind]
    back = av2_loader.load_scenario(folder)
    t, b = sc.tracks, back.tracks
    assert back.scenario_id == sc.scenario_id and back.city == sc.city
    assert back.ego_index == sc.ego_index and back.focal_index == sc.focal_index
    assert back.num_observed_steps == sc.num_observed_steps
    np.testing.assert_array_equal(back.timestamps_ns, sc.timestamps_ns)
    np.testing.assert_array_equal(b.track_ids, t.track_ids)
    np.testing.assert_array_equal(b.object_types, t.object_types)
    np.testing.assert_array_equal(b.categories, t.categories)
    np.testing.assert_array_equal(b.valid, t.valid)
    np.testing.assert_allclose(b.positions[t.valid], t.positions[t.valid], atol=1e-6, rtol=0)
    np.testing.assert_allclose(b.velocities[t.valid], t.velocities[t.valid], atol=1e-6, rtol=0)
    np.testing.assert_allclose(np.angle(np.exp(1j * (b.headings - t.headings)))[t.valid], 0.0, atol=1e-9)
    lo, lb = sc.map.lanes, back.map.lanes
    np.testing.assert_array_equal(lb.lane_ids, lo.lane_ids)
    for f in ("centerlines", "left_boundaries", "right_boundaries"):
        np.testing.assert_array_equal(getattr(lb, f).offsets, getattr(lo, f).offsets)
        np.testing.assert_allclose(getattr(lb, f).points, getattr(lo, f).points, atol=1e-6, rtol=0)
    for f in ("is_intersection", "lane_types", "left_neighbors", "right_neighbors"):
        np.testing.assert_array_equal(getattr(lb, f), getattr(lo, f))
    assert list(lb.left_mark_types) == list(lo.left_mark_types)
    assert list(lb.right_mark_types) == list(lo.right_mark_types)
    assert _edge_set(lb.successors, lb.lane_ids) == _edge_set(lo.successors, lo.lane_ids)
    assert _edge_set(lb.predecessors, lb.lane_ids) == _edge_set(lo.predecessors, lo.lane_ids)
    np.testing.assert_allclose(back.map.crosswalks.edge1, sc.map.crosswalks.edge1, atol=1e-6)
    np.testing.assert_allclose(back.map.crosswalks.edge2, sc.map.crosswalks.edge2, atol=1e-6)


def test_export_overwrites_atomically(exported, tmp_path):
    sc, _ = exported["street"]
    first = export_av2(sc, tmp_path)
    before = (first / f"scenario_{sc.scenario_id}.parquet").read_bytes()
    again = export_av2(sc, tmp_path)
    assert again == first and (first / f"scenario_{sc.scenario_id}.parquet").read_bytes() == before
    assert sorted(p.name for p in first.iterdir()) == sorted(p.name for p in _files(sc, first))


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mind.data.generate", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=120)


def test_cli_writes_scene_folders(tmp_path):
    out = tmp_path / "gen"
    res = _cli("kind=intersection", "num_scenes=3", "seed=4", f"out_dir={out}")
    assert res.returncode == 0, res.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == [f"synthetic-intersection-{s:06d}" for s in (4, 5, 6)]
    for name in names:
        assert sorted(p.name for p in (out / name).iterdir()) == [
            f"log_map_archive_{name}.json", f"scenario_{name}.parquet"]
    av = load_argoverse_scenario_parquet(out / names[0] / f"scenario_{names[0]}.parquet")
    ref = generate_scenario("intersection", 4)
    assert [tr.track_id for tr in av.tracks] == list(ref.tracks.track_ids)


def test_cli_config_composes_and_rejects_an_unknown_kind(tmp_path):
    from hydra import compose, initialize_config_dir

    from mind.data.generate import CONFIG_DIR, run

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(config_name="generate", overrides=["kind=roundabout", f"out_dir={tmp_path / 'x'}"])
        with pytest.raises(ValueError, match="unknown scenario kind 'roundabout'.*intersection"):
            run(cfg)
        cfg = compose(config_name="generate", overrides=["num_scenes=1", "synthetic.cyclist_prob=2.0"])
        with pytest.raises(ValueError, match="cyclist_prob"):
            run(cfg)
    assert not (tmp_path / "x").exists()
