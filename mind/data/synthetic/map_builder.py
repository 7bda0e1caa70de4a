"""Building blocks of the synthetic road maps: straight and curved centerlines, and a map builder.

:class:`MapBuilder` collects lanes (a centerline with boundaries at half the width on either
side), successors, neighbours, crosswalks and drivable areas, then builds an AV2-schema
:class:`~mind.data.scenario.ScenarioMap`. Coordinates are metres in the layout's local frame.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from mind.data.scenario import Crosswalks, LaneGraph, Polylines, ScenarioMap
from mind.types import LaneType


def left_normals(points: np.ndarray) -> np.ndarray:
    tangent = np.gradient(points, axis=0)
    tangent /= np.linalg.norm(tangent, axis=-1, keepdims=True)
    return np.stack([-tangent[:, 1], tangent[:, 0]], axis=-1)



def line_points(p0: np.ndarray, p1: np.ndarray, step_m: float = 2.0) -> np.ndarray:
    n = max(int(np.ceil(np.linalg.norm(p1 - p0) / step_m)), 1) + 1
    u = np.linspace(0.0, 1.0, n)[:, None]
    return p0[None] * (1 - u) + p1[None] * u



def bezier(p0: np.ndarray, t0: np.ndarray, p1: np.ndarray, t1: np.ndarray, n: int = 24) -> np.ndarray:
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


def split_line(p0: np.ndarray, p1: np.ndarray, num: int) -> list[tuple[np.ndarray, np.ndarray]]:
    u = np.linspace(0.0, 1.0, num + 1)
    pts = p0[None] * (1 - u[:, None]) + p1[None] * u[:, None]
    return [(pts[i], pts[i + 1]) for i in range(num)]


def rot90(v: np.ndarray) -> np.ndarray:
    return np.array([-v[1], v[0]])


class MapBuilder:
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
        normals = left_normals(center)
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
        ids = [self.lane(line_points(a, b), width, left=left, right=right) for a, b in split_line(p0, p1, num)]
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
