"""Road layouts of the synthetic traffic families (intersection, highway, street).

A :class:`Layout` holds, in a local metric frame,

* the vector map as a :class:`~mind.data.scenario.ScenarioMap` (AV2 semantics: lane segments of
  10-40 m chained by successors, left/right boundaries, neighbours, mark types, crosswalks,
  drivable areas);
* the driver tables of :mod:`mind.data.synthetic.route_tables`: a :class:`RouteTable` (every
  route an agent can follow, densely sampled) and a :class:`PairTable` (how every ordered pair of
  routes interacts, and the right of way).

The maps are drawn with :class:`~mind.data.synthetic.map_builder.MapBuilder`.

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
from typing import Final

import numpy as np
import shapely

from mind.data.scenario import ScenarioMap
from mind.data.synthetic.map_builder import MapBuilder, bezier, line_points, rot90
from mind.data.synthetic.route_tables import (
    Maneuver,
    PairTable,
    Relation,
    RouteSpec,
    RouteTable,
    pair_table,
    route_table,
)
from mind.types import ScenarioKind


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


def _route_from_lanes(builder: MapBuilder, lanes: list[int], **kw) -> RouteSpec:
    pts = [builder.centers[lanes[0]]] + [builder.centers[i][1:] for i in lanes[1:]]
    return RouteSpec(points=np.concatenate(pts), lanes=lanes, **kw)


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
    mb = MapBuilder()
    inbound: list[list[list[int]]] = []
    outbound: list[list[list[int]]] = []
    for k in range(4):
        u, left = dirs[k], rot90(dirs[k])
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
    specs: list[RouteSpec] = []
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
                conn = mb.lane(bezier(p0, -dirs[k], p1, dirs[m]), w, inter=True)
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
        u, left = dirs[k], rot90(dirs[k])
        half = nl[k] * w + 3.0
        for dist, sign in ((box + 1.5, 1.0), (box + 3.5, -1.0)):
            specs.append(RouteSpec(points=line_points(dist * u - sign * half * left, dist * u + sign * half * left, 1.0),
                                    lanes=[], is_ped=True, group=group))
            group += 1
    arms = [shapely.box(-r_arm, -r_arm, r_arm, r_arm)]
    for k in range(4):
        u, left = dirs[k], rot90(dirs[k])
        half = nl[k] * w
        a, b = r_arm - 0.1, r_arm + _ARM_LENGTH_M
        arms.append(shapely.Polygon([a * u - half * left, b * u - half * left, b * u + half * left, a * u + half * left]))
    area = shapely.union_all(arms).simplify(0.01)
    mb.areas.append(np.asarray(area.exterior.coords)[:-1])
    rt = route_table(specs)
    return Layout(kind=ScenarioKind.INTERSECTION, map=mb.build(), routes=rt, pairs=pair_table(rt),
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
    mb = MapBuilder()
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
    rt = route_table([_route_from_lanes(mb, lanes[0], group=0)])
    return Layout(kind=ScenarioKind.HIGHWAY, map=mb.build(), routes=rt, pairs=pair_table(rt), lane_width_m=w,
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
    mb = MapBuilder()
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
        RouteSpec(points=line_points(np.array([xc - 1.0, -w - 3.0]), np.array([xc - 1.0, w + 3.0]), 1.0), lanes=[],
                   is_ped=True, group=2),
        RouteSpec(points=line_points(np.array([xc + 1.0, w + 3.0]), np.array([xc + 1.0, -w - 3.0]), 1.0), lanes=[],
                   is_ped=True, group=3),
    ]
    rt = route_table(specs)
    pt = pair_table(rt)
    for i, j in ((0, 1), (1, 0)):  # the two lanes run opposite beside each other
        pt.relation[i, j] = Relation.OPPOSITE
        pt.offset_m[i, j] = length
        pt.lateral_m[i, j] = w
        pt.zone_start_m[i, j], pt.zone_end_m[i, j] = 0.0, length
        pt.priority[i, j] = 0
    return Layout(kind=ScenarioKind.STREET, map=mb.build(), routes=rt, pairs=pt, lane_width_m=w, num_lanes=1,
                  entry_groups=np.array([0, 1]), crosswalk_s_m=xc)
