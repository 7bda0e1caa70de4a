"""Acceptance checks of a simulated scene: ego present, no box overlap, bounded acceleration, size.

A draw is accepted when the ego is present at every step, some other agent is fully observed,
the family's size rule holds, the agents' oriented boxes never overlap and
``|a| <= max_abs_accel_mps2`` everywhere (:func:`check_rollout`); a failing draw is redrawn.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from mind.core.geometry import boxes_overlap
from mind.data.synthetic.config import SyntheticConfig
from mind.data.synthetic.rollout import Rollout, local_tracks
from mind.data.synthetic.sampling import SceneSetup
from mind.types import DT_S, ObjectType, ScenarioKind

#: Agents seen at fewer steps are not tracks (and do not count in the size rules).
MIN_VALID_STEPS: Final[int] = 5


def oriented_box_overlaps(positions: np.ndarray, headings: np.ndarray, valid: np.ndarray,
                          sizes: np.ndarray, first_new: int = 0) -> np.ndarray:
    """Pairs of oriented boxes that overlap at some step (:func:`mind.core.geometry.boxes_overlap`
    on the pairs whose bounding circles meet).

    Args:
        positions: float ``[A, T, 2]`` box centres (m).
        headings: float ``[A, T]`` (rad).
        valid: bool ``[A, T]``.
        sizes: float ``[A, 2]`` (length, width) in metres.
        first_new: only the pairs ``(i, j)`` with ``j >= first_new`` (each involves a row from
            ``first_new`` on): objects added to a scene whose rows before ``first_new`` are known
            not to matter among themselves; ``0`` checks every pair.
    Returns:
        int64 ``[K, 3]`` rows ``(i, j, t)`` with ``i < j`` of overlapping boxes, in the order of the
        all-pairs result.
    """
    a = positions.shape[0]
    if a < 2:
        return np.zeros((0, 3), np.int64)
    iu, ju = np.triu_indices(a, 1)
    if first_new > 0:
        pick = ju >= first_new
        iu, ju = iu[pick], ju[pick]
    radius = 0.5 * np.hypot(sizes[:, 0], sizes[:, 1])
    dist = np.linalg.norm(positions[iu] - positions[ju], axis=-1)  # [P, T]
    cand = valid[iu] & valid[ju] & (dist < (radius[iu] + radius[ju])[:, None])
    p_idx, t_idx = np.nonzero(cand)
    if len(p_idx) == 0:
        return np.zeros((0, 3), np.int64)
    i, j = iu[p_idx], ju[p_idx]
    hit = boxes_overlap(positions[i, t_idx], headings[i, t_idx], sizes[i], positions[j, t_idx], headings[j, t_idx],
                        sizes[j])
    return np.stack([i[hit], j[hit], t_idx[hit]], axis=-1).astype(np.int64)


def finite_difference_accel(positions: np.ndarray, valid: np.ndarray, dt: float = DT_S) -> np.ndarray:
    """|acceleration| from positions ``[A, T, 2]`` (central second difference; 0 where undefined)."""
    acc = np.linalg.norm(positions[:, 2:] - 2 * positions[:, 1:-1] + positions[:, :-2], axis=-1) / dt**2
    ok = valid[:, 2:] & valid[:, 1:-1] & valid[:, :-2]
    out = np.zeros(valid.shape)
    out[:, 1:-1] = np.where(ok, acc, 0.0)
    return out


def _size_problem(kind: ScenarioKind, otype: np.ndarray, cfg: SyntheticConfig) -> str | None:
    """Scene-size rule per family (agents besides the ego); ``None`` when it holds."""
    ped = int(np.sum(otype == ObjectType.PEDESTRIAN))
    veh = int(np.sum((otype == ObjectType.VEHICLE) | (otype == ObjectType.CYCLIST)))
    if kind is ScenarioKind.INTERSECTION:
        lo, hi, n = cfg.intersection_min_vehicles, cfg.intersection_max_vehicles, veh
        if ped > cfg.intersection_max_pedestrians:
            return f"{ped} pedestrians > {cfg.intersection_max_pedestrians}"
    elif kind is ScenarioKind.STREET:
        lo, hi, n = cfg.street_min_agents, cfg.street_max_agents, len(otype)
    else:
        lo, hi, n = cfg.highway_min_vehicles, cfg.highway_max_vehicles, veh
    return None if lo <= n <= hi else f"{n} agents outside [{lo}, {hi}]"


def check_rollout(setup: SceneSetup, ro: Rollout, cfg: SyntheticConfig) -> str | None:
    """Why the rollout is rejected (the first failing check), or ``None`` when it is accepted."""
    xy, heading, valid = local_tracks(setup, ro)
    if not valid[0].all():
        return "the ego leaves the map or is not present at every step"
    full = valid.all(axis=1) & ~setup.params.is_static
    full[0] = False
    if not full.any():
        return "no fully observed agent besides the ego"
    seen = valid.sum(axis=1) >= MIN_VALID_STEPS
    seen[0] = False
    problem = _size_problem(setup.layout.kind, setup.object_types[seen], cfg)
    if problem:
        return problem
    sizes = np.stack([setup.params.length_m, setup.params.width_m], -1)
    hits = oriented_box_overlaps(xy, heading, valid, sizes)
    if len(hits):
        return f"{len(hits)} box overlaps (first: agents {hits[0, 0]}, {hits[0, 1]} at step {hits[0, 2]})"
    acc = finite_difference_accel(xy, valid)
    if acc.max() > cfg.max_abs_accel_mps2:
        return f"|a| = {acc.max():.2f} m/s^2 exceeds {cfg.max_abs_accel_mps2}"
    return None
