"""Typed scenario model: the one in-memory form every data source converts into.

A :class:`Scenario` holds numpy arrays only. Shapes use ``A`` agents, ``T`` time steps
(110 for AV2: 50 observed + 60 future at 10 Hz), ``L`` lane segments, ``C`` crosswalks.
Coordinates are metres in the map (city) frame; headings are radians, velocities m/s.
Missing observations are marked by ``valid == False`` (their values are undefined, never
meaningful zeros).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from mind.types import EGO_TRACK_ID, ScenarioKind


class ScenarioError(ValueError):
    """A scenario (file or in-memory object) is malformed. The message names the source."""


@dataclass(frozen=True)
class Polylines:
    """A ragged set of 2-D polylines stored flat.

    Attributes:
        points: float64 ``[P, 2]`` all vertices, polyline after polyline.
        offsets: int64 ``[N + 1]``; polyline ``i`` is ``points[offsets[i]:offsets[i+1]]``.
    """

    points: np.ndarray
    offsets: np.ndarray

    @staticmethod
    def from_list(lines: list[np.ndarray]) -> Polylines:
        lens = np.array([len(line) for line in lines], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
        points = (
            np.concatenate([np.asarray(line, dtype=np.float64)[:, :2] for line in lines])
            if lines
            else np.zeros((0, 2))
        )
        return Polylines(points=points, offsets=offsets)

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def __getitem__(self, i: int) -> np.ndarray:
        return self.points[self.offsets[i] : self.offsets[i + 1]]

    @property
    def lengths(self) -> np.ndarray:
        """Number of vertices per polyline, int64 ``[N]``."""
        return np.diff(self.offsets)

    def to_list(self) -> list[np.ndarray]:
        return [self[i] for i in range(len(self))]

    def segments(self) -> np.ndarray:
        """float64 ``[S, 2, 2]`` consecutive-vertex segments of every polyline (none across polylines)."""
        if len(self.points) < 2:
            return np.zeros((0, 2, 2))
        keep = np.ones(len(self.points) - 1, dtype=bool)
        keep[self.offsets[1:-1] - 1] = False
        return np.stack([self.points[:-1][keep], self.points[1:][keep]], axis=1)

    def transform(self, rot: np.ndarray, trans: np.ndarray) -> Polylines:
        """Apply ``p -> p @ rot.T + trans``."""
        return Polylines(points=self.points @ rot.T + trans, offsets=self.offsets)

    def resample(self, num_points: int) -> np.ndarray:
        """Resample every polyline to ``num_points`` vertices equally spaced by arc length.

        Vectorised over all polylines. Returns float64 ``[N, num_points, 2]``.
        """
        n = len(self)
        if n == 0:
            return np.zeros((0, num_points, 2))
        seg = np.diff(self.points, axis=0)
        seg_len = np.linalg.norm(seg, axis=-1)
        # zero out segments that cross polyline boundaries
        starts = self.offsets[:-1]
        ends = self.offsets[1:] - 1
        within = np.ones(len(seg_len), dtype=bool)
        within[ends[:-1]] = False  # segment from last point of line i to first of line i+1
        seg_len = np.where(within, seg_len, 0.0)
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])  # [P]
        base = cum[starts]
        total = cum[ends] - base  # [N]
        u = np.linspace(0.0, 1.0, num_points)
        target = base[:, None] + total[:, None] * u[None, :]  # [N, M]
        # index of the segment containing each target, restricted to the polyline
        idx = np.searchsorted(cum, target, side="right") - 1
        idx = np.clip(idx, starts[:, None], np.maximum(ends[:, None] - 1, starts[:, None]))
        single = (ends == starts)[:, None]
        seg_l = cum[idx + 1] - cum[idx]
        frac = np.where(seg_l > 1e-12, (target - cum[idx]) / np.maximum(seg_l, 1e-12), 0.0)
        frac = np.clip(frac, 0.0, 1.0)
        nxt = np.where(single, idx, idx + 1)
        p = self.points[idx] * (1 - frac[..., None]) + self.points[nxt] * frac[..., None]
        return p


@dataclass(frozen=True)
class Tracks:
    """Agent tracks over the whole scenario.

    Attributes:
        track_ids: str ``[A]`` (numpy object/unicode array); ego is ``"AV"``.
        object_types: int64 ``[A]`` :class:`mind.types.ObjectType` values.
        categories: int64 ``[A]`` :class:`mind.types.TrackCategory` values.
        positions: float64 ``[A, T, 2]`` metres, map frame.
        headings: float64 ``[A, T]`` radians.
        velocities: float64 ``[A, T, 2]`` m/s, map frame.
        valid: bool ``[A, T]`` observed at that step.
    """

    track_ids: np.ndarray
    object_types: np.ndarray
    categories: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    velocities: np.ndarray
    valid: np.ndarray

    @property
    def num_agents(self) -> int:
        return int(self.positions.shape[0])

    @property
    def num_steps(self) -> int:
        return int(self.positions.shape[1])

    def select(self, index: np.ndarray) -> Tracks:
        """Tracks of a subset of agents (index or boolean mask)."""
        return Tracks(*(getattr(self, f)[index] for f in _TRACK_FIELDS))

    def slice_time(self, start: int, stop: int) -> Tracks:
        return Tracks(
            track_ids=self.track_ids,
            object_types=self.object_types,
            categories=self.categories,
            positions=self.positions[:, start:stop],
            headings=self.headings[:, start:stop],
            velocities=self.velocities[:, start:stop],
            valid=self.valid[:, start:stop],
        )


_TRACK_FIELDS = ("track_ids", "object_types", "categories", "positions", "headings", "velocities", "valid")


@dataclass(frozen=True)
class LaneGraph:
    """Lane segments and their topology (AV2 vector map semantics).

    Attributes:
        lane_ids: int64 ``[L]`` map ids.
        centerlines: :class:`Polylines` with ``L`` entries.
        left_boundaries, right_boundaries: :class:`Polylines` with ``L`` entries.
        is_intersection: bool ``[L]``.
        lane_types: int64 ``[L]`` :class:`mind.types.LaneType`.
        successors: int64 ``[E, 2]`` edges ``(from_index, to_index)`` in lane *index* space.
        predecessors: int64 ``[E', 2]`` edges ``(lane_index, predecessor_index)``.
        left_neighbors, right_neighbors: int64 ``[L]`` neighbour index or ``-1``.
        left_mark_types, right_mark_types: str ``[L]`` AV2 lane-mark type names.
    """

    lane_ids: np.ndarray
    centerlines: Polylines
    left_boundaries: Polylines
    right_boundaries: Polylines
    is_intersection: np.ndarray
    lane_types: np.ndarray
    successors: np.ndarray
    predecessors: np.ndarray
    left_neighbors: np.ndarray
    right_neighbors: np.ndarray
    left_mark_types: np.ndarray
    right_mark_types: np.ndarray

    @property
    def num_lanes(self) -> int:
        return int(len(self.lane_ids))

    def index_of(self, lane_ids: np.ndarray) -> np.ndarray:
        """Map lane ids to indices (``-1`` where absent). Vectorised."""
        order = np.argsort(self.lane_ids)
        sorted_ids = self.lane_ids[order]
        q = np.asarray(lane_ids, dtype=np.int64)
        pos = np.clip(np.searchsorted(sorted_ids, q), 0, max(len(sorted_ids) - 1, 0))
        if len(sorted_ids) == 0:
            return np.full(q.shape, -1, dtype=np.int64)
        found = sorted_ids[pos] == q
        return np.where(found, order[pos], -1).astype(np.int64)


@dataclass(frozen=True)
class Crosswalks:
    """Pedestrian crossings as two parallel edges (AV2 semantics).

    Attributes:
        ids: int64 ``[C]``.
        edge1, edge2: float64 ``[C, 2, 2]`` (two points each, metres).
    """

    ids: np.ndarray
    edge1: np.ndarray
    edge2: np.ndarray

    @property
    def polygons(self) -> np.ndarray:
        """float64 ``[C, 4, 2]`` closed quadrilateral (edge1 then edge2 reversed)."""
        return np.concatenate([self.edge1, self.edge2[:, ::-1]], axis=1)


@dataclass(frozen=True)
class ScenarioMap:
    lanes: LaneGraph
    crosswalks: Crosswalks
    drivable_areas: Polylines = field(default_factory=lambda: Polylines.from_list([]))


@dataclass(frozen=True)
class Scenario:
    """One driving scenario.

    Attributes:
        scenario_id: unique id (AV2 uuid or ``synthetic-<kind>-<seed>``).
        city: city name (``"synthetic"`` for generated scenes).
        kind: :class:`ScenarioKind`.
        timestamps_ns: int64 ``[T]``.
        tracks: :class:`Tracks`.
        map: :class:`ScenarioMap`.
        ego_index: index of the ``"AV"`` track.
        focal_index: index of the focal track.
        num_observed_steps: steps of history (50 for AV2); the current step is ``num_observed_steps - 1``.
    """

    scenario_id: str
    city: str
    kind: ScenarioKind
    timestamps_ns: np.ndarray
    tracks: Tracks
    map: ScenarioMap
    ego_index: int
    focal_index: int
    num_observed_steps: int = 50

    def validate(self, source: str | None = None) -> Scenario:
        """Check shapes and values; raise :class:`ScenarioError` naming ``source`` on a problem."""
        where = source or self.scenario_id
        t = self.tracks
        a, n = t.positions.shape[:2]
        for name, arr, shape in (
            ("positions", t.positions, (a, n, 2)),
            ("headings", t.headings, (a, n)),
            ("velocities", t.velocities, (a, n, 2)),
            ("valid", t.valid, (a, n)),
        ):
            if arr.shape != shape:
                raise ScenarioError(f"{where}: tracks.{name} has shape {arr.shape}, expected {shape}")
        for name in ("track_ids", "object_types", "categories"):
            if len(getattr(t, name)) != a:
                raise ScenarioError(f"{where}: tracks.{name} has {len(getattr(t, name))} entries, expected {a}")
        if len(self.timestamps_ns) != n:
            raise ScenarioError(f"{where}: {len(self.timestamps_ns)} timestamps for {n} track steps")
        if a == 0:
            raise ScenarioError(f"{where}: scenario has no tracks")
        if not 0 <= self.ego_index < a or t.track_ids[self.ego_index] != EGO_TRACK_ID:
            raise ScenarioError(f"{where}: no '{EGO_TRACK_ID}' track at ego_index={self.ego_index}")
        for name, arr in (("positions", t.positions), ("headings", t.headings), ("velocities", t.velocities)):
            vals = arr[t.valid]
            if not np.all(np.isfinite(vals)):
                bad = int((~np.isfinite(vals)).reshape(len(vals), -1).any(-1).sum())
                raise ScenarioError(f"{where}: {bad} valid track states have NaN/inf {name}")
        if not 1 <= self.num_observed_steps <= n:
            raise ScenarioError(f"{where}: num_observed_steps={self.num_observed_steps} outside [1, {n}]")
        return self

    @property
    def current_step(self) -> int:
        return self.num_observed_steps - 1

    def replace(self, **changes) -> Scenario:
        return replace(self, **changes)
