"""Road layouts of the synthetic traffic families, with the route and conflict tables drivers use.

A :class:`Layout` holds, in a local metric frame,

* the vector map as a :class:`~mind.data.scenario.ScenarioMap` (AV2 semantics: lane segments of
  10-40 m chained by successors, left/right boundaries, neighbours, mark types, crosswalks,
  drivable areas);
* a :class:`RouteTable`: every route an agent can follow (a chain of lanes for vehicles, a walk
  along a crosswalk for pedestrians), densely sampled every ``ds_m`` metres with heading,
  curvature and a braking-aware curvature speed limit;
* a :class:`PairTable`: for every ordered pair of routes, how they interact (follow on a shared
  lane, merge, cross, run opposite on a two-way road), the arc-length interval of the conflict
  zone on the first route, the arc-length offset that maps positions between shared routes, and
  the right of way.

Layouts depend only on a few discrete parameters (lanes per arm, lane width, ramp or not), so
they are built once and cached; scenes place them in the world by a rigid transform.

Conventions: the lateral offset ``d`` is positive to the left of a route; a route's arc length
``s`` starts at 0 at its first point. On highway and street layouts the routes are straight,
so the route frame is the road frame: highway lane ``k`` (0 = rightmost) is at ``d = k * w`` of
the single route, and the on-ramp's acceleration lane at ``d = -w``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from enum import IntEnum
from typing import Final

import numpy as np
import shapely
from scipy.spatial import cKDTree

from mind.data.scenario import Crosswalks, LaneGraph, Polylines, ScenarioMap
from mind.types import LaneType, ScenarioKind

ROUTE_DS_M: Final[float] = 0.5  # spacing of the dense route samples
LATERAL_ACCEL_DESIGN_MPS2: Final[float] = 2.5  # curvature speed limit v = sqrt(a_lat / kappa)
CURVE_BRAKE_MPS2: Final[float] = 1.2  # deceleration the curvature speed limit anticipates
VEHICLE_ROUTE_WIDTH_M: Final[float] = 2.0
PED_ROUTE_WIDTH_M: Final[float] = 0.6
VEH_VEH_ZONE_MARGIN_M: Final[float] = 1.0
VEH_PED_ZONE_MARGIN_M: Final[float] = 1.0


class Maneuver(IntEnum):
    """Route choice of a vehicle at an intersection (``NONE`` elsewhere)."""

    NONE = 0
    STRAIGHT = 1
    LEFT = 2
    RIGHT = 3


class Relation(IntEnum):
    """How two routes interact."""

    NONE = 0
    FOLLOW = 1  # shared lane from both starts (car following, possibly diverging later)
    MERGE = 2  # the routes join: who enters the shared part first is decided by gap acceptance
    CROSS = 3  # the routes cross: a conflict zone on each
    OPPOSITE = 4  # a two-way road: the other route runs the other way beside this one


@dataclass(frozen=True)
class RouteTable:
    """Dense samples of every route (``R`` routes, padded to ``N`` samples).

    Attributes:
        ds_m: sample spacing in metres.
        xy: float64 ``[R, N, 2]`` metres; samples past a route's end repeat its last point.
        heading: float64 ``[R, N]`` radians.
        curvature: float64 ``[R, N]`` 1/m, positive to the left.
        speed_limit: float64 ``[R, N]`` m/s, braking-aware curvature speed limit.
        length_m: float64 ``[R]``.
        is_ped: bool ``[R]`` pedestrian walk (not a lane chain).
        maneuver: int64 ``[R]`` :class:`Maneuver`.
        group: int64 ``[R]`` routes with the same group start on the same lane and share a prefix.
        split_m: float64 ``[R]`` arc length where the route leaves its group's shared prefix.
        lane_index: int64 ``[P]`` lane indices of all routes, flat; route ``r`` is
            ``lane_index[lane_offsets[r]:lane_offsets[r + 1]]`` (empty for walks).
        lane_offsets: int64 ``[R + 1]``.
    """

    ds_m: float
    xy: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    speed_limit: np.ndarray
    length_m: np.ndarray
    is_ped: np.ndarray
    maneuver: np.ndarray
    group: np.ndarray
    split_m: np.ndarray
    lane_index: np.ndarray
    lane_offsets: np.ndarray

    @functools.cached_property
    def profile(self) -> np.ndarray:
        """float64 ``[R, N, 2]``: curvature and speed limit, stacked for one lookup per step."""
        return np.stack([self.curvature, self.speed_limit], axis=-1)

    @property
    def num_routes(self) -> int:
        return int(len(self.length_m))

    def lanes_of(self, route: int) -> np.ndarray:
        return self.lane_index[self.lane_offsets[route] : self.lane_offsets[route + 1]]


@dataclass(frozen=True)
class PairTable:
    """Interaction of ordered route pairs ``(r, q)``; every field is ``[R, R]``.

    Attributes:
        relation: int64 :class:`Relation`.
        zone_start_m, zone_end_m: float64 arc length on ``r`` where ``r`` comes within the conflict
            distance of ``q`` (for ``FOLLOW``/``MERGE`` the shared part).
        offset_m: float64; ``FOLLOW``/``MERGE``: ``s_q = s_r + offset``; ``OPPOSITE``:
            ``s_q = offset - s_r``.
        lateral_m: float64 ``OPPOSITE`` only: ``q``'s centreline at ``d = lateral`` of ``r``.
        priority: int64 ``+1`` where ``r`` has the right of way over ``q``, ``-1`` where it
            yields, ``0`` first come first served.
    """

    relation: np.ndarray
    zone_start_m: np.ndarray
    zone_end_m: np.ndarray
    offset_m: np.ndarray
    lateral_m: np.ndarray
    priority: np.ndarray


@dataclass(frozen=True)
class Layout:
    """One road layout in its local frame (see the module docstring).

    Attributes:
        kind: scene family.
        map: the vector map.
        routes, pairs: driver tables.
        lane_width_m: lane width.
        num_lanes: highway main lanes (1 per direction on streets, per arm on intersections).
        entry_groups: int64 ``[G]`` route groups vehicles may be spawned on.
        ramp_start_m, ramp_end_m: highway on-ramp entry curve from ``ramp_start_m`` (at
            ``d = ramp_lateral_m``) to ``ramp_end_m`` (the acceleration lane at ``d = -w``), which
            ends at ``aux_end_m``; all ``nan`` without a ramp.
        ramp_lateral_m: lateral offset where the ramp enters the map.
        crosswalk_s_m: street: arc length of the crosswalk centre along the ``+x`` route.
    """

    kind: ScenarioKind
    map: ScenarioMap
    routes: RouteTable
    pairs: PairTable
    lane_width_m: float
    num_lanes: int
    entry_groups: np.ndarray
    ramp_start_m: float = float("nan")
    ramp_end_m: float = float("nan")
    aux_end_m: float = float("nan")
    ramp_lateral_m: float = float("nan")
    crosswalk_s_m: float = float("nan")

    @property
    def has_ramp(self) -> bool:
        return bool(np.isfinite(self.ramp_start_m))


# --- geometry helpers ----------------------------------------------------------------------


def _left_normals(points: np.ndarray) -> np.ndarray:
    tangent = np.gradient(points, axis=0)
    tangent /= np.linalg.norm(tangent, axis=-1, keepdims=True)
    return np.stack([-tangent[:, 1], tangent[:, 0]], axis=-1)


def _resample(points: np.ndarray, step_m: float) -> np.ndarray:
    """Resample a polyline ``[P, 2]`` every ``step_m`` of arc length from its start.

    The spacing is exact, so routes sharing a prefix share its samples; the last sample lies
    within ``step_m`` of the end.
    """
    seg = np.linalg.norm(np.diff(points, axis=0), axis=-1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.arange(int(np.floor(cum[-1] / step_m + 1e-9)) + 1) * step_m
    return np.stack([np.interp(u, cum, points[:, 0]), np.interp(u, cum, points[:, 1])], axis=-1)


def _line(p0: np.ndarray, p1: np.ndarray, step_m: float = 2.0) -> np.ndarray:
    n = max(int(np.ceil(np.linalg.norm(p1 - p0) / step_m)), 1) + 1
    u = np.linspace(0.0, 1.0, n)[:, None]
    return p0[None] * (1 - u) + p1[None] * u


def _bezier(p0: np.ndarray, t0: np.ndarray, p1: np.ndarray, t1: np.ndarray, n: int = 24) -> np.ndarray:
    """Cubic Bezier from ``p0`` (unit tangent ``t0``) to ``p1`` (unit tangent ``t1``)."""
    cross = t0[0] * t1[1] - t0[1] * t1[0]
    if abs(cross) < 1e-6:  # parallel tangents: straight-ish
        h0 = h1 = np.linalg.norm(p1 - p0) / 3.0
    else:  # the corner where the tangent lines meet; arc-like handles
        rhs = p1 - p0
        lam = (rhs[0] * (-t1[1]) - rhs[1] * (-t1[0])) / (t0[0] * (-t1[1]) - t0[1] * (-t1[0]))
        corner = p0 + lam * t0
        h0 = 0.5523 * np.linalg.norm(corner - p0)
        h1 = 0.5523 * np.linalg.norm(p1 - corner)
    c0, c1, c2, c3 = p0, p0 + h0 * t0, p1 - h1 * t1, p1
    u = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - u) ** 3 * c0 + 3 * (1 - u) ** 2 * u * c1 + 3 * (1 - u) * u**2 * c2 + u**3 * c3


def _split_line(p0: np.ndarray, p1: np.ndarray, num: int) -> list[tuple[np.ndarray, np.ndarray]]:
    u = np.linspace(0.0, 1.0, num + 1)
    pts = p0[None] * (1 - u[:, None]) + p1[None] * u[:, None]
    return [(pts[i], pts[i + 1]) for i in range(num)]


def _rot90(v: np.ndarray) -> np.ndarray:
    return np.array([-v[1], v[0]])


class _MapBuilder:
    """Collects lanes, crosswalks and drivable areas, then builds a :class:`ScenarioMap`."""

    LANE_ID_BASE: Final[int] = 100_000
    CROSSWALK_ID_BASE: Final[int] = 500_000

    def __init__(self) -> None:
        self.centers: list[np.ndarray] = []
        self.lefts: list[np.ndarray] = []
        self.rights: list[np.ndarray] = []
        self.inter: list[bool] = []
        self.marks: list[list[str]] = []
        self.succ: list[tuple[int, int]] = []
        self.left_nb: list[int] = []
        self.right_nb: list[int] = []
        self.cw: list[tuple[np.ndarray, np.ndarray]] = []
        self.areas: list[np.ndarray] = []

    def lane(
        self, center: np.ndarray, width: float, *, inter: bool = False, left: str = "NONE", right: str = "NONE"
    ) -> int:
        normals = _left_normals(center)
        self.centers.append(center)
        self.lefts.append(center + 0.5 * width * normals)
        self.rights.append(center - 0.5 * width * normals)
        self.inter.append(inter)
        self.marks.append([left, right])
        self.left_nb.append(-1)
        self.right_nb.append(-1)
        return len(self.centers) - 1

    def chain(
        self, p0: np.ndarray, p1: np.ndarray, width: float, num: int, *, left: str, right: str
    ) -> list[int]:
        ids = [self.lane(_line(a, b), width, left=left, right=right) for a, b in _split_line(p0, p1, num)]
        self.succ.extend(zip(ids[:-1], ids[1:]))
        return ids

    def neighbours(self, left_ids: list[int], right_ids: list[int], *, opposite: bool = False) -> None:
        """``left_ids[i]`` is the left neighbour of ``right_ids[i]`` (``opposite``: mutual lefts)."""
        for lft, rgt in zip(left_ids, right_ids):
            self.left_nb[rgt] = lft
            if opposite:
                self.left_nb[lft] = rgt
            else:
                self.right_nb[lft] = rgt

    def build(self) -> ScenarioMap:
        n = len(self.centers)
        succ = np.array(self.succ, dtype=np.int64).reshape(-1, 2)
        lanes = LaneGraph(
            lane_ids=self.LANE_ID_BASE + np.arange(n, dtype=np.int64),
            centerlines=Polylines.from_list(self.centers),
            left_boundaries=Polylines.from_list(self.lefts),
            right_boundaries=Polylines.from_list(self.rights),
            is_intersection=np.array(self.inter, dtype=bool),
            lane_types=np.full(n, int(LaneType.VEHICLE), dtype=np.int64),
            successors=succ,
            predecessors=succ[:, ::-1].copy(),
            left_neighbors=np.array(self.left_nb, dtype=np.int64),
            right_neighbors=np.array(self.right_nb, dtype=np.int64),
            left_mark_types=np.array([m[0] for m in self.marks]),
            right_mark_types=np.array([m[1] for m in self.marks]),
        )
        cws = Crosswalks(
            ids=self.CROSSWALK_ID_BASE + np.arange(len(self.cw), dtype=np.int64),
            edge1=np.array([c[0] for c in self.cw], dtype=np.float64).reshape(-1, 2, 2),
            edge2=np.array([c[1] for c in self.cw], dtype=np.float64).reshape(-1, 2, 2),
        )
        return ScenarioMap(lanes=lanes, crosswalks=cws, drivable_areas=Polylines.from_list(self.areas))


# --- routes and pairs ----------------------------------------------------------------------


@dataclass
class _RouteSpec:
    points: np.ndarray
    lanes: list[int]
    is_ped: bool = False
    maneuver: Maneuver = Maneuver.NONE
    group: int = -1
    split_m: float = float("inf")


def _route_from_lanes(builder: _MapBuilder, lanes: list[int], **kw) -> _RouteSpec:
    pts = [builder.centers[lanes[0]]] + [builder.centers[i][1:] for i in lanes[1:]]
    return _RouteSpec(points=np.concatenate(pts), lanes=lanes, **kw)


def _route_table(specs: list[_RouteSpec], ds: float = ROUTE_DS_M) -> RouteTable:
    dense = [_resample(s.points, ds) for s in specs]
    n_max = max(len(p) for p in dense)
    r = len(specs)
    xy = np.zeros((r, n_max, 2))
    heading = np.zeros((r, n_max))
    curv = np.zeros((r, n_max))
    vlim = np.zeros((r, n_max))
    length = np.zeros(r)
    for i, p in enumerate(dense):
        seg = np.diff(p, axis=0)
        step = np.linalg.norm(seg, axis=-1)
        length[i] = step.sum()
        h = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
        h = np.concatenate([h, h[-1:]])
        k = np.gradient(h) / max(float(step.mean()), 1e-6)
        k = np.convolve(np.pad(k, 2, mode="edge"), np.ones(5) / 5, mode="valid")  # smooth the kinks
        raw = np.sqrt(LATERAL_ACCEL_DESIGN_MPS2 / np.maximum(np.abs(k), 1e-4))
        s = np.arange(len(p)) * ds
        # braking-aware limit: v(s)^2 = min_{s' >= s} (raw(s')^2 + 2 b (s' - s))
        v2 = np.minimum.accumulate((raw**2 + 2 * CURVE_BRAKE_MPS2 * s)[::-1])[::-1] - 2 * CURVE_BRAKE_MPS2 * s
        m = len(p)
        xy[i, :m], xy[i, m:] = p, p[-1]
        heading[i, :m], heading[i, m:] = h, h[-1]
        curv[i, :m] = k
        vlim[i, :m], vlim[i, m:] = np.sqrt(v2), np.sqrt(v2[-1])
    lane_idx = [np.asarray(s.lanes, dtype=np.int64) for s in specs]
    return RouteTable(
        ds_m=ds,
        xy=xy,
        heading=heading,
        curvature=curv,
        speed_limit=vlim,
        length_m=length,
        is_ped=np.array([s.is_ped for s in specs]),
        maneuver=np.array([int(s.maneuver) for s in specs], dtype=np.int64),
        group=np.array([s.group for s in specs], dtype=np.int64),
        split_m=np.array([s.split_m for s in specs]),
        lane_index=np.concatenate(lane_idx) if lane_idx else np.zeros(0, np.int64),
        lane_offsets=np.concatenate([[0], np.cumsum([len(x) for x in lane_idx])]).astype(np.int64),
    )


def _first_run(mask: np.ndarray) -> tuple[int, int]:
    idx = np.flatnonzero(mask)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    end = idx[breaks[0]] if len(breaks) else idx[-1]
    return int(idx[0]), int(end)


def _pair_table(rt: RouteTable, *, right_hand_priority: bool = True) -> PairTable:
    """Classify every ordered route pair from the dense geometry (run once per cached layout)."""
    r = rt.num_routes
    ds = rt.ds_m
    stride = max(int(round(1.0 / ds)), 1)  # 1 m samples suffice for the zones
    n_valid = np.floor(rt.length_m / ds).astype(int) + 1
    pts = [rt.xy[i, : n_valid[i] : stride] for i in range(r)]
    trees = [cKDTree(p) for p in pts]
    relation = np.zeros((r, r), np.int64)
    z0 = np.zeros((r, r))
    z1 = np.zeros((r, r))
    off = np.zeros((r, r))
    lat = np.zeros((r, r))
    prio = np.zeros((r, r), np.int64)
    width = np.where(rt.is_ped, PED_ROUTE_WIDTH_M, VEHICLE_ROUTE_WIDTH_M)
    rank = {Maneuver.STRAIGHT: 2, Maneuver.NONE: 2, Maneuver.RIGHT: 1, Maneuver.LEFT: 0}
    runs: dict[tuple[int, int], tuple[int, int, np.ndarray]] = {}
    for i in range(r):
        for j in range(r):
            if rt.is_ped[i] and rt.is_ped[j] and i != j:
                continue
            margin = VEH_PED_ZONE_MARGIN_M if (rt.is_ped[i] or rt.is_ped[j]) else VEH_VEH_ZONE_MARGIN_M
            thr = 0.5 * (width[i] + width[j]) + margin
            dist, nn = trees[j].query(pts[i], distance_upper_bound=thr)
            close = np.isfinite(dist)
            if i == j:
                close[:] = True
            if close.any():
                a, b = _first_run(close)
                runs[(i, j)] = (a, b, nn)
    for (i, j), (a, b, nn) in runs.items():
        if (j, i) not in runs:
            continue
        s_i = np.arange(len(pts[i])) * ds * stride
        s_j = np.arange(len(pts[j])) * ds * stride
        aj = runs[(j, i)][0]
        hi = rt.heading[i, a * stride : b * stride + 1 : stride]
        hj = rt.heading[j, nn[a : b + 1] * stride]
        cos = float(np.median(np.cos(hi - hj)))
        z0[i, j], z1[i, j] = s_i[a], s_i[b]
        if cos > 0.7 and not (rt.is_ped[i] ^ rt.is_ped[j]):
            off[i, j] = float(np.median(s_j[nn[a : b + 1]] - s_i[a : b + 1]))
            relation[i, j] = Relation.FOLLOW if (a == 0 and aj == 0) else Relation.MERGE
            if relation[i, j] == Relation.FOLLOW:
                z1[i, j] = s_i[b] if b < len(s_i) - 1 else rt.length_m[i]
        else:
            relation[i, j] = Relation.CROSS
        if rt.is_ped[i] != rt.is_ped[j]:
            prio[i, j] = -1 if rt.is_ped[i] else 1
        elif relation[i, j] in (Relation.CROSS, Relation.MERGE):
            ri, rj = rank[Maneuver(rt.maneuver[i])], rank[Maneuver(rt.maneuver[j])]
            if ri != rj:
                prio[i, j] = 1 if ri > rj else -1
            elif right_hand_priority:
                ui = np.array([np.cos(rt.heading[i, 0]), np.sin(rt.heading[i, 0])])
                uj = np.array([np.cos(rt.heading[j, 0]), np.sin(rt.heading[j, 0])])
                cross = ui[0] * uj[1] - ui[1] * uj[0]
                prio[i, j] = -1 if cross > 0.3 else (1 if cross < -0.3 else 0)
    return PairTable(relation=relation, zone_start_m=z0, zone_end_m=z1, offset_m=off, lateral_m=lat, priority=prio)


# --- families ------------------------------------------------------------------------------

_ARM_LENGTH_M: Final[float] = 88.0
_ARM_SEGMENTS: Final[int] = 4


@functools.lru_cache(maxsize=16)
def intersection_layout(lanes_ns: int, lanes_ew: int, lane_width_m: float) -> Layout:
    """4-way unsignalised intersection; arms east, north, west, south (``k = 0..3``).

    Each arm has ``lanes`` inbound and outbound lanes (``lanes_ew`` on the east/west arms).
    With one lane, lane 0 serves left/straight/right; with two, lane 0 left/straight and
    lane 1 straight/right. Connectors are cubic Beziers flagged ``is_intersection``; a crosswalk
    crosses every arm just outside the intersection box, walked both ways by pedestrians.
    """
    w = lane_width_m
    nl = [lanes_ew, lanes_ns, lanes_ew, lanes_ns]
    box = max(lanes_ns, lanes_ew) * w + 3.0
    cw0, cw1 = box + 0.5, box + 4.5
    r_arm = box + 5.5
    dirs = [np.array([np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)]).round(12) for k in range(4)]
    mb = _MapBuilder()
    inbound: list[list[list[int]]] = []
    outbound: list[list[list[int]]] = []
    for k in range(4):
        u, left = dirs[k], _rot90(dirs[k])
        ins, outs = [], []
        for j in range(nl[k]):
            off_in = (j + 0.5) * w * left  # inbound (heading -u) lanes lie on +left(u)
            lmark = "DOUBLE_SOLID_YELLOW" if j == 0 else "DASHED_WHITE"
            rmark = "SOLID_WHITE" if j == nl[k] - 1 else "DASHED_WHITE"
            ins.append(
                mb.chain(
                    (r_arm + _ARM_LENGTH_M) * u + off_in, r_arm * u + off_in, w, _ARM_SEGMENTS, left=lmark, right=rmark
                )
            )
            off_out = -(j + 0.5) * w * left
            outs.append(
                mb.chain(
                    r_arm * u + off_out, (r_arm + _ARM_LENGTH_M) * u + off_out, w, _ARM_SEGMENTS, left=lmark, right=rmark
                )
            )
        for j in range(nl[k] - 1):
            mb.neighbours(ins[j], ins[j + 1])
            mb.neighbours(outs[j], outs[j + 1])
        mb.neighbours(ins[0], outs[0][::-1], opposite=True)
        inbound.append(ins)
        outbound.append(outs)
        half = nl[k] * w
        mb.cw.append((np.stack([cw0 * u - (half + 0.5) * left, cw0 * u + (half + 0.5) * left]),
                      np.stack([cw1 * u - (half + 0.5) * left, cw1 * u + (half + 0.5) * left])))
    specs: list[_RouteSpec] = []
    group = 0
    entry_groups = []
    turn_target = {Maneuver.LEFT: 3, Maneuver.STRAIGHT: 2, Maneuver.RIGHT: 1}
    for k in range(4):
        for j in range(nl[k]):
            if nl[k] == 1:
                mans = [Maneuver.LEFT, Maneuver.STRAIGHT, Maneuver.RIGHT]
            else:
                mans = [Maneuver.LEFT, Maneuver.STRAIGHT] if j == 0 else [Maneuver.STRAIGHT, Maneuver.RIGHT]
            split = float(np.sum(np.linalg.norm(np.diff(np.concatenate(
                [mb.centers[i] for i in inbound[k][j]]), axis=0), axis=-1)))
            for man in mans:
                m = (k + turn_target[man]) % 4
                jj = 0 if man == Maneuver.LEFT else (nl[m] - 1 if man == Maneuver.RIGHT else min(j, nl[m] - 1))
                p0 = mb.centers[inbound[k][j][-1]][-1]
                p1 = mb.centers[outbound[m][jj][0]][0]
                conn = mb.lane(_bezier(p0, -dirs[k], p1, dirs[m]), w, inter=True)
                mb.succ.append((inbound[k][j][-1], conn))
                mb.succ.append((conn, outbound[m][jj][0]))
                specs.append(_route_from_lanes(mb, inbound[k][j] + [conn] + outbound[m][jj],
                                               maneuver=man, group=group, split_m=split))
            entry_groups.append(group)
            group += 1
    for m in range(4):
        for jj in range(nl[m]):
            specs.append(_route_from_lanes(mb, outbound[m][jj], group=group))
            group += 1
    for k in range(4):  # two walks per crosswalk, one each way, keep-right
        u, left = dirs[k], _rot90(dirs[k])
        half = nl[k] * w + 3.0
        for dist, sign in ((box + 1.5, 1.0), (box + 3.5, -1.0)):
            specs.append(_RouteSpec(points=_line(dist * u - sign * half * left, dist * u + sign * half * left, 1.0),
                                    lanes=[], is_ped=True, group=group))
            group += 1
    arms = [shapely.box(-r_arm, -r_arm, r_arm, r_arm)]
    for k in range(4):
        u, left = dirs[k], _rot90(dirs[k])
        half = nl[k] * w
        a, b = r_arm - 0.1, r_arm + _ARM_LENGTH_M
        arms.append(shapely.Polygon([a * u - half * left, b * u - half * left, b * u + half * left, a * u + half * left]))
    area = shapely.union_all(arms).simplify(0.01)
    mb.areas.append(np.asarray(area.exterior.coords)[:-1])
    rt = _route_table(specs)
    return Layout(kind=ScenarioKind.INTERSECTION, map=mb.build(), routes=rt, pairs=_pair_table(rt),
                  lane_width_m=w, num_lanes=max(lanes_ns, lanes_ew), entry_groups=np.array(entry_groups))


_HIGHWAY_SEG_M: Final[float] = 700.0 / 21
_HIGHWAY_SEGMENTS: Final[int] = 21


@functools.lru_cache(maxsize=16)
def highway_layout(num_lanes: int, lane_width_m: float, ramp: bool) -> Layout:
    """Straight one-way highway along ``+x`` (700 m), ``num_lanes`` lanes, optional on-ramp.

    The ramp enters from the right at an angle (a smooth 80 m curve over 14 m of lateral
    offset), becomes a 167 m acceleration lane beside lane 0 and ends; ramp vehicles must merge.
    """
    w = lane_width_m
    length = _HIGHWAY_SEG_M * _HIGHWAY_SEGMENTS
    mb = _MapBuilder()
    lanes = []
    for k in range(num_lanes):
        lm = "SOLID_YELLOW" if k == num_lanes - 1 else "DASHED_WHITE"
        rm = "SOLID_WHITE" if k == 0 else "DASHED_WHITE"
        lanes.append(mb.chain(np.array([0.0, k * w]), np.array([length, k * w]), w, _HIGHWAY_SEGMENTS, left=lm, right=rm))
    for k in range(num_lanes - 1):
        mb.neighbours(lanes[k + 1], lanes[k])
    ramp_kw: dict[str, float] = {}
    area_pts = [np.array([0.0, -0.5 * w]), np.array([length, -0.5 * w]),
                np.array([length, (num_lanes - 0.5) * w]), np.array([0.0, (num_lanes - 0.5) * w])]
    if ramp:
        i0, i1 = 9, 14  # acceleration lane over main segments [i0, i1)
        s0, s1 = i0 * _HIGHWAY_SEG_M, i1 * _HIGHWAY_SEG_M
        lat0 = -w - 14.0
        aux = mb.chain(np.array([s0, -w]), np.array([s1, -w]), w, i1 - i0, left="DASHED_WHITE", right="SOLID_WHITE")
        mb.neighbours([lanes[0][i] for i in range(i0, i1)], aux)
        xs = np.linspace(s0 - 80.0, s0, 41)
        ys = -w + (lat0 + w) * 0.5 * (1 + np.cos(np.pi * (xs - xs[0]) / 80.0))
        curve = np.stack([xs, ys], axis=-1)
        r0 = mb.lane(curve[:21], w, right="SOLID_WHITE")
        r1 = mb.lane(curve[20:], w, right="SOLID_WHITE")
        mb.succ.extend([(r0, r1), (r1, aux[0])])
        ramp_kw = dict(ramp_start_m=float(xs[0]), ramp_end_m=s0, aux_end_m=s1, ramp_lateral_m=lat0)
        area_pts = [area_pts[0], np.array([s0, -0.5 * w]), np.array([s0, -1.5 * w]), np.array([s1, -1.5 * w]),
                    np.array([s1 + 30.0, -0.5 * w]), *area_pts[1:]]
        mb.areas.append(np.concatenate([curve - [0.0, 0.5 * w], (curve + [0.0, 0.5 * w])[::-1]]))
    mb.areas.append(np.array(area_pts))
    rt = _route_table([_route_from_lanes(mb, lanes[0], group=0)])
    return Layout(kind=ScenarioKind.HIGHWAY, map=mb.build(), routes=rt, pairs=_pair_table(rt), lane_width_m=w,
                  num_lanes=num_lanes, entry_groups=np.array([0]), **ramp_kw)


_STREET_SEG_M: Final[float] = 30.0
_STREET_SEGMENTS: Final[int] = 8


@functools.lru_cache(maxsize=16)
def street_layout(lane_width_m: float, crosswalk_x_m: float = 150.0) -> Layout:
    """Straight two-way street along ``x`` (240 m), one lane each way, a crosswalk at ``crosswalk_x_m``.

    Route 0 runs ``+x`` on the right lane (``y = -w/2``), route 1 runs ``-x`` (``y = +w/2``); the
    centre line is dashed yellow (passing allowed). Routes 2 and 3 walk the crosswalk.
    """
    w = lane_width_m
    length = _STREET_SEG_M * _STREET_SEGMENTS
    mb = _MapBuilder()
    east = mb.chain(np.array([0.0, -0.5 * w]), np.array([length, -0.5 * w]), w, _STREET_SEGMENTS,
                    left="DASHED_YELLOW", right="SOLID_WHITE")
    west = mb.chain(np.array([length, 0.5 * w]), np.array([0.0, 0.5 * w]), w, _STREET_SEGMENTS,
                    left="DASHED_YELLOW", right="SOLID_WHITE")
    mb.neighbours(east, west[::-1], opposite=True)
    xc = crosswalk_x_m
    mb.cw.append((np.array([[xc - 2.0, -w - 0.5], [xc - 2.0, w + 0.5]]), np.array([[xc + 2.0, -w - 0.5], [xc + 2.0, w + 0.5]])))
    mb.areas.append(np.array([[0.0, -w], [length, -w], [length, w], [0.0, w]]))
    specs = [
        _route_from_lanes(mb, east, group=0),
        _route_from_lanes(mb, west, group=1),
        _RouteSpec(points=_line(np.array([xc - 1.0, -w - 3.0]), np.array([xc - 1.0, w + 3.0]), 1.0), lanes=[],
                   is_ped=True, group=2),
        _RouteSpec(points=_line(np.array([xc + 1.0, w + 3.0]), np.array([xc + 1.0, -w - 3.0]), 1.0), lanes=[],
                   is_ped=True, group=3),
    ]
    rt = _route_table(specs)
    pt = _pair_table(rt)
    for i, j in ((0, 1), (1, 0)):  # the two lanes run opposite beside each other
        pt.relation[i, j] = Relation.OPPOSITE
        pt.offset_m[i, j] = length
        pt.lateral_m[i, j] = w
        pt.zone_start_m[i, j], pt.zone_end_m[i, j] = 0.0, length
        pt.priority[i, j] = 0
    return Layout(kind=ScenarioKind.STREET, map=mb.build(), routes=rt, pairs=pt, lane_width_m=w, num_lanes=1,
                  entry_groups=np.array([0, 1]), crosswalk_s_m=xc)
