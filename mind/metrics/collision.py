"""Oriented-box geometry for collision checks, vectorised over any leading dimensions.

A box is given by its centre ``[..., 2]`` (metres), heading ``[...]`` (radians, the direction of
its length axis) and size ``[..., 2]`` = (length, width) in metres (see
:func:`mind.types.box_sizes`). All functions broadcast their arguments against each other, so one
call checks e.g. the ego ``[T, 1]`` against every agent ``[T, A]`` at every step.

Overlap means an intersection of positive area: two boxes that only touch along an edge or at a
corner do not overlap (the separating-axis test uses a strict inequality with a tolerance of
``OVERLAP_TOL_M``).
"""

from __future__ import annotations

from typing import Final

import numpy as np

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
