"""Argoverse 2 boundary: one scenario folder -> a typed :class:`~mind.data.scenario.Scenario`.

An AV2 motion-forecasting scenario folder ``<scenario_id>/`` holds

* ``scenario_<id>.parquet``: one row per (track, timestep) in the AV2 schema;
* ``log_map_archive_<id>.json``: the local vector map.

The map is read with the official :meth:`av2.map.map_api.ArgoverseStaticMap.from_json` (lane
centerlines come from the JSON ``"centerline"`` key, which the static-map object does not keep;
a map without it falls back to av2's midpoint-line centerline). Tracks are read straight from the
parquet columns with pyarrow and scattered into ``[A, T]`` arrays in one vectorised pass; the
result equals what :func:`av2.datasets.motion_forecasting.scenario_serialization.
load_argoverse_scenario_parquet` gives (checked in ``tests/data/test_av2.py``), in the same track
order (track ids sorted as strings, as av2's ``groupby`` orders them).

Every problem with the files raises one :class:`FileNotFoundError` or
:class:`~mind.data.scenario.ScenarioError` whose message names the file and the problem; the
low-level exception is chained as the cause. Without a given kind, the scenario kind is derived
from the map around the ego path (:func:`mind.data.scenario_kind.scenario_kind`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass, replace
from fnmatch import fnmatch
from pathlib import Path
from typing import Final

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from av2.map.map_api import ArgoverseStaticMap

from mind.data.scenario import Crosswalks, LaneGraph, Polylines, Scenario, ScenarioError, ScenarioMap, Tracks
from mind.data.scenario_kind import scenario_kind
from mind.types import EGO_TRACK_ID, NUM_OBSERVED_STEPS, LaneType, ObjectType, ScenarioKind

logger = logging.getLogger(__name__)

SCENARIO_FILE_PATTERN: Final[str] = "scenario_{}.parquet"
MAP_FILE_PATTERN: Final[str] = "log_map_archive_{}.json"

# parquet columns the loader needs (AV2 schema)
_REQUIRED_COLUMNS: Final[tuple[str, ...]] = (
    "observed",
    "track_id",
    "object_type",
    "object_category",
    "timestep",
    "position_x",
    "position_y",
    "heading",
    "velocity_x",
    "velocity_y",
    "scenario_id",
    "start_timestamp",
    "end_timestamp",
    "num_timestamps",
    "focal_track_id",
    "city",
)
_LANE_TYPE_CODES: Final[dict[str, int]] = {t.name: int(t) for t in LaneType}


@dataclass(frozen=True)
class ScenarioFiles:
    """The two files of one AV2 scenario folder.

    Attributes:
        folder: the scenario folder.
        scenario_id: folder name (the AV2 scenario uuid).
        parquet: ``scenario_<id>.parquet``.
        map_json: ``log_map_archive_<id>.json``.
    """

    folder: Path
    scenario_id: str
    parquet: Path
    map_json: Path

    @staticmethod
    def of(scenario_dir: Path | str) -> ScenarioFiles:
        """Locate the files of ``scenario_dir`` (named after the folder; a single
        ``scenario_*.parquet`` / ``log_map_archive_*.json`` is accepted when the folder is renamed).

        Raises:
            FileNotFoundError: the folder or one of its two files is missing.
        """
        folder = Path(scenario_dir)
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: AV2 scenario folder not found")
        sid = folder.name
        parquet = folder / SCENARIO_FILE_PATTERN.format(sid)
        map_json = folder / MAP_FILE_PATTERN.format(sid)
        if not parquet.is_file():
            parquet = _single_match(folder, "scenario_*.parquet", parquet)
            sid = parquet.stem.removeprefix("scenario_")
            map_json = folder / MAP_FILE_PATTERN.format(sid)
        if not map_json.is_file():
            map_json = _single_match(folder, "log_map_archive_*.json", map_json)
        return ScenarioFiles(folder=folder, scenario_id=sid, parquet=parquet, map_json=map_json)


def _single_match(folder: Path, pattern: str, expected: Path) -> Path:
    matches = sorted(folder.glob(pattern))
    if len(matches) != 1:
        what = "no" if not matches else f"{len(matches)}"
        raise FileNotFoundError(f"{expected}: file not found ({what} files match {pattern!r} in {folder})")
    return matches[0]


def scenario_source_identity(scenario_dir: Path | str) -> str:
    """Identity of the source files of one AV2 scenario folder, for cache keys.

    A 16-hex-digit hash of ``(name, size in bytes, mtime in ns)`` of every ``scenario_*.parquet``
    and ``log_map_archive_*.json`` file in the folder (one ``scandir``, no file is opened). A file
    that is rewritten, truncated, added or removed changes the identity; a missing folder has the
    identity of an empty one.
    """
    folder = Path(scenario_dir)
    stats: list[tuple[str, int, int]] = []
    try:
        with os.scandir(folder) as children:
            for child in children:
                if fnmatch(child.name, SCENARIO_FILE_PATTERN.format("*")) or fnmatch(
                    child.name, MAP_FILE_PATTERN.format("*")
                ):
                    st = child.stat()
                    stats.append((child.name, int(st.st_size), int(st.st_mtime_ns)))
    except (FileNotFoundError, NotADirectoryError):
        pass
    text = json.dumps(sorted(stats), separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------------------
# tracks
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _TrackTable:
    scenario_id: str
    city: str
    focal_track_id: str
    timestamps_ns: np.ndarray
    tracks: Tracks
    num_observed_steps: int


def _read_tracks(path: Path) -> _TrackTable:
    """Read an AV2 scenario parquet into dense ``[A, T]`` arrays (vectorised scatter)."""
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as err:
        raise ScenarioError(f"{path}: cannot read scenario parquet ({type(err).__name__}: {err})") from err
    missing = [c for c in _REQUIRED_COLUMNS if c not in table.column_names]
    if missing:
        raise ScenarioError(f"{path}: scenario parquet lacks AV2 columns {missing}")
    if table.num_rows == 0:
        raise ScenarioError(f"{path}: scenario parquet has no rows")

    def col(name: str, dtype) -> np.ndarray:
        try:
            return table.column(name).to_numpy(zero_copy_only=False).astype(dtype, copy=False)
        except (pa.ArrowException, ValueError, TypeError) as err:
            raise ScenarioError(f"{path}: column {name!r} cannot be read as {dtype} ({err})") from err

    track_id = col("track_id", str)
    timestep = col("timestep", np.int64)
    num_steps = int(table.column("num_timestamps")[0].as_py())
    if num_steps < 1:
        raise ScenarioError(f"{path}: num_timestamps={num_steps} must be positive")
    if timestep.min() < 0 or timestep.max() >= num_steps:
        raise ScenarioError(
            f"{path}: timestep values span [{timestep.min()}, {timestep.max()}], outside [0, {num_steps})"
        )
    ids, first_row, agent = np.unique(track_id, return_index=True, return_inverse=True)
    num_agents = len(ids)
    flat = agent * num_steps + timestep
    if len(np.unique(flat)) != len(flat):
        raise ScenarioError(f"{path}: some track has two rows for the same timestep")

    def scatter(values: np.ndarray, fill: float) -> np.ndarray:
        out = np.full(num_agents * num_steps, fill, dtype=values.dtype)
        out[flat] = values
        return out.reshape(num_agents, num_steps)

    nan = np.nan
    positions = np.stack(
        [scatter(col("position_x", np.float64), nan), scatter(col("position_y", np.float64), nan)], axis=-1
    )
    velocities = np.stack(
        [scatter(col("velocity_x", np.float64), nan), scatter(col("velocity_y", np.float64), nan)], axis=-1
    )
    headings = scatter(col("heading", np.float64), nan)
    valid = scatter(np.ones(len(flat), dtype=bool), False)

    type_names = col("object_type", str)[first_row]
    names, name_inv = np.unique(type_names, return_inverse=True)
    try:
        codes = np.array([int(ObjectType.from_av2_name(str(n))) for n in names], dtype=np.int64)
    except ValueError as err:
        raise ScenarioError(f"{path}: {err}") from err
    object_types = codes[name_inv]
    categories = col("object_category", np.int64)[first_row]
    if categories.min() < 0 or categories.max() > 3:
        raise ScenarioError(f"{path}: object_category values outside the AV2 TrackCategory range [0, 3]")

    observed = col("observed", bool)
    num_observed = int(timestep[observed].max()) + 1 if observed.any() else min(NUM_OBSERVED_STEPS, num_steps)

    start = float(table.column("start_timestamp")[0].as_py())
    end = float(table.column("end_timestamp")[0].as_py())
    timestamps = np.round(np.linspace(start, end, num=num_steps)).astype(np.int64)

    tracks = Tracks(
        track_ids=ids.astype(object),
        object_types=object_types,
        categories=categories,
        positions=positions,
        headings=headings,
        velocities=velocities,
        valid=valid,
    )
    return _TrackTable(
        scenario_id=str(table.column("scenario_id")[0].as_py()),
        city=str(table.column("city")[0].as_py()),
        focal_track_id=str(table.column("focal_track_id")[0].as_py()),
        timestamps_ns=timestamps,
        tracks=tracks,
        num_observed_steps=num_observed,
    )


# ------------------------------------------------------------------------------------------------
# map
# ------------------------------------------------------------------------------------------------


def _xy(xyz: np.ndarray) -> np.ndarray:
    return np.asarray(xyz, dtype=np.float64)[:, :2]


def _read_map(path: Path) -> ScenarioMap:
    """Read an AV2 map JSON (through ``ArgoverseStaticMap.from_json``) into a :class:`ScenarioMap`."""
    try:
        raw = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{path}: map JSON is not valid JSON ({err})") from err
    if not isinstance(raw, dict) or "lane_segments" not in raw or "drivable_areas" not in raw:
        raise ScenarioError(f"{path}: map JSON lacks the AV2 'lane_segments'/'drivable_areas' sections")
    try:
        static_map = ArgoverseStaticMap.from_json(path)
        segments = list(static_map.vector_lane_segments.values())
        lane_ids = np.array([s.id for s in segments], dtype=np.int64)
        raw_lanes = {int(ls["id"]): ls for ls in raw["lane_segments"].values()}
        centerlines = [
            np.array([[p["x"], p["y"]] for p in raw_lanes[int(s.id)]["centerline"]], dtype=np.float64)
            if "centerline" in raw_lanes[int(s.id)]
            else _xy(static_map.get_lane_segment_centerline(s.id))
            for s in segments
        ]
        left = [_xy(s.left_lane_boundary.xyz) for s in segments]
        right = [_xy(s.right_lane_boundary.xyz) for s in segments]
        is_intersection = np.array([bool(s.is_intersection) for s in segments], dtype=bool)
        lane_types = np.array([_LANE_TYPE_CODES[s.lane_type.value] for s in segments], dtype=np.int64)
        left_marks = np.array([s.left_mark_type.value for s in segments], dtype=object)
        right_marks = np.array([s.right_mark_type.value for s in segments], dtype=object)
        left_nb = np.array(
            [-1 if s.left_neighbor_id is None else s.left_neighbor_id for s in segments], np.int64
        )
        right_nb = np.array(
            [-1 if s.right_neighbor_id is None else s.right_neighbor_id for s in segments], np.int64
        )
        succ_counts = np.array([len(s.successors) for s in segments], dtype=np.int64)
        succ_ids = np.array([i for s in segments for i in s.successors], dtype=np.int64)
        pred_counts = np.array([len(s.predecessors) for s in segments], dtype=np.int64)
        pred_ids = np.array([i for s in segments for i in s.predecessors], dtype=np.int64)
        crossings = list(static_map.vector_pedestrian_crossings.values())
        cw_ids = np.array([c.id for c in crossings], dtype=np.int64)
        edge1 = np.array([_xy(c.edge1.xyz) for c in crossings], dtype=np.float64).reshape(-1, 2, 2)
        edge2 = np.array([_xy(c.edge2.xyz) for c in crossings], dtype=np.float64).reshape(-1, 2, 2)
        areas = [_xy(a.xyz) for a in static_map.vector_drivable_areas.values()]
    except (KeyError, ValueError, TypeError, AttributeError, IndexError) as err:
        raise ScenarioError(f"{path}: malformed AV2 map ({type(err).__name__}: {err})") from err
    if len(np.unique(lane_ids)) != len(lane_ids):
        raise ScenarioError(f"{path}: duplicate lane segment ids")

    lanes_stub = LaneGraph(
        lane_ids=lane_ids,
        centerlines=Polylines.from_list(centerlines),
        left_boundaries=Polylines.from_list(left),
        right_boundaries=Polylines.from_list(right),
        is_intersection=is_intersection,
        lane_types=lane_types,
        successors=np.zeros((0, 2), np.int64),
        predecessors=np.zeros((0, 2), np.int64),
        left_neighbors=left_nb,
        right_neighbors=right_nb,
        left_mark_types=left_marks,
        right_mark_types=right_marks,
    )
    num_lanes = len(lane_ids)

    def edges(counts: np.ndarray, targets: np.ndarray) -> np.ndarray:
        src = np.repeat(np.arange(num_lanes, dtype=np.int64), counts)
        dst = lanes_stub.index_of(targets)
        keep = dst >= 0  # ids outside this local map are dropped
        return np.stack([src[keep], dst[keep]], axis=-1).reshape(-1, 2)

    def neighbours(ids: np.ndarray) -> np.ndarray:
        idx = lanes_stub.index_of(np.where(ids >= 0, ids, np.iinfo(np.int64).min))
        return np.where(ids >= 0, idx, -1).astype(np.int64)

    lanes = replace(
        lanes_stub,
        successors=edges(succ_counts, succ_ids),
        predecessors=edges(pred_counts, pred_ids),
        left_neighbors=neighbours(left_nb),
        right_neighbors=neighbours(right_nb),
    )
    return ScenarioMap(
        lanes=lanes,
        crosswalks=Crosswalks(ids=cw_ids, edge1=edge1, edge2=edge2),
        drivable_areas=Polylines.from_list(areas),
    )


def load_map(map_json: Path | str) -> ScenarioMap:
    """Read one AV2 ``log_map_archive_*.json`` into a :class:`ScenarioMap` (the map reader of
    :func:`load_scenario`, for a map without its scenario, e.g. to populate it with synthetic traffic).

    Raises:
        FileNotFoundError: the file does not exist.
        ScenarioError: the file is not a valid AV2 map.
    """
    path = Path(map_json)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: AV2 map JSON not found")
    return _read_map(path)


# ------------------------------------------------------------------------------------------------
# entry point
# ------------------------------------------------------------------------------------------------


def load_scenario(scenario_dir: Path | str, kind: ScenarioKind | str | None = None) -> Scenario:
    """Load one AV2 scenario folder into a validated :class:`Scenario`.

    Args:
        scenario_dir: folder holding ``scenario_<id>.parquet`` and ``log_map_archive_<id>.json``.
        kind: scenario family; ``None`` derives it with :func:`scenario_kind`.
    Returns:
        Scenario with tracks ``[A, T]`` (``T`` = ``num_timestamps``, 110 for train/val), the lane
        graph, crosswalks and drivable areas, ``ego_index`` at track ``"AV"`` and ``focal_index`` at
        the focal track.
    Raises:
        FileNotFoundError: the folder, the parquet or the map JSON is missing.
        ScenarioError: a file cannot be read or violates the AV2 schema, the scenario has no
            ``"AV"`` track or focal track, a valid state is NaN, or ``kind`` is unknown.
    """
    files = ScenarioFiles.of(scenario_dir)
    if kind is not None:
        try:
            kind = ScenarioKind.parse(kind)
        except ValueError as err:
            raise ScenarioError(f"{files.folder}: {err}") from err
    table = _read_tracks(files.parquet)
    scenario_map = _read_map(files.map_json)
    ids = table.tracks.track_ids
    ego = np.flatnonzero(ids == EGO_TRACK_ID)
    if len(ego) != 1:
        raise ScenarioError(f"{files.parquet}: no '{EGO_TRACK_ID}' (ego) track among {len(ids)} tracks")
    focal = np.flatnonzero(ids == table.focal_track_id)
    if len(focal) != 1:
        raise ScenarioError(f"{files.parquet}: focal track {table.focal_track_id!r} has no rows")
    scenario = Scenario(
        scenario_id=table.scenario_id,
        city=table.city,
        kind=kind or ScenarioKind.STREET,
        timestamps_ns=table.timestamps_ns,
        tracks=table.tracks,
        map=scenario_map,
        ego_index=int(ego[0]),
        focal_index=int(focal[0]),
        num_observed_steps=table.num_observed_steps,
    ).validate(source=str(files.parquet))
    if kind is None:
        scenario = scenario.replace(kind=scenario_kind(scenario))
    logger.debug(
        "loaded %s: %d tracks, %d lanes, kind=%s",
        files.folder,
        scenario.tracks.num_agents,
        scenario.map.lanes.num_lanes,
        scenario.kind.value,
    )
    return scenario
