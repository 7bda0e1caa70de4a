"""Route and conflict tables of a layout: what a driver looks up at every step.

A :class:`RouteTable` holds every route an agent can follow (a chain of lanes for vehicles, a
walk along a crosswalk for pedestrians), densely sampled every ``ds_m`` metres with heading,
curvature and a braking-aware curvature speed limit. A :class:`PairTable` says, for every
ordered pair of routes, how they interact (follow on a shared lane, merge, cross, run opposite
on a two-way road), the arc-length interval of the conflict zone on the first route, the
arc-length offset that maps positions between shared routes, and the right of way. Both are
built once per cached layout (:func:`route_table`, :func:`pair_table`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from enum import IntEnum
from typing import Final

import numpy as np
from scipy.spatial import cKDTree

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


def resample(points: np.ndarray, step_m: float) -> np.ndarray:
    """Resample a polyline ``[P, 2]`` every ``step_m`` of arc length from its start.

    The spacing is exact, so routes sharing a prefix share its samples; the last sample lies
    within ``step_m`` of the end.
    """
    seg = np.linalg.norm(np.diff(points, axis=0), axis=-1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.arange(int(np.floor(cum[-1] / step_m + 1e-9)) + 1) * step_m
    return np.stack([np.interp(u, cum, points[:, 0]), np.interp(u, cum, points[:, 1])], axis=-1)


@dataclass
class RouteSpec:
    points: np.ndarray
    lanes: list[int]
    is_ped: bool = False
    maneuver: Maneuver = Maneuver.NONE
    group: int = -1
    split_m: float = float("inf")


def route_table(specs: list[RouteSpec], ds: float = ROUTE_DS_M) -> RouteTable:
    dense = [resample(s.points, ds) for s in specs]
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


def first_run(mask: np.ndarray) -> tuple[int, int]:
    idx = np.flatnonzero(mask)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    end = idx[breaks[0]] if len(breaks) else idx[-1]
    return int(idx[0]), int(end)


def pair_table(rt: RouteTable, *, right_hand_priority: bool = True) -> PairTable:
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
    # the zone threshold of a pair depends only on whether each route is a walkway: route j's tree is
    # queried once with the points of every route of each kind (a point's answer does not depend on
    # the others queried with it), then split per route i
    kinds = [np.flatnonzero(rt.is_ped == ped) for ped in (False, True)]
    found: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    for j in range(r):
        for rows in kinds:
            if len(rows) == 0:
                continue
            ped_i = bool(rt.is_ped[rows[0]])
            margin = VEH_PED_ZONE_MARGIN_M if (ped_i or rt.is_ped[j]) else VEH_VEH_ZONE_MARGIN_M
            thr = 0.5 * (width[rows[0]] + width[j]) + margin
            dist, nn = trees[j].query(np.concatenate([pts[i] for i in rows]), distance_upper_bound=thr)
            cuts = np.cumsum([len(pts[i]) for i in rows])[:-1]
            for i, d, n in zip(rows, np.split(dist, cuts), np.split(nn, cuts)):
                found[(int(i), j)] = (d, n)
    for i in range(r):
        for j in range(r):
            if rt.is_ped[i] and rt.is_ped[j] and i != j:
                continue
            dist, nn = found[(i, j)]
            close = np.isfinite(dist)
            if i == j:
                close[:] = True
            if close.any():
                a, b = first_run(close)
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
