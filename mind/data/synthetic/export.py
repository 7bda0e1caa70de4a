"""Write a :class:`~mind.data.scenario.Scenario` as an Argoverse 2 motion-forecasting folder.

``out_dir/<scenario_id>/scenario_<scenario_id>.parquet`` has the AV2 columns, order and dtypes
(one row per valid track state, tracks in scenario order, ``observed`` true for the first
``num_observed_steps`` steps); ``log_map_archive_<scenario_id>.json`` has the AV2 map keys
(``drivable_areas``, ``lane_segments`` with ``centerline``, ``pedestrian_crossings``; points as
``{"x", "y", "z"}`` with ``z = 0``). Both files are written to a temporary name and moved into
place with :func:`os.replace`, so a reader never sees a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mind.data.scenario import Polylines, Scenario
from mind.types import LaneType, ObjectType

_SCHEMA = pa.schema([
    ("observed", pa.bool_()),
    ("track_id", pa.string()),
    ("object_type", pa.string()),
    ("object_category", pa.int64()),
    ("timestep", pa.int64()),
    ("position_x", pa.float64()),
    ("position_y", pa.float64()),
    ("heading", pa.float64()),
    ("velocity_x", pa.float64()),
    ("velocity_y", pa.float64()),
    ("scenario_id", pa.string()),
    ("start_timestamp", pa.float64()),
    ("end_timestamp", pa.float64()),
    ("num_timestamps", pa.int64()),
    ("focal_track_id", pa.string()),
    ("city", pa.string()),
])


def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp creates 0600 files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _track_table(sc: Scenario) -> pa.Table:
    t = sc.tracks
    a_idx, t_idx = np.nonzero(t.valid)  # row-major: track after track, steps ascending
    n = len(a_idx)
    type_names = np.array([ObjectType(int(v)).av2_name for v in t.object_types], dtype=object)
    ts = sc.timestamps_ns
    cols = {
        "observed": t_idx < sc.num_observed_steps,
        "track_id": np.asarray(t.track_ids, dtype=object)[a_idx],
        "object_type": type_names[a_idx],
        "object_category": np.asarray(t.categories, np.int64)[a_idx],
        "timestep": t_idx.astype(np.int64),
        "position_x": t.positions[a_idx, t_idx, 0],
        "position_y": t.positions[a_idx, t_idx, 1],
        "heading": t.headings[a_idx, t_idx],
        "velocity_x": t.velocities[a_idx, t_idx, 0],
        "velocity_y": t.velocities[a_idx, t_idx, 1],
        "scenario_id": np.full(n, sc.scenario_id, dtype=object),
        "start_timestamp": np.full(n, float(ts[0])),
        "end_timestamp": np.full(n, float(ts[-1])),
        "num_timestamps": np.full(n, len(ts), np.int64),
        "focal_track_id": np.full(n, str(t.track_ids[sc.focal_index]), dtype=object),
        "city": np.full(n, sc.city, dtype=object),
    }
    return pa.Table.from_arrays([pa.array(cols[f.name], type=f.type) for f in _SCHEMA], schema=_SCHEMA)


def _points(p: np.ndarray) -> list[dict[str, float]]:
    return [{"x": float(x), "y": float(y), "z": 0.0} for x, y in p]


def _lines(poly: Polylines) -> list[list[dict[str, float]]]:
    return [_points(poly[i]) for i in range(len(poly))]


def _map_json(sc: Scenario) -> dict:
    ln = sc.map.lanes
    ids = [int(i) for i in ln.lane_ids]
    succ: list[list[int]] = [[] for _ in ids]
    for a, b in ln.successors:
        succ[int(a)].append(ids[int(b)])
    pred: list[list[int]] = [[] for _ in ids]
    for a, b in ln.predecessors:
        pred[int(a)].append(ids[int(b)])
    centers, lefts, rights = _lines(ln.centerlines), _lines(ln.left_boundaries), _lines(ln.right_boundaries)
    lane_type = {int(t): t.name for t in LaneType}
    segments = {}
    for i, lid in enumerate(ids):
        segments[str(lid)] = {
            "centerline": centers[i],
            "id": lid,
            "is_intersection": bool(ln.is_intersection[i]),
            "lane_type": lane_type[int(ln.lane_types[i])],
            "left_lane_boundary": lefts[i],
            "left_lane_mark_type": str(ln.left_mark_types[i]),
            "left_neighbor_id": ids[int(ln.left_neighbors[i])] if ln.left_neighbors[i] >= 0 else None,
            "predecessors": pred[i],
            "right_lane_boundary": rights[i],
            "right_lane_mark_type": str(ln.right_mark_types[i]),
            "right_neighbor_id": ids[int(ln.right_neighbors[i])] if ln.right_neighbors[i] >= 0 else None,
            "successors": succ[i],
        }
    area_base = 900_000
    areas = {
        str(area_base + k): {"area_boundary": _points(sc.map.drivable_areas[k]), "id": area_base + k}
        for k in range(len(sc.map.drivable_areas))
    }
    cw = sc.map.crosswalks
    crossings = {
        str(int(cw.ids[k])): {"edge1": _points(cw.edge1[k]), "edge2": _points(cw.edge2[k]), "id": int(cw.ids[k])}
        for k in range(len(cw.ids))
    }
    return {"drivable_areas": areas, "lane_segments": segments, "pedestrian_crossings": crossings}


def export_av2(scenario: Scenario, out_dir: Path | str) -> Path:
    """Write ``scenario`` as an AV2 folder under ``out_dir``; returns ``out_dir/<scenario_id>``.

    The files load with ``av2``'s ``load_argoverse_scenario_parquet`` and
    ``ArgoverseStaticMap.from_json`` (and :func:`mind.data.av2.load_scenario`).
    """
    folder = Path(out_dir) / scenario.scenario_id
    folder.mkdir(parents=True, exist_ok=True)
    table = _track_table(scenario.validate())
    _atomic_write(folder / f"scenario_{scenario.scenario_id}.parquet", lambda p: pq.write_table(table, p))
    text = json.dumps(_map_json(scenario))
    _atomic_write(folder / f"log_map_archive_{scenario.scenario_id}.json", lambda p: p.write_text(text))
    return folder
