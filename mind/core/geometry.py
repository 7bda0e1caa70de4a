"""Plane geometry shared by every stage: frames, polylines and oriented boxes (numpy, vectorised).

**Frames.** A frame is ``origin = (x, y, yaw)`` in the map frame; :func:`to_frame` /
:func:`from_frame` move points into / out of it, :func:`rotate_covs` turns 2x2 covariances, and
:func:`state_to_frame` / :func:`state_from_frame` move ego states ``[..., 6]``
(:class:`~mind.core.state.S`). Origins broadcast against the points' leading axes (one frame per
batch entry).

**Polylines.** ``[P, 2]`` metres; :class:`Route` is one with its arc length; projection onto it
(:func:`project_to_polyline`), interpolation, resampling and straight extension.

**Boxes.** A box is given by its centre ``[..., 2]`` (metres), heading ``[...]`` (radians, the
direction of its length axis) and size ``[..., 2]`` = (length, width) in metres (see
:func:`mind.types.box_sizes`). All functions broadcast their arguments against each other, so one
call checks e.g. the ego ``[T, 1]`` against every agent ``[T, A]`` at every step. Overlap means an
intersection of positive area: two boxes that only touch along an edge or at a corner do not
overlap (the separating-axis test uses a strict inequality with a tolerance of ``OVERLAP_TOL_M``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from mind.core.state import S
from mind.types import wrap_angle

# ------------------------------------------------------------------------------------------------
# frames
# ------------------------------------------------------------------------------------------------


def to_frame(points: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Map-frame points ``[..., 2]`` into the frame ``origin = (x, y, yaw)`` (``origin [..., 3]``
    broadcasts against the points' leading axes)."""
    origin = np.asarray(origin, dtype=np.float64)
    c, s = np.cos(origin[..., 2]), np.sin(origin[..., 2])
    d = np.asarray(points, dtype=np.float64) - origin[..., :2]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)


def from_frame(points: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Points ``[..., 2]`` in the frame ``origin`` back into the map frame (``origin [..., 3]``
    broadcasts against the points' leading axes, one frame per batch entry)."""
    origin = np.asarray(origin, dtype=np.float64)
    c, s = np.cos(origin[..., 2]), np.sin(origin[..., 2])
    p = np.asarray(points, dtype=np.float64)
    return np.stack([c * p[..., 0] - s * p[..., 1], s * p[..., 0] + c * p[..., 1]], -1) + origin[..., :2]


def rotate_covs(covs: np.ndarray, yaw: float) -> np.ndarray:
    """Rotate covariances ``[..., 2, 2]`` by ``yaw`` (frame -> map)."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return rot @ covs @ rot.T


def state_to_frame(state: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Ego state(s) ``[..., 6]`` into the frame ``origin`` (position and yaw change)."""
    out = np.array(state, dtype=np.float64, copy=True)
    out[..., [S.X, S.Y]] = to_frame(out[..., [S.X, S.Y]], origin)
    out[..., S.YAW] = wrap_angle(out[..., S.YAW] - origin[2])
    return out


def state_from_frame(state: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Ego state(s) ``[..., 6]`` in the frame ``origin`` back into the map frame."""
    out = np.array(state, dtype=np.float64, copy=True)
    out[..., [S.X, S.Y]] = from_frame(out[..., [S.X, S.Y]], origin)
    out[..., S.YAW] = wrap_angle(out[..., S.YAW] + origin[2])
    return out


# ------------------------------------------------------------------------------------------------
# polylines
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Route:
    """A route polyline.

    Attributes:
        points: float64 ``[P, 2]`` metres, map frame, ``P >= 2``, no repeated points.
        arc_length: float64 ``[P]`` metres from the first point.
        lane_indices: int64 ``[R]`` lane-graph indices the route follows (empty when not map-matched).
    """

    points: np.ndarray
    arc_length: np.ndarray
    lane_indices: np.ndarray

    @staticmethod
    def from_points(points: np.ndarray, lane_indices: np.ndarray | None = None) -> Route:
        pts = dedupe_points(np.asarray(points, dtype=np.float64))
        if len(pts) < 2:
            raise ValueError(f"a route needs at least 2 distinct points, got {len(pts)}")
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        lanes = np.zeros(0, dtype=np.int64) if lane_indices is None else np.asarray(lane_indices, dtype=np.int64)
        return Route(points=pts, arc_length=s, lane_indices=lanes)

    @property
    def length_m(self) -> float:
        return float(self.arc_length[-1])

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length and signed lateral offset (left positive) of ``points [..., 2]``."""
        return project_to_polyline(points, self.points, self.arc_length)


def polyline_length(points: np.ndarray) -> float:
    """Length of a polyline ``[P, 2]`` (0 for fewer than 2 points), metres."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=-1).sum()) if len(points) > 1 else 0.0


def dedupe_points(points: np.ndarray, min_spacing_m: float = 1e-3) -> np.ndarray:
    """Drop consecutive points closer than ``min_spacing_m`` to the previous kept one (vectorised
    approximation: compares consecutive points). ``[P, 2] -> [P', 2]``."""
    if len(points) < 2:
        return points
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], step > min_spacing_m])
    return points[keep]


def segment_feet(points: np.ndarray, seg_start: np.ndarray, seg_vec: np.ndarray,
                 min_len2_m2: float = 1e-18) -> tuple[np.ndarray, np.ndarray]:
    """Where points fall on segments: the one projection every polyline query here is built on.

    Args:
        points: ``[..., 2]``; seg_start / seg_vec: ``[..., 2]`` segment start and ``end - start``,
            broadcast against the points (e.g. points ``[N, 1, 2]`` against segments ``[S, 2]``).
        min_len2_m2: floor on the squared segment length (degenerate segments).
    Returns:
        ``(t, len2)``: the foot's parameter in ``[0, 1]`` (foot = ``seg_start + t * seg_vec``) and the
        floored squared segment length, both of the broadcast shape without the last axis.
    """
    len2 = np.maximum(np.sum(seg_vec * seg_vec, -1), min_len2_m2)
    t = np.clip(np.sum((points - seg_start) * seg_vec, -1) / len2, 0.0, 1.0)
    return t, len2


def project_to_polyline(
    points: np.ndarray, polyline: np.ndarray, arc_length: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Project points onto one polyline (nearest point over all segments).

    Args:
        points: ``[..., 2]``.
        polyline: ``[P, 2]``, ``P >= 2``.
        arc_length: ``[P]`` cumulative length.
    Returns:
        ``(s [...], lateral [...])``: arc length of the foot point and signed lateral offset
        (positive to the left of the direction of travel), metres.
    """
    p = np.asarray(points, dtype=np.float64)[..., None, :]  # [..., 1, 2]
    a, b = polyline[:-1], polyline[1:]  # [S, 2]
    ab = b - a
    t, seg_len2 = segment_feet(p, a, ab)  # [..., S]
    foot = a + t[..., None] * ab
    d2 = np.sum((p - foot) ** 2, -1)
    k = np.argmin(d2, axis=-1)  # [...]
    tk = np.take_along_axis(t, k[..., None], -1)[..., 0]
    s = arc_length[k] + tk * np.sqrt(seg_len2[k])
    rel = p[..., 0, :] - np.take_along_axis(foot, k[..., None, None].repeat(2, -1), -2)[..., 0, :]
    cross = ab[k, 0] * rel[..., 1] - ab[k, 1] * rel[..., 0]
    lateral = np.sign(cross) * np.sqrt(np.take_along_axis(d2, k[..., None], -1)[..., 0])
    return s, lateral


def interpolate_polyline(
    polylines: np.ndarray, arc_lengths: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and tangent headings at arc lengths ``s`` on a batch of polylines.

    Args:
        polylines: ``[N, M, 2]`` (each row strictly increasing arc length).
        arc_lengths: ``[N, M]``.
        s: ``[N]`` metres, clipped to each polyline's range.
    Returns:
        ``(xy [N, 2], heading [N])``.
    """
    m = polylines.shape[1]
    s = np.clip(s, arc_lengths[:, 0], arc_lengths[:, -1])
    k = np.clip(np.sum(arc_lengths <= s[:, None], axis=1) - 1, 0, m - 2)  # segment index [N]
    rows = np.arange(len(s))
    p0, p1 = polylines[rows, k], polylines[rows, k + 1]
    s0, s1 = arc_lengths[rows, k], arc_lengths[rows, k + 1]
    frac = np.clip((s - s0) / np.maximum(s1 - s0, 1e-12), 0.0, 1.0)
    d = p1 - p0
    return p0 + frac[:, None] * d, np.arctan2(d[:, 1], d[:, 0])


def resample_polyline(points: np.ndarray, num_points: int) -> np.ndarray:
    """Resample one polyline ``[P, 2]`` to ``num_points`` vertices equally spaced in arc length."""
    pts = dedupe_points(points)
    if len(pts) < 2:
        raise ValueError("cannot resample a polyline with fewer than 2 distinct points")
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    u = np.linspace(0.0, s[-1], num_points)
    return np.stack([np.interp(u, s, pts[:, 0]), np.interp(u, s, pts[:, 1])], axis=-1)


def extend_straight(points: np.ndarray, length_m: float, backward_m: float = 0.0) -> np.ndarray:
    """Append a straight segment of ``length_m`` along the last direction (and prepend ``backward_m``
    along the first direction reversed). ``[P, 2] -> [P + 1 or 2, 2]``."""
    pts = dedupe_points(points)
    d_end = pts[-1] - pts[-2]
    d_end = d_end / max(np.linalg.norm(d_end), 1e-12)
    out = [pts, (pts[-1] + length_m * d_end)[None]]
    if backward_m > 0:
        d0 = pts[1] - pts[0]
        d0 = d0 / max(np.linalg.norm(d0), 1e-12)
        out.insert(0, (pts[0] - backward_m * d0)[None])
    return np.concatenate(out)


# ------------------------------------------------------------------------------------------------
# oriented boxes
# ------------------------------------------------------------------------------------------------

OVERLAP_TOL_M: Final[float] = 1e-9

# corner signs (length axis, width axis), counter-clockwise from front-left
_CORNER_SIGNS: Final[np.ndarray] = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


def _axes(headings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit length axis and width axis, each ``[..., 2]``."""
    c, s = np.cos(headings), np.sin(headings)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def box_corners(centres: np.ndarray, headings: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Corners of oriented boxes.

    Args:
        centres: ``[..., 2]`` metres.
        headings: ``[...]`` radians.
        sizes: ``[..., 2]`` (length, width) metres.
    Returns:
        ``[..., 4, 2]`` corners counter-clockwise from front-left.
    """
    centres, headings, sizes = np.broadcast_arrays(
        np.asarray(centres, dtype=np.float64),
        np.asarray(headings, dtype=np.float64)[..., None],
        np.asarray(sizes, dtype=np.float64),
    )
    u, w = _axes(headings[..., 0])
    half = sizes / 2.0
    offs = _CORNER_SIGNS[:, 0, None] * (half[..., None, 0:1] * u[..., None, :]) + _CORNER_SIGNS[:, 1, None] * (
        half[..., None, 1:2] * w[..., None, :]
    )
    return centres[..., None, :] + offs


def boxes_overlap(
    centre_a: np.ndarray,
    heading_a: np.ndarray,
    size_a: np.ndarray,
    centre_b: np.ndarray,
    heading_b: np.ndarray,
    size_b: np.ndarray,
) -> np.ndarray:
    """Separating-axis test for pairs of oriented rectangles.

    Args:
        centre_a, centre_b: ``[..., 2]`` metres.
        heading_a, heading_b: ``[...]`` radians.
        size_a, size_b: ``[..., 2]`` (length, width) metres.
    Returns:
        bool ``[...]`` (broadcast shape): True where the boxes intersect with positive area.
    """
    ua, wa = _axes(np.asarray(heading_a, dtype=np.float64))
    ub, wb = _axes(np.asarray(heading_b, dtype=np.float64))
    ha = np.asarray(size_a, dtype=np.float64) / 2.0
    hb = np.asarray(size_b, dtype=np.float64) / 2.0
    d = np.asarray(centre_b, dtype=np.float64) - np.asarray(centre_a, dtype=np.float64)
    separated = None
    for axis in (ua, wa, ub, wb):
        ra = ha[..., 0] * np.abs(np.sum(ua * axis, -1)) + ha[..., 1] * np.abs(np.sum(wa * axis, -1))
        rb = hb[..., 0] * np.abs(np.sum(ub * axis, -1)) + hb[..., 1] * np.abs(np.sum(wb * axis, -1))
        gap = np.abs(np.sum(d * axis, -1)) >= ra + rb - OVERLAP_TOL_M
        separated = gap if separated is None else separated | gap
    return ~separated


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``[..., 2]`` to segments ``a -> b`` ``[..., 2]``; returns ``[...]``."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-18), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def box_distance(
    centre_a: np.ndarray,
    heading_a: np.ndarray,
    size_a: np.ndarray,
    centre_b: np.ndarray,
    heading_b: np.ndarray,
    size_b: np.ndarray,
) -> np.ndarray:
    """Exact Euclidean distance between oriented rectangles (0 where they overlap).

    For two disjoint convex polygons the distance is attained between a vertex of one and an edge
    of the other, so it is the minimum over the 2 x 4 x 4 vertex-edge distances.

    Args:
        as :func:`boxes_overlap`.
    Returns:
        float ``[...]`` metres.
    """
    ca = box_corners(centre_a, heading_a, size_a)  # [..., 4, 2]
    cb = box_corners(centre_b, heading_b, size_b)
    ca, cb = np.broadcast_arrays(ca, cb)
    ea0, ea1 = ca, np.roll(ca, -1, axis=-2)  # edges [..., 4, 2]
    eb0, eb1 = cb, np.roll(cb, -1, axis=-2)
    d_ab = _point_segment_distance(ca[..., :, None, :], eb0[..., None, :, :], eb1[..., None, :, :])
    d_ba = _point_segment_distance(cb[..., :, None, :], ea0[..., None, :, :], ea1[..., None, :, :])
    dist = np.minimum(d_ab.min(axis=(-1, -2)), d_ba.min(axis=(-1, -2)))
    overlap = boxes_overlap(centre_a, heading_a, size_a, centre_b, heading_b, size_b)
    return np.where(overlap, 0.0, dist)


def points_in_boxes(points: np.ndarray, centres: np.ndarray, headings: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Whether points ``[..., 2]`` lie inside (or on) boxes ``[...]``; returns bool ``[...]``."""
    u, w = _axes(np.asarray(headings, dtype=np.float64))
    d = np.asarray(points, dtype=np.float64) - np.asarray(centres, dtype=np.float64)
    half = np.asarray(sizes, dtype=np.float64) / 2.0
    return (np.abs(np.sum(d * u, -1)) <= half[..., 0] + 1e-9) & (np.abs(np.sum(d * w, -1)) <= half[..., 1] + 1e-9)


def contact_points(
    centre_a: np.ndarray,
    heading_a: np.ndarray,
    size_a: np.ndarray,
    centre_b: np.ndarray,
    heading_b: np.ndarray,
    size_b: np.ndarray,
) -> np.ndarray:
    """Approximate contact point of two boxes: the mean of all corners of either box lying inside the
    other; where no corner lies inside (a cross-shaped overlap or no overlap), the midpoint of the
    centres.

    Returns:
        float ``[..., 2]`` metres.
    """
    ca = box_corners(centre_a, heading_a, size_a)  # [..., 4, 2]
    cb = box_corners(centre_b, heading_b, size_b)
    ca, cb = np.broadcast_arrays(ca, cb)
    expand = (lambda x: np.asarray(x)[..., None], lambda x: np.asarray(x)[..., None, :])
    a_in_b = points_in_boxes(ca, expand[1](centre_b), expand[0](heading_b), expand[1](size_b))  # [..., 4]
    b_in_a = points_in_boxes(cb, expand[1](centre_a), expand[0](heading_a), expand[1](size_a))
    inside = np.concatenate([a_in_b, b_in_a], axis=-1)  # [..., 8]
    pts = np.concatenate([ca, cb], axis=-2)  # [..., 8, 2]
    count = inside.sum(-1)
    mean = np.sum(pts * inside[..., None], axis=-2) / np.maximum(count, 1)[..., None]
    mid = (np.asarray(centre_a, dtype=np.float64) + np.asarray(centre_b, dtype=np.float64)) / 2.0
    mid = np.broadcast_to(mid, mean.shape)
    return np.where((count > 0)[..., None], mean, mid)
