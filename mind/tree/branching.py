"""Branching-time rules, vectorised over candidate nodes.

A candidate node starts at absolute step ``t_start`` and its prediction covers the steps
``t_start + 1 .. t_start + S`` (entry ``s`` of the span is step ``t_start + 1 + s``). A rule
returns the absolute branching step ``t_b`` of every candidate, or the horizon ``T`` when the node
does not branch (an end node).
"""

from __future__ import annotations

import numpy as np


def max_sigma(covs: np.ndarray) -> np.ndarray:
    """Largest standard deviation of 2x2 covariances: ``sqrt(lambda_max)``, shape ``covs.shape[:-2]``.

    Rotation invariant (upstream takes ``max(sigma_x, sigma_y)`` of the local-frame Gaussian).
    """
    a = covs[..., 0, 0]
    c = covs[..., 1, 1]
    b = 0.5 * (covs[..., 0, 1] + covs[..., 1, 0])
    lam = 0.5 * (a + c) + np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b**2, 0.0))
    return np.sqrt(np.maximum(lam, 0.0))


def uncertainty_branch_times(
    sigma: np.ndarray,
    agent_valid: np.ndarray,
    t_start: np.ndarray,
    horizon_steps: int,
    beta: float,
    check_stride_steps: int,
) -> np.ndarray:
    """AIME branching time (paper eq. 6, upstream ``get_branch_time``).

    The uncertainty change rate at step ``t`` is ``U_t = max_agents sigma_t / sigma_start`` with
    ``sigma_start`` the agent's sigma at the node's first predicted step. ``t_b`` is the first
    absolute step ``t`` with ``t_start < t < T``, ``t`` a multiple of ``check_stride_steps``, where
    ``U_t > beta``; ``T`` when there is none.

    Args:
        sigma: float ``[C, A, S]`` max sigma per candidate, agent and span entry.
        agent_valid: bool ``[C, A]`` or ``[A]`` agents that count.
        t_start: int ``[C]`` absolute start step of each candidate.
        horizon_steps: T.
        beta: tolerance (> 1).
        check_stride_steps: check every this many absolute steps.
    Returns:
        int64 ``[C]`` absolute branching steps (``T`` = no branching).
    """
    sigma = np.asarray(sigma, dtype=np.float64)
    c, _, s = sigma.shape
    t_start = np.asarray(t_start, dtype=np.int64).reshape(c)
    valid = np.broadcast_to(np.asarray(agent_valid, dtype=bool), sigma.shape[:2])
    ratio = sigma / np.maximum(sigma[..., :1], 1e-9)  # [C, A, S]
    rate = np.where(valid[..., None], ratio, 0.0).max(axis=1) if sigma.shape[1] else np.zeros((c, s))
    t_abs = t_start[:, None] + 1 + np.arange(s)[None, :]  # [C, S]
    checked = (t_abs % check_stride_steps == 0) & (t_abs < horizon_steps)
    exceed = checked & (rate > beta)
    first = exceed.argmax(axis=1)
    return np.where(exceed.any(axis=1), t_abs[np.arange(c), first], horizon_steps).astype(np.int64)


def fixed_branch_times(t_start: np.ndarray, horizon_steps: int, interval_steps: int) -> np.ndarray:
    """BF-SRCH branching time ``t_start + interval`` (``T`` when that is not before the horizon)."""
    t_b = np.asarray(t_start, dtype=np.int64) + interval_steps
    return np.where(t_b < horizon_steps, t_b, horizon_steps).astype(np.int64)


def no_branch_times(t_start: np.ndarray, horizon_steps: int) -> np.ndarray:
    """Single shot: every candidate is an end node."""
    return np.full(np.asarray(t_start).shape, horizon_steps, dtype=np.int64)
