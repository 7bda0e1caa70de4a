"""Pruning of the scenario-tree builder's candidates (paper Alg. 1, DESIGN §5): path probability
below ``prob_floor``, or an ego mean at the end of the prediction farther than
``route_deviation_m`` from the commanded route beyond its sigma; a parent keeps at least its most
probable candidate."""

from __future__ import annotations

import numpy as np

from mind.core.geometry import segment_feet
from mind.tree.branching import max_sigma
from mind.tree.config import TreeConfig


def prune_candidates(weight: np.ndarray, parent: np.ndarray, means: np.ndarray, covs: np.ndarray,
                     steps_left: np.ndarray, route_root: np.ndarray | None, num_parents: int,
                     cfg: TreeConfig) -> tuple[np.ndarray, int, int, int]:
    """Which of ``C`` candidates survive pruning.

    Args:
        weight: float64 ``[C]`` path probabilities; parent: int64 ``[C]`` frontier index of each.
        means: float64 ``[C, A, S, 2]`` and covs ``[C, A, S, 2, 2]`` in the root frame (column 0 the ego).
        steps_left: int ``[C]`` steps from each candidate's start to the horizon (>= 1).
        route_root: float64 ``[R, 2]`` the commanded route in the root frame, continued straight past
            its end (``None``: no route test).
        num_parents: frontier size.
    Returns:
        keep bool ``[C]``, and the counts of parents that kept their best candidate because all were
        pruned, of candidates pruned for probability and of those pruned for the route.
    """
    low = np.zeros(len(weight), dtype=bool)
    off_route = np.zeros(len(weight), dtype=bool)
    if cfg.prob_floor > 0:
        low = weight < cfg.prob_floor
    if route_root is not None:
        last = steps_left - 1
        ego_xy = means[np.arange(len(last)), 0, last]  # [C, 2]
        ego_sigma = max_sigma(covs[np.arange(len(last)), 0, last])  # [C]
        off_route = point_polyline_distance(ego_xy, route_root) - ego_sigma > cfg.route_deviation_m
    keep, n_fallback = keep_best_if_all_pruned(~(low | off_route), parent, weight, num_parents)
    return keep, n_fallback, int((low & ~keep).sum()), int((off_route & ~low & ~keep).sum())


def extend_polyline(polyline: np.ndarray, length_m: float) -> np.ndarray:
    """Append a point ``length_m`` past the end along the last non-degenerate segment."""
    if len(polyline) < 2:
        return polyline
    seg = np.diff(polyline, axis=0)
    seg_len = np.linalg.norm(seg, axis=-1)
    good = np.flatnonzero(seg_len > 1e-9)
    if good.size == 0:
        return polyline
    direction = seg[good[-1]] / seg_len[good[-1]]
    return np.concatenate([polyline, polyline[-1:] + length_m * direction], axis=0)


def point_polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Euclidean distance from points ``[C, 2]`` to a polyline ``[R, 2]``, float64 ``[C]``."""
    if len(polyline) == 1:
        return np.linalg.norm(points - polyline[0], axis=-1)
    a, b = polyline[:-1], polyline[1:]  # [R-1, 2]
    ab = b - a
    u, _ = segment_feet(points[:, None, :], a[None], ab[None], min_len2_m2=1e-12)  # [C, R-1]
    closest = a[None] + u[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=-1).min(axis=1)


def keep_best_if_all_pruned(
    keep: np.ndarray, parent: np.ndarray, weight: np.ndarray, num_parents: int
) -> tuple[np.ndarray, int]:
    """Re-admit each parent's most probable candidate where pruning removed all of them."""
    kept = np.bincount(parent[keep], minlength=num_parents)
    empty = kept == 0
    if not empty.any():
        return keep, 0
    order = np.lexsort((-weight, parent))
    first = np.ones(len(order), dtype=bool)
    first[1:] = parent[order][1:] != parent[order][:-1]
    best = np.full(num_parents, -1, dtype=np.int64)
    best[parent[order][first]] = order[first]
    readmit = best[empty & (best >= 0)]
    keep = keep.copy()
    keep[readmit] = True
    return keep, int(len(readmit))
