"""Interaction modality: free-end homotopy classes of ego-agent pairs (paper §IV-C, eq. 7-8).

For an ego-agent pair, ``d_t`` is the angle of the vector ego -> agent at step ``t``;
``Delta d = sum_t wrap(d_t - d_{t-1})`` (wrap to ``[-pi, pi)``) and the homotopy class is
``h = floor(Delta d / delta + 1/2)``. The interaction modality of a scenario is the tuple of
classes over agents. An agent that passes the ego on its left turns the vector one way, one that
passes on its right the other way; the class depends on the path's geometry only, not on speed.

Everything is vectorised over leading (scenario) dimensions, agents and time. Columns keep the
scene's agent order: column ``ego_index`` (the ego itself) and invalid/padded agents get class 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mind.types import wrap_angle


def angle_change_series(positions: np.ndarray, ego_index: int = 0) -> np.ndarray:
    """Running sum of the wrapped change of the ego -> agent angle.

    Args:
        positions: float ``[..., A, T, 2]`` positions in one common frame.
        ego_index: column of the ego.
    Returns:
        float64 ``[..., A, T - 1]``: entry ``k`` is the summed change from step 0 to step ``k + 1``;
        the ego's own row is 0.
    """
    return np.cumsum(_wrapped_steps(positions, ego_index), axis=-1)


def cumulative_angle_change(
    positions: np.ndarray,
    ego_index: int = 0,
    time_valid: np.ndarray | None = None,
) -> np.ndarray:
    """Summed wrapped change of the angle of the vector ego -> agent over time (``Delta d``).

    Args:
        positions: float ``[..., A, T, 2]`` positions (one common frame; any frame works, the
            result is invariant to rotations and translations).
        ego_index: column of the ego.
        time_valid: optional bool ``[..., T]``; a step difference counts only when both of its
            steps are valid.
    Returns:
        float64 ``[..., A]`` radians; the ego's own column is 0.
    """
    diff = _wrapped_steps(positions, ego_index)
    if time_valid is not None:
        tv = np.asarray(time_valid, dtype=bool)
        pair = tv[..., 1:] & tv[..., :-1]  # [..., T-1]
        diff = np.where(pair[..., None, :], diff, 0.0)
    return diff.sum(axis=-1)


def _wrapped_steps(positions: np.ndarray, ego_index: int) -> np.ndarray:
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim < 3 or positions.shape[-1] != 2:
        raise ValueError(f"positions must be [..., A, T, 2], got shape {positions.shape}")
    rel = positions - positions[..., ego_index : ego_index + 1, :, :]  # [..., A, T, 2]
    ang = np.arctan2(rel[..., 1], rel[..., 0])  # [..., A, T]
    diff = wrap_angle(np.diff(ang, axis=-1))  # [..., A, T-1]
    diff[..., ego_index, :] = 0.0
    return diff


def homotopy_classes(angle_change: np.ndarray, delta_rad: float) -> np.ndarray:
    """``h = floor(Delta d / delta + 1/2)``, int64 with the shape of ``angle_change``."""
    if not delta_rad > 0:
        raise ValueError(f"delta_rad must be > 0, got {delta_rad}")
    return np.floor(np.asarray(angle_change, dtype=np.float64) / delta_rad + 0.5).astype(np.int64)


def interaction_modality(
    positions: np.ndarray,
    agent_valid: np.ndarray,
    delta_rad: float,
    ego_index: int = 0,
    time_valid: np.ndarray | None = None,
) -> np.ndarray:
    """Interaction modality rows: the homotopy class of every ego-agent pair.

    Args:
        positions: float ``[..., A, T, 2]`` mean positions over the horizon (include the current
            step as ``t = 0`` so the first predicted move counts).
        agent_valid: bool ``[..., A]`` (or broadcastable) real agents; others get class 0.
        delta_rad: quantisation factor delta.
        ego_index: column of the ego (its own class is 0).
        time_valid: optional bool ``[..., T]``.
    Returns:
        int64 ``[..., A]``; rows are hashable with ``tuple(row)`` and groupable with ``np.unique``.
    """
    h = homotopy_classes(cumulative_angle_change(positions, ego_index, time_valid), delta_rad)
    valid = np.broadcast_to(np.asarray(agent_valid, dtype=bool), h.shape)
    return np.where(valid, h, 0)


@dataclass(frozen=True)
class MergeResult:
    """Outcome of :func:`merge_by_modality`.

    Attributes:
        keep: int64 ``[G]`` index of each group's representative (its most probable member), ascending.
        prob: float64 ``[G]`` summed probability of each group.
        group_of: int64 ``[M]`` position in ``keep`` of the group each input belongs to.
    """

    keep: np.ndarray
    prob: np.ndarray
    group_of: np.ndarray


def merge_by_modality(modality: np.ndarray, prob: np.ndarray, group: np.ndarray | None = None) -> MergeResult:
    """Merge scenarios that share an interaction modality (within the same ``group``).

    The most probable member of each set represents it and receives the summed probability
    (ties go to the lower index), so total probability is conserved.

    Args:
        modality: int ``[M, A]`` modality rows.
        prob: float ``[M]`` probabilities.
        group: optional int ``[M]`` (e.g. the parent node); only members of one group merge.
    """
    modality = np.asarray(modality, dtype=np.int64)
    prob = np.asarray(prob, dtype=np.float64)
    m = modality.shape[0]
    if prob.shape != (m,):
        raise ValueError(f"prob has shape {prob.shape}, expected ({m},)")
    if m == 0:
        empty = np.zeros(0, dtype=np.int64)
        return MergeResult(keep=empty, prob=np.zeros(0), group_of=empty)
    key = modality.reshape(m, -1)
    if group is not None:
        key = np.concatenate([np.asarray(group, dtype=np.int64).reshape(m, 1), key], axis=1)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    num_groups = int(inv.max()) + 1
    # representative: sort by (group, -prob, index) and take the first of each group
    order = np.lexsort((np.arange(m), -prob, inv))
    first = np.ones(m, dtype=bool)
    first[1:] = inv[order][1:] != inv[order][:-1]
    rep_of_group = np.empty(num_groups, dtype=np.int64)
    rep_of_group[inv[order][first]] = order[first]
    summed = np.bincount(inv, weights=prob, minlength=num_groups)
    # present groups in ascending order of their representative
    rank = np.argsort(rep_of_group, kind="stable")
    pos = np.empty(num_groups, dtype=np.int64)
    pos[rank] = np.arange(num_groups)
    return MergeResult(keep=rep_of_group[rank], prob=summed[rank], group_of=pos[inv])
