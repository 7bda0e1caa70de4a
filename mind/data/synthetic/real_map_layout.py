"""A driver :class:`~mind.data.synthetic.layouts.Layout` on a real Argoverse 2 map.

:func:`real_map_layout` turns the lane graph of an AV2 ``log_map_archive_*.json`` into the tables
the reactive drivers read (:mod:`mind.data.synthetic.route_tables`), in the map's own frame:

* **lane-chain routes**: every successor path from a source lane (no predecessor of the same
  class; one lane of each unreached cycle) to a sink or to ``max_route_length_m``, over vehicle
  (and bus) lanes, and separately over bike lanes; the concatenated centerlines are resampled
  every metre and smoothed over ``smoothing_window_m`` (AV2 centerlines bend at their vertices);
* **lane changes through neighbours**: a route that follows a path up to a lane with a
  same-direction left or right neighbour, blends from the path's centerline into the neighbour's
  successor chain over ``lane_change_length_m`` (smoothstep in arc length, outside
  intersections), and continues along that chain;
* **crosswalk walks**: each crosswalk walked both ways along its mid line, keep-right by
  ``walk_lateral_m``, extended ``walk_extension_m`` beyond both edges;
* the :class:`~mind.data.synthetic.route_tables.PairTable` of :func:`route_tables.pair_table`
  (the procedural layouts' conflict geometry and right of way), with two corrections for real
  lane geometry: routes that come close without sharing a lane (narrow neighbour lanes, side by
  side or oncoming) do not interact, so ``FOLLOW`` / ``MERGE`` need a shared lane and a
  ``CROSS`` whose zone runs antiparallel (oncoming neighbours) is dropped.

Route maneuvers are read from the heading change over the first run of intersection lanes
(left / right beyond ``turn_angle_rad``). The layout has kind ``INTERSECTION``: the drivers follow
route centres and resolve conflicts by gap acceptance. Layouts are cached per (file, settings).
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from scipy.spatial import cKDTree

from mind.data.av2 import load_map
from mind.data.scenario import ScenarioMap
from mind.data.synthetic.layouts import Layout
from mind.data.synthetic.map_builder import line_points
from mind.data.synthetic.route_tables import (
    Maneuver,
    PairTable,
    Relation,
    RouteSpec,
    pair_table,
    resample,
    route_table,
)
from mind.types import LaneType, ScenarioKind
from mind.utils.validate import check_numeric_fields

logger = logging.getLogger(__name__)

#: The scene kind name of synthetic traffic on real maps (CLI ``kind=``, ``SyntheticSource.kinds``).
REAL_MAP_KIND: Final[str] = "av2_map"


class RouteClass:
    """Route classes of :attr:`RealMapLayout.route_class` (plain ints, stored in arrays)."""

    VEHICLE = 0
    BIKE = 1
    WALK = 2


@dataclass(frozen=True)
class RealMapRoutes:
    """Settings of the route tables built on a real map (lengths in m, angles in rad).

    Attributes:
        max_route_length_m: a successor path stops growing beyond this length.
        min_route_length_m: shorter paths (sinks close to a source) are not routes.
        max_paths_per_source: successor paths enumerated from one source lane, at most.
        max_routes: lane-chain routes (lane changes included) kept per map, at most.
        lane_change_length_m: arc length of a lane change (the blend from a lane into its
            neighbour chain, which may span several short lane segments).
        max_lane_changes_per_lane: lane-change routes leaving one lane towards a neighbour.
        smoothing_window_m: moving-average window over the 1 m route samples.
        turn_angle_rad: heading change over the intersection beyond which a route turns.
        walk_lateral_m: keep-right offset of a crosswalk walk from the crosswalk's mid line.
        walk_extension_m: a walk starts and ends this far beyond the crosswalk's edges.
        antiparallel_share: a ``CROSS`` zone whose samples run antiparallel (cos < -0.7) to the
            other route at least this often is oncoming traffic beside it, not a crossing.
    """

    max_route_length_m: float = 260.0
    min_route_length_m: float = 25.0
    max_paths_per_source: int = 24
    max_routes: int = 240
    lane_change_length_m: float = 25.0
    max_lane_changes_per_lane: int = 2
    smoothing_window_m: float = 5.0
    turn_angle_rad: float = 0.6
    walk_lateral_m: float = 0.6
    walk_extension_m: float = 1.5
    antiparallel_share: float = 0.8

    def __post_init__(self) -> None:
        check_numeric_fields(self, "RealMapRoutes")
        for name in ("max_route_length_m", "min_route_length_m", "lane_change_length_m", "smoothing_window_m",
                     "turn_angle_rad"):
            if getattr(self, name) <= 0:
                raise ValueError(f"RealMapRoutes.{name}: must be > 0, got {getattr(self, name)}")
        for name in ("max_paths_per_source", "max_routes"):
            if getattr(self, name) < 1:
                raise ValueError(f"RealMapRoutes.{name}: must be >= 1, got {getattr(self, name)}")
        for name in ("max_lane_changes_per_lane", "walk_lateral_m", "walk_extension_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"RealMapRoutes.{name}: must be >= 0, got {getattr(self, name)}")
        if self.min_route_length_m >= self.max_route_length_m:
            raise ValueError(f"RealMapRoutes.min_route_length_m={self.min_route_length_m} must be below "
                             f"max_route_length_m={self.max_route_length_m}")
        if not 0 < self.antiparallel_share <= 1:
            raise ValueError(f"RealMapRoutes.antiparallel_share: must be in (0, 1], got {self.antiparallel_share}")


@dataclass(frozen=True)
class RealMapLayout:
    """A real map with the driver tables of its routes (map frame, metres).

    Attributes:
        layout: the driver :class:`Layout` (kind ``INTERSECTION``, ``map`` the real map).
        map_id: the map's name (``log_map_archive_<map_id>.json``).
        source: the map file.
        route_class: int64 ``[R]`` :class:`RouteClass` of every route.
        intersection_s_m: float64 ``[R]`` arc length where a route enters its first intersection
            lane (``nan`` when it has none).
    """

    layout: Layout
    map_id: str
    source: str
    route_class: np.ndarray
    intersection_s_m: np.ndarray

    @property
    def map(self) -> ScenarioMap:
        return self.layout.map


def resolve_map_file(source: Path | str) -> Path:
    """The map JSON of ``source``: a ``log_map_archive_*.json`` file, or an AV2 scenario folder
    holding exactly one.

    Raises:
        FileNotFoundError: naming ``source`` when it is neither.
    """
    path = Path(source)
    if path.is_dir():
        found = sorted(path.glob("log_map_archive_*.json"))
        if len(found) != 1:
            raise FileNotFoundError(f"{path}: expected one log_map_archive_*.json in the folder, found {len(found)}")
        return found[0]
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no AV2 map file or scenario folder")
    return path


def expand_map_sources(sources: Sequence[Path | str]) -> tuple[str, ...]:
    """Map files of ``sources``: each a ``log_map_archive_*.json``, an AV2 scenario folder, or a
    root whose scenario folders (at any depth) hold one each; sorted within a root.

    Raises:
        FileNotFoundError: naming an entry that holds no map.
    """
    out: list[str] = []
    for src in sources:
        path = Path(src)
        if path.is_file() or (path.is_dir() and len(list(path.glob("log_map_archive_*.json"))) == 1):
            out.append(str(resolve_map_file(path)))
            continue
        found = sorted(path.rglob("log_map_archive_*.json")) if path.is_dir() else []
        if not found:
            raise FileNotFoundError(f"{path}: no AV2 map (log_map_archive_*.json) file, folder or root")
        out.extend(str(f) for f in found)
    return tuple(out)


def _lane_lengths(m: ScenarioMap) -> np.ndarray:
    pts, off = m.lanes.centerlines.points, m.lanes.centerlines.offsets
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    seg[off[1:-1] - 1] = 0.0  # no segment across polylines
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return cum[off[1:] - 1] - cum[off[:-1]]


def _successor_paths(succ: list[list[int]], members: np.ndarray, length: np.ndarray,
                     cfg: RealMapRoutes) -> list[list[int]]:
    """Successor paths over the lanes in ``members`` (bool ``[L]``) from every source lane."""
    n = len(members)
    has_pred = np.zeros(n, bool)
    for a in np.flatnonzero(members):
        for b in succ[a]:
            if members[b]:
                has_pred[b] = True
    sources = [int(i) for i in np.flatnonzero(members & ~has_pred)]
    reached = np.zeros(n, bool)
    paths: list[list[int]] = []

    def walk(start: int) -> None:
        found = 0
        stack = [([start], float(length[start]))]
        while stack and found < cfg.max_paths_per_source:
            path, dist = stack.pop()
            reached[path] = True
            nxt = [b for b in succ[path[-1]] if members[b] and b not in path]
            if not nxt or dist >= cfg.max_route_length_m:
                paths.append(path)
                found += 1
                continue
            stack.extend((path + [b], dist + float(length[b])) for b in reversed(nxt))

    for src in sources:
        walk(src)
    while True:  # lanes on cycles without a source: start from one of each
        rest = np.flatnonzero(members & ~reached)
        if len(rest) == 0:
            break
        walk(int(rest[0]))
        reached[rest[0]] = True
    return paths


def _smooth(points: np.ndarray, window_m: float) -> np.ndarray:
    """Resample a polyline every 1 m and smooth it by a moving average (end points kept)."""
    p = resample(points, 1.0) if len(points) > 1 else points
    if len(p) < 2 or np.linalg.norm(p[-1] - p[0]) < 1e-6:
        return p
    if np.linalg.norm(points[-1] - p[-1]) > 1e-3:
        p = np.concatenate([p, points[-1:]])
    k = int(round(window_m))
    if k < 2 or len(p) <= k:
        return p
    pad = np.concatenate([2 * p[:1] - p[k:0:-1], p, 2 * p[-1:] - p[-2:-k - 2:-1]])  # odd reflection
    width = k if k % 2 else k + 1
    kern = np.ones(width) / width
    out = np.stack([np.convolve(pad[:, c], kern, mode="same") for c in range(2)], axis=-1)[k : k + len(p)]
    out[0], out[-1] = p[0], p[-1]
    return out


def _blend(a: np.ndarray, b: np.ndarray, length_m: float) -> np.ndarray | None:
    """From polyline ``a`` into the side-by-side polyline ``b``: a smoothstep in arc length over
    ``length_m``, then ``b``; 1 m samples ``[N, 2]``, or ``None`` when either is too short."""
    ra, rb = resample(a, 1.0), resample(b, 1.0)
    n = int(np.ceil(length_m))
    if len(ra) <= n or len(rb) <= n + 1:
        return None
    u = np.arange(n + 1) / n
    w = (u * u * (3.0 - 2.0 * u))[:, None]
    return np.concatenate([(1.0 - w) * ra[: n + 1] + w * rb[: n + 1], rb[n + 1 :]])


def _clear_of_intersections(lanes: list[int], is_inter: np.ndarray, length: np.ndarray, dist_m: float) -> bool:
    """No intersection lane among the first ``dist_m`` of the chain ``lanes``."""
    start = np.concatenate([[0.0], np.cumsum(length[lanes])[:-1]])
    return not bool(np.any(is_inter[lanes] & (start < dist_m)))


def _direction(p: np.ndarray) -> np.ndarray:
    v = p[-1] - p[0]
    return v / max(float(np.linalg.norm(v)), 1e-9)


def _lane_routes(m: ScenarioMap, cfg: RealMapRoutes) -> tuple[list[RouteSpec], list[int], list[float]]:
    """Lane-chain routes (successor paths and lane changes): specs, route classes, intersection arc lengths."""
    ln = m.lanes
    n = ln.num_lanes
    centers = ln.centerlines.to_list()
    length = _lane_lengths(m)
    succ: list[list[int]] = [[] for _ in range(n)]
    for a, b in ln.successors:
        succ[int(a)].append(int(b))
    bike = ln.lane_types == int(LaneType.BIKE)
    classes = ((RouteClass.VEHICLE, ~bike), (RouteClass.BIKE, bike))
    chains: list[tuple[int, list[int], np.ndarray]] = []  # (class, lanes, points)

    def points_of(lanes: list[int]) -> np.ndarray:
        return np.concatenate([centers[lanes[0]]] + [centers[i][1:] for i in lanes[1:]])

    for cls, members in classes:
        if not members.any():
            continue
        paths = _successor_paths(succ, members, length, cfg)
        by_start: dict[int, list[list[int]]] = {}
        for path in paths:
            by_start.setdefault(path[0], []).append(path)
        for path in paths:
            chains.append((cls, path, points_of(path)))
        # lane changes: along a path, from a lane into its same-direction neighbour's chain
        continuations = _successor_continuations(succ, members, length, cfg)
        made: dict[tuple[int, int], int] = {}
        reach = cfg.lane_change_length_m + 1.0
        for path in paths:
            for k, lane in enumerate(path):
                if not _clear_of_intersections(path[k:], ln.is_intersection, length, reach):
                    continue
                for nb in (int(ln.left_neighbors[lane]), int(ln.right_neighbors[lane])):
                    if nb < 0 or not members[nb] or made.get((lane, nb), 0) >= cfg.max_lane_changes_per_lane:
                        continue
                    if float(_direction(centers[lane]) @ _direction(centers[nb])) < 0.9:
                        continue  # oncoming neighbour
                    cont = continuations[nb]
                    if not _clear_of_intersections(cont, ln.is_intersection, length, reach):
                        continue
                    mid = _blend(points_of(path[k:]), points_of(cont), cfg.lane_change_length_m)
                    if mid is None:
                        continue
                    made[(lane, nb)] = made.get((lane, nb), 0) + 1
                    head = [points_of(path[:k])[:-1]] if k else []
                    chains.append((cls, path[: k + 1] + cont, np.concatenate([*head, mid])))
    specs, route_cls, inter_s = [], [], []
    for cls, lanes, pts in chains:
        smooth = _smooth(pts, cfg.smoothing_window_m)
        total = float(np.linalg.norm(np.diff(smooth, axis=0), axis=-1).sum())
        if total < cfg.min_route_length_m:
            continue
        specs.append(RouteSpec(points=smooth, lanes=lanes, maneuver=_maneuver(lanes, ln.is_intersection, centers, cfg)))
        route_cls.append(cls)
        inter_s.append(_intersection_s(lanes, ln.is_intersection, length))
        if len(specs) >= cfg.max_routes:
            logger.info("real map: route limit %d reached; further routes dropped", cfg.max_routes)
            break
    return specs, route_cls, inter_s


def _successor_continuations(succ, members, length, cfg: RealMapRoutes) -> dict[int, list[int]]:
    """For every lane, its longest successor path up to ``max_route_length_m`` (first path found)."""
    out: dict[int, list[int]] = {}
    for lane in np.flatnonzero(members):
        path, dist = [int(lane)], float(length[lane])
        while dist < cfg.max_route_length_m:
            nxt = [b for b in succ[path[-1]] if members[b] and b not in path]
            if not nxt:
                break
            path.append(nxt[0])
            dist += float(length[nxt[0]])
        out[int(lane)] = path
    return out


def _intersection_s(lanes: list[int], is_inter: np.ndarray, length: np.ndarray) -> float:
    for k, lane in enumerate(lanes):
        if is_inter[lane]:
            return float(length[lanes[:k]].sum())
    return float("nan")


def _maneuver(lanes: list[int], is_inter: np.ndarray, centers: list[np.ndarray], cfg: RealMapRoutes) -> Maneuver:
    flags = is_inter[lanes]
    if not flags.any():
        return Maneuver.NONE
    k0 = int(np.argmax(flags))
    k1 = k0
    while k1 + 1 < len(lanes) and flags[k1 + 1]:
        k1 += 1
    pts = np.concatenate([centers[i] for i in lanes[k0 : k1 + 1]])
    seg = np.diff(pts, axis=0)
    seg = seg[np.linalg.norm(seg, axis=-1) > 1e-6]
    if len(seg) < 2:
        return Maneuver.STRAIGHT
    h = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    turn = float(h[-1] - h[0])
    if turn > cfg.turn_angle_rad:
        return Maneuver.LEFT
    if turn < -cfg.turn_angle_rad:
        return Maneuver.RIGHT
    return Maneuver.STRAIGHT


def _walks(m: ScenarioMap, cfg: RealMapRoutes) -> list[RouteSpec]:
    """Two walks (one each way, keep-right) along the mid line of every crosswalk."""
    cw = m.crosswalks
    specs = []
    for k in range(len(cw.ids)):
        e1, e2 = cw.edge1[k], cw.edge2[k]
        if np.linalg.norm(e1[0] - e2[0]) > np.linalg.norm(e1[0] - e2[1]):
            e2 = e2[::-1]
        p0, p1 = 0.5 * (e1[0] + e2[0]), 0.5 * (e1[1] + e2[1])
        ext = cfg.walk_extension_m * _direction(np.stack([p0, p1]))
        for a, b in ((p0 - ext, p1 + ext), (p1 + ext, p0 - ext)):
            u = _direction(np.stack([a, b]))
            right = cfg.walk_lateral_m * np.array([u[1], -u[0]])
            specs.append(RouteSpec(points=line_points(a + right, b + right, 1.0), lanes=[], is_ped=True))
    return specs


def _refine_pairs(rt, pt: PairTable, cfg: RealMapRoutes) -> PairTable:
    """Drop interactions of routes that only come close (see the module docstring)."""
    r = rt.num_routes
    lane_sets = [set(rt.lanes_of(i).tolist()) for i in range(r)]
    rel = pt.relation.copy()
    shared_rel = (rel == Relation.FOLLOW) | (rel == Relation.MERGE)
    n_valid = np.floor(rt.length_m / rt.ds_m).astype(int) + 1
    trees: dict[int, cKDTree] = {}
    for i, j in zip(*np.nonzero((rel != Relation.NONE) & ~np.eye(r, dtype=bool))):
        if rt.is_ped[i] or rt.is_ped[j]:
            continue
        if lane_sets[i] & lane_sets[j]:
            continue
        if shared_rel[i, j]:
            rel[i, j] = Relation.NONE
            continue
        a = int(pt.zone_start_m[i, j] / rt.ds_m)
        b = max(int(pt.zone_end_m[i, j] / rt.ds_m), a + 1)
        if j not in trees:
            trees[j] = cKDTree(rt.xy[j, : n_valid[j]])
        _, nn = trees[j].query(rt.xy[i, a:b])
        cos = np.cos(rt.heading[i, a:b] - rt.heading[j, nn])
        if np.mean(cos < -0.7) >= cfg.antiparallel_share:
            rel[i, j] = Relation.NONE
    none = (rel == Relation.NONE) & (rel.T == Relation.NONE)  # keep the table symmetric in who interacts
    rel = np.where(none | (rel.T == Relation.NONE), Relation.NONE, rel).astype(np.int64)
    return PairTable(relation=rel, zone_start_m=pt.zone_start_m, zone_end_m=pt.zone_end_m, offset_m=pt.offset_m,
                     lateral_m=pt.lateral_m, priority=np.where(rel == Relation.NONE, 0, pt.priority))


@functools.lru_cache(maxsize=32)
def real_map_layout(source: str, cfg: RealMapRoutes = RealMapRoutes()) -> RealMapLayout:
    """The driver tables of the AV2 map at ``source`` (a map JSON or a scenario folder; see the module docstring).

    Raises:
        FileNotFoundError: no map at ``source``.
        ScenarioError: the map cannot be read.
        ValueError: the map has no lane-chain route of at least ``min_route_length_m``.
    """
    path = resolve_map_file(source)
    m = load_map(path)
    specs, route_cls, inter_s = _lane_routes(m, cfg)
    if not specs:
        raise ValueError(f"{path}: no lane route of at least {cfg.min_route_length_m} m in the map")
    walks = _walks(m, cfg)
    specs = specs + walks
    for g, spec in enumerate(specs):
        spec.group = g
    route_cls = route_cls + [RouteClass.WALK] * len(walks)
    inter_s = inter_s + [float("nan")] * len(walks)
    rt = route_table(specs)
    pairs = _refine_pairs(rt, pair_table(rt), cfg)
    widths = np.linalg.norm(m.lanes.left_boundaries.points[m.lanes.left_boundaries.offsets[:-1]]
                            - m.lanes.right_boundaries.points[m.lanes.right_boundaries.offsets[:-1]], axis=-1)
    cls = np.asarray(route_cls, np.int64)
    layout = Layout(kind=ScenarioKind.INTERSECTION, map=m, routes=rt, pairs=pairs,
                    lane_width_m=float(np.median(widths)) if len(widths) else 3.5, num_lanes=1,
                    entry_groups=np.flatnonzero(cls != RouteClass.WALK).astype(np.int64))
    map_id = path.stem.removeprefix("log_map_archive_")
    logger.info("real map %s: %d lanes, %d routes (%d walks)", map_id, m.lanes.num_lanes, rt.num_routes, len(walks))
    return RealMapLayout(layout=layout, map_id=map_id, source=str(path), route_class=cls,
                         intersection_s_m=np.asarray(inter_s, np.float64))
