"""Lane paths of a map (chains of successor lanes, enumerated once per map) and the batched
polyline geometry the hypotheses run along them (projection, interpolation, arc length)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mind.core.geometry import segment_feet
from mind.data.scenario import LaneGraph
from mind.planning.model_based.config import ModelBasedConfig


@dataclass(frozen=True)
class LanePaths:
    """Lane paths of a map: chains of successor lanes as padded polylines (map frame).

    Attributes:
        lane_xy: float64 ``[L, P, 2]`` resampled centerlines.
        path_start: int64 ``[Np]`` first lane of each path.
        points: float64 ``[Np, M, 2]`` path polylines (``M = path_depth * P``; shorter paths are
            continued straight); arc: float64 ``[Np, M]`` cumulative length.
        by_lane: int64 ``[L, max_paths_per_lane]`` path indices starting at each lane (``-1`` pad).
    """

    lane_xy: np.ndarray
    path_start: np.ndarray
    points: np.ndarray
    arc: np.ndarray
    by_lane: np.ndarray


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative length ``[..., M]`` along polylines ``[..., M, 2]`` (0 at the first point)."""
    seg = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    return np.concatenate([np.zeros(points.shape[:-2] + (1,)), np.cumsum(seg, axis=-1)], axis=-1)


def lane_paths(lanes: LaneGraph, cfg: ModelBasedConfig) -> LanePaths:
    """Enumerate the map's lane paths (one vectorised hop per successor level)."""
    n_lanes = lanes.num_lanes
    p = cfg.lane_points
    if n_lanes == 0:
        empty = np.zeros((0, p * cfg.path_depth, 2))
        return LanePaths(np.zeros((0, p, 2)), np.zeros(0, np.int64), empty, np.zeros((0, p * cfg.path_depth)),
                         np.full((0, cfg.max_paths_per_lane), -1, np.int64))
    lane_xy = lanes.centerlines.resample(p)
    succ = np.asarray(lanes.successors, dtype=np.int64).reshape(-1, 2)
    succ = succ[np.lexsort((succ[:, 1], succ[:, 0]))] if len(succ) else succ
    counts = np.bincount(succ[:, 0], minlength=n_lanes) if len(succ) else np.zeros(n_lanes, np.int64)
    first = np.cumsum(counts) - counts
    chains = np.arange(n_lanes)[:, None]
    for _ in range(cfg.path_depth - 1):  # successor hops: a handful per map
        last = chains[:, -1]
        k = np.where(last >= 0, counts[np.maximum(last, 0)], 0)
        reps = np.maximum(k, 1)
        rows = np.repeat(np.arange(len(chains)), reps)
        j = np.arange(len(rows)) - np.repeat(np.cumsum(reps) - reps, reps)
        has = np.repeat(k > 0, reps)
        nxt = np.full(len(rows), -1, dtype=np.int64)
        if len(succ):
            edge = np.minimum(first[np.maximum(last[rows], 0)] + j, len(succ) - 1)
            nxt = np.where(has, succ[edge, 1], -1)
        chains = np.concatenate([chains[rows], nxt[:, None]], axis=1)
    start = chains[:, 0]
    # keep at most max_paths_per_lane per start lane
    rank = np.arange(len(chains)) - np.searchsorted(start, start, side="left")
    keep = rank < cfg.max_paths_per_lane
    chains, start, rank = chains[keep], start[keep], rank[keep]
    pts = lane_xy[np.maximum(chains, 0)]  # [Np, D, P, 2]
    valid = chains >= 0
    # a missing lane continues straight from the last real point along the last direction
    n_valid = valid.sum(1)
    flat = pts.reshape(len(chains), -1, 2)
    m = flat.shape[1]
    last_idx = n_valid * p - 1
    rows = np.arange(len(chains))
    end = flat[rows, last_idx]
    direction = end - flat[rows, np.maximum(last_idx - 1, 0)]
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
    spacing = np.linalg.norm(np.diff(lane_xy, axis=1), axis=-1).mean(axis=1)[start]
    beyond = np.arange(m)[None, :] - last_idx[:, None]
    ext = end[:, None] + (np.maximum(beyond, 0) * np.maximum(spacing, 1.0)[:, None])[..., None] * direction[:, None]
    flat = np.where((beyond > 0)[..., None], ext, flat)
    # drop the duplicated joint points between consecutive lanes by nudging them (keeps arc length increasing)
    arc = arc_lengths(flat)
    arc = np.maximum.accumulate(arc + 1e-6 * np.arange(m)[None], axis=1)
    by_lane = np.full((n_lanes, cfg.max_paths_per_lane), -1, dtype=np.int64)
    by_lane[start, rank] = np.arange(len(chains))
    return LanePaths(lane_xy=lane_xy, path_start=start, points=flat, arc=arc, by_lane=by_lane)


def project_batch(points: np.ndarray, polylines: np.ndarray) -> np.ndarray:
    """Arc length of the projection of ``points [N, 2]`` onto ``polylines [N, M, 2]``, ``[N]``."""
    a, b = polylines[:, :-1], polylines[:, 1:]
    ab = b - a
    t, len2 = segment_feet(points[:, None], a, ab, min_len2_m2=1e-12)
    d2 = ((a + t[..., None] * ab - points[:, None]) ** 2).sum(-1)
    k = np.argmin(d2, axis=1)
    rows = np.arange(len(points))
    return arc_lengths(polylines)[rows, k] + t[rows, k] * np.sqrt(len2[rows, k])


def interpolate_batch(polylines: np.ndarray, arc: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``[N, T, 2]`` and headings ``[N, T]`` at arc lengths ``s [N, T]`` (continued straight
    past either end)."""
    m = polylines.shape[1]
    k = np.clip((arc[:, None, :] <= s[..., None]).sum(-1) - 1, 0, m - 2)  # [N, T]
    rows = np.arange(len(polylines))[:, None]
    p0, p1 = polylines[rows, k], polylines[rows, k + 1]
    s0, s1 = arc[rows, k], arc[rows, k + 1]
    d = p1 - p0
    frac = (s - s0) / np.maximum(s1 - s0, 1e-9)
    frac = np.where((k == 0) & (frac < 0), frac, np.where(k == m - 2, frac, np.clip(frac, 0.0, 1.0)))
    return p0 + frac[..., None] * d, np.arctan2(d[..., 1], d[..., 0])
