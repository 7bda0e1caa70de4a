"""Backward (Riccati) pass of the torch tree iLQR, over time layers, latest first.

Augmented notation (:mod:`mind.planning.ilqr`): per step ``e = [dx; 1]`` and
``z = [dx_parent; 1; du]`` with ``e_s = F_s z``; the Q-function of a step is
``Q = F^T (M_state + V) F + M_control`` and the step's value function
``V_parent += Q_ee - Q_eu Q_uu^-1 Q_ue`` is added into its parent's with ``index_add_``: this is
where the children's value functions are summed at a branch point.
"""

from __future__ import annotations

import torch


@torch.jit.script
def _riccati(
    f_aug: torch.Tensor,
    f_t: torch.Tensor,
    m_state: torch.Tensor,
    m_control: torch.Tensor,
    n_trees: int,
    offsets: list[int],
    parent_aug: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Backward pass over time layers (latest first); value functions summed into parents.

    ``f_aug [S, n+1, n+1+m]``, ``m_state [S, n+1, n+1]``, ``m_control [S, n+1+m, n+1+m]``.
    Returns gains ``G [S, m, n+1]`` and ``Q_uu [S, m, m]``.
    """
    n_steps = f_aug.shape[0]
    ne = f_aug.shape[1]
    m = f_aug.shape[2] - ne
    value = torch.zeros(n_trees + n_steps, ne, ne, dtype=f_aug.dtype, device=f_aug.device)
    gains = torch.empty(n_steps, m, ne, dtype=f_aug.dtype, device=f_aug.device)
    quu_all = torch.empty(n_steps, m, m, dtype=f_aug.dtype, device=f_aug.device)
    for i in range(len(offsets) - 2, -1, -1):
        lo = offsets[i]
        hi = offsets[i + 1]
        p = m_state[lo:hi] + value[n_trees + lo : n_trees + hi]
        q = torch.baddbmm(m_control[lo:hi], f_t[lo:hi], torch.bmm(p, f_aug[lo:hi]))
        quu = q[:, ne:, ne:]
        g = torch.linalg.solve_ex(quu, q[:, ne:, :ne])[0]
        value.index_add_(0, parent_aug[lo:hi], torch.baddbmm(q[:, :ne, :ne], q[:, :ne, ne:], g, beta=1.0, alpha=-1.0))
        gains[lo:hi] = g
        quu_all[lo:hi] = quu
    return gains, quu_all


def backward_pass(
    f_aug: torch.Tensor,
    m_state: torch.Tensor,
    m_control: torch.Tensor,
    n_trees: int,
    offsets: list[int],
    parent_aug: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Returns gains ``G [S, m, n+1]`` (``du = -G [dx; alpha]``), ``Q_uu [S, m, m]`` and PD flags ``[S]``."""
    gains, quu = _riccati(f_aug, f_aug.transpose(1, 2).contiguous(), m_state, m_control, n_trees, offsets, parent_aug)
    if quu.shape[-1] == 2:
        det = quu[:, 0, 0] * quu[:, 1, 1] - quu[:, 0, 1] * quu[:, 1, 0]
        pd = (quu[:, 0, 0] > 0) & (det > 0)
    else:
        pd = torch.linalg.cholesky_ex(quu).info == 0
    return gains, quu, pd

