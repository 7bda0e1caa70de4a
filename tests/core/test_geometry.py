"""Plane geometry: oriented-box overlap and distance (constructed cases, a comparison with shapely) and frames."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from mind.core.geometry import (
    box_corners,
    box_distance,
    boxes_overlap,
    contact_points,
    from_frame,
    rotate_covs,
    state_from_frame,
    state_to_frame,
    to_frame,
)

CAR = np.array([4.0, 2.0])


@pytest.mark.parametrize(
    ("centre_b", "heading_b", "overlap", "distance"),
    [
        ((3.0, 0.5), 0.0, True, 0.0),  # overlapping
        ((4.0, 2.0), 0.0, False, 0.0),  # touching corners only
        ((4.0, 0.0), 0.0, False, 0.0),  # touching edges only
        ((10.0, 0.0), 0.0, False, 6.0),  # far apart along x
        ((0.0, 0.0), np.pi / 2, True, 0.0),  # crossing, no corner inside the other
        # rotated 45°: its corner points at the first box's right edge (x = 2), the closest point
        # of the diamond is its leftmost corner at cx - (2 + 1) / sqrt(2)
        ((2.0 + 3.0 / np.sqrt(2) + 0.1, 0.0), np.pi / 4, False, 0.1),
        ((2.0 + 3.0 / np.sqrt(2) - 0.1, 0.0), np.pi / 4, True, 0.0),
    ],
    ids=["overlap", "corner-touch", "edge-touch", "far", "cross", "rot45-near-miss", "rot45-hit"],
)
def test_constructed_cases(centre_b, heading_b, overlap, distance) -> None:
    got = boxes_overlap(np.zeros(2), 0.0, CAR, np.asarray(centre_b), heading_b, CAR)
    assert bool(got) is overlap
    assert float(box_distance(np.zeros(2), 0.0, CAR, np.asarray(centre_b), heading_b, CAR)) == pytest.approx(
        distance, abs=1e-9
    )


def test_corners_counter_clockwise() -> None:
    c = box_corners(np.array([1.0, 2.0]), np.pi / 2, CAR)
    np.testing.assert_allclose(c, [[0.0, 4.0], [0.0, 0.0], [2.0, 0.0], [2.0, 4.0]], atol=1e-12)


def test_random_boxes_match_shapely() -> None:
    rng = np.random.default_rng(7)
    n = 200
    ca = rng.uniform(-3, 3, (n, 2))
    cb = rng.uniform(-3, 3, (n, 2))
    ha, hb = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    sa, sb = rng.uniform(0.3, 5.0, (n, 2)), rng.uniform(0.3, 5.0, (n, 2))
    got = boxes_overlap(ca, ha, sa, cb, hb, sb)  # vectorised over the 200 pairs
    dist = box_distance(ca, ha, sa, cb, hb, sb)
    pa, pb = box_corners(ca, ha, sa), box_corners(cb, hb, sb)
    want = np.array([Polygon(pa[i]).intersection(Polygon(pb[i])).area > 1e-9 for i in range(n)])
    want_d = np.array([Polygon(pa[i]).distance(Polygon(pb[i])) for i in range(n)])
    assert 30 < want.sum() < 170  # both outcomes are well represented
    np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(dist, want_d, atol=1e-9)


def test_broadcast_over_pairs_and_time() -> None:
    """Ego ``[T]`` against agents ``[A, T]`` in one call equals the pairwise loop."""
    rng = np.random.default_rng(1)
    t, a = 6, 5
    e_xy, e_h = rng.uniform(-2, 2, (t, 2)), rng.uniform(-3, 3, t)
    a_xy, a_h = rng.uniform(-4, 4, (a, t, 2)), rng.uniform(-3, 3, (a, t))
    a_size = rng.uniform(0.5, 4, (a, 2))
    got = boxes_overlap(e_xy[None], e_h[None], CAR, a_xy, a_h, a_size[:, None])
    for i in range(a):
        for k in range(t):
            assert got[i, k] == boxes_overlap(e_xy[k], e_h[k], CAR, a_xy[i, k], a_h[i, k], a_size[i])


def test_contact_point_of_rear_end() -> None:
    """A car whose front corners poke into the rear of another: contact at the rear edge."""
    c = contact_points(np.zeros(2), 0.0, CAR, np.array([-3.8, 0.0]), 0.0, CAR)
    np.testing.assert_allclose(c, [-1.9, 0.0], atol=1e-9)


def test_frames_round_trip_and_broadcast_over_origins():
    rng = np.random.default_rng(3)
    pts = rng.normal(0.0, 30.0, (4, 7, 2))
    origins = np.concatenate([rng.normal(0.0, 50.0, (4, 1, 2)), rng.uniform(-np.pi, np.pi, (4, 1, 1))], -1)
    local = to_frame(pts, origins)
    np.testing.assert_allclose(from_frame(local, origins), pts, atol=1e-9)
    # one origin at a time gives the same as the broadcast call; distances are kept
    for k in range(4):
        np.testing.assert_array_equal(to_frame(pts[k], origins[k, 0]), local[k])
    np.testing.assert_allclose(np.linalg.norm(local[:, 1:] - local[:, :-1], axis=-1),
                               np.linalg.norm(pts[:, 1:] - pts[:, :-1], axis=-1), atol=1e-9)
    # the origin itself maps to (0, 0); a point straight ahead of it lies on the +x axis
    o = np.array([2.0, -1.0, 0.5])
    ahead = o[:2] + 3.0 * np.array([np.cos(o[2]), np.sin(o[2])])
    np.testing.assert_allclose(to_frame(np.stack([o[:2], ahead]), o), [[0.0, 0.0], [3.0, 0.0]], atol=1e-12)
    state = np.array([5.0, 1.0, 7.0, 3.0, 0.5, -0.1])
    back = state_from_frame(state_to_frame(state, o), o)
    np.testing.assert_allclose(back[[0, 1, 2, 4, 5]], state[[0, 1, 2, 4, 5]], atol=1e-12)
    assert abs((back[3] - state[3] + np.pi) % (2 * np.pi) - np.pi) < 1e-12
    cov = np.array([[4.0, 0.0], [0.0, 1.0]])
    turned = rotate_covs(cov, np.pi / 2)
    np.testing.assert_allclose(turned, [[1.0, 0.0], [0.0, 4.0]], atol=1e-12)
