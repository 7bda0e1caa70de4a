"""Pseudo-observations of the scenario-tree builder (UpdateObser, paper Alg. 1): the root history
shifted by a branch time with the predicted path means appended, velocities from a causal
least-squares fit and headings from the velocity direction."""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_coeffs

from mind.tree.config import TreeConfig
from mind.tree.observation import AgentHistory


def pseudo_history(
    root_history: AgentHistory,
    origin0: np.ndarray,
    t0: np.ndarray,
    path: np.ndarray,
    cfg: TreeConfig,
    num_steps: int | None = None,
) -> AgentHistory:
    """UpdateObser: the root history shifted by ``t0`` steps with the path means appended.

    Vectorised over the ``M`` pseudo-observations. Predicted steps get velocities from a causal
    least-squares polynomial fit over the last ``velocity_window_steps`` positions (one-step
    differences where that window reaches an unobserved step) and headings from the velocity
    direction (the previous heading is kept below ``min_heading_speed_mps``); an agent's predicted
    steps are valid iff it is observed at the root's current step.

    Args:
        root_history: ``M = 1`` history, map frame, ``H`` steps.
        origin0: float64 ``[3]`` root scene frame in the map frame.
        t0: int ``[M]`` current step of each pseudo-observation (``1 <= t0 <= T``).
        path: float64 ``[M, A, T', 2]`` path means over steps ``1 .. T'`` in the root frame.
        cfg: for ``dt_s``, ``velocity_window_steps``, ``velocity_fit_order`` and ``min_heading_speed_mps``.
        num_steps: keep only the last ``num_steps`` steps of each window (``None``: all ``H``), the steps a
            predictor reads; they equal the same steps of the whole window. Root steps that neither a kept
            step nor a velocity window reaches are never touched.
    Returns:
        :class:`AgentHistory` with ``M`` scenes and ``H`` (or ``num_steps``) steps, map frame.
    """
    h_root = root_history.num_steps
    keep = h_root if num_steps is None else int(num_steps)
    if not 1 <= keep <= h_root:
        raise ValueError(f"pseudo_history: num_steps={num_steps} must be in [1, {h_root}] (the root history's steps)")
    # every kept step of a window lies at or after root step H - keep + t0 >= H - keep + 1, and a velocity
    # window reaches velocity_window_steps - 1 steps before the first predicted one: older root steps are unread
    lead = min(h_root, max(keep, cfg.velocity_window_steps))
    if lead < h_root:
        root_history = AgentHistory(
            positions=root_history.positions[:, :, -lead:], headings=root_history.headings[:, :, -lead:],
            velocities=root_history.velocities[:, :, -lead:], valid=root_history.valid[:, :, -lead:],
        )
    # a window ends at step t0 and every term is causal (fit, heading fill), so later steps are never read
    path = path[:, :, : int(np.max(t0))] if len(t0) else path
    m, a, t_max, _ = path.shape
    h = root_history.num_steps
    c, s = np.cos(origin0[2]), np.sin(origin0[2])
    path_map = np.empty(path.shape, dtype=np.float64)  # [M, A, T', 2] (written out: a matmul with a 2x2 is slower)
    path_map[..., 0] = c * path[..., 0] - s * path[..., 1] + origin0[0]
    path_map[..., 1] = s * path[..., 0] + c * path[..., 1] + origin0[1]
    pos = np.concatenate([np.broadcast_to(root_history.positions, (m, a, h, 2)), path_map], axis=2)  # [M, A, H+T', 2]
    vel_pred = _fitted_velocities(pos, root_history.valid, cfg)  # [M, A, T', 2]
    moving = np.linalg.norm(vel_pred, axis=-1) >= cfg.min_heading_speed_mps  # [M, A, T']
    head_pred = np.arctan2(vel_pred[..., 1], vel_pred[..., 0])
    # a predicted step below the heading speed keeps the latest defined heading: its own, an earlier
    # predicted step's or the current root step's (every history heading is defined)
    known = np.concatenate([np.broadcast_to(root_history.headings[:, :, -1:], (m, a, 1)), head_pred], axis=2)
    fill = np.where(moving, np.arange(1, t_max + 1)[None, None, :], 0)
    fill = np.maximum.accumulate(fill, axis=2)  # index into `known` of the latest defined heading
    heading = np.concatenate([np.broadcast_to(root_history.headings, (m, a, h)),
                              np.take_along_axis(known, fill, axis=2)], axis=2)
    vel = np.concatenate([np.broadcast_to(root_history.velocities, (m, a, h, 2)), vel_pred], axis=2)
    now_valid = root_history.valid[:, :, -1:]  # [1, A, 1]
    valid = np.concatenate(
        [np.broadcast_to(root_history.valid, (m, a, h)), np.broadcast_to(now_valid, (m, a, t_max))], axis=2
    )
    # the window of row m is steps t0[m] .. t0[m] + H - 1 of the H + T' steps (here of the lead + T' steps,
    # its last `keep`): one slice per distinct t0 (a depth's pseudo-observations share a few branch times)
    t0 = np.asarray(t0, dtype=np.int64)
    out = [np.empty((m, a, keep) + x.shape[3:], dtype=x.dtype) for x in (pos, heading, vel, valid)]
    for start in np.unique(t0):
        rows = np.flatnonzero(t0 == start)
        for dst, src in zip(out, (pos, heading, vel, valid)):
            dst[rows] = src[rows, :, start + h - keep : start + h]
    return AgentHistory(positions=out[0], headings=out[1], velocities=out[2], valid=out[3])


def _fitted_velocities(pos: np.ndarray, hist_valid: np.ndarray, cfg: TreeConfig) -> np.ndarray:
    """Velocities ``[M, A, T', 2]`` at the predicted steps of ``pos [M, A, H+T', 2]`` (history then path).

    Each is the derivative at that step of the degree-``velocity_fit_order`` least-squares
    polynomial through the last ``velocity_window_steps`` positions (Savitzky-Golay end-point
    weights, one dot product per step). Where the window starts before the history or covers an
    unobserved history step (``hist_valid [M, A, H]`` false, or ``[1, A, H]`` shared by every row), the
    one-step backward difference is used.
    """
    h = hist_valid.shape[-1]
    t_max = pos.shape[2] - h
    one_step = (pos[:, :, h:] - pos[:, :, h - 1 : -1]) / cfg.dt_s
    w = cfg.velocity_window_steps
    if w <= 1 or pos.shape[2] < w:  # (no window fits: every step takes the one-step difference)
        return one_step
    coef = savgol_coeffs(w, cfg.velocity_fit_order, deriv=1, delta=cfg.dt_s, pos=w - 1, use="dot")  # [w]
    # the window ending at each step from max(h, w - 1) on, [M, A, n, 2]: the weighted sum of w shifted
    # slices (contiguous passes; a matmul over strided windows copies them)
    src = pos[:, :, max(h - w + 1, 0) :]
    n = src.shape[2] - w + 1
    fitted = coef[0] * src[:, :, :n]
    for k in range(1, w):
        fitted += coef[k] * src[:, :, k : k + n]
    if n < t_max:  # steps whose window would start before the history
        fitted = np.concatenate([np.full(one_step.shape[:2] + (t_max - n, 2), np.nan), fitted], axis=2)
    # unobserved history steps inside a predicted step's window (predicted steps are never unobserved)
    missing = np.concatenate([np.zeros(hist_valid.shape[:2] + (1,), np.int64), np.cumsum(~hist_valid, axis=2)], axis=2)
    first = np.arange(h, h + t_max) - w + 1  # first step of each window
    ok = (first >= 0)[None, None, :] & (missing[:, :, -1:] - missing[:, :, np.clip(first, 0, h)] == 0)
    return np.where(ok[..., None], fitted, one_step)
