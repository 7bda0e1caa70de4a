"""Forward rollout of the torch tree iLQR over time layers (earliest first).

Every step's state is its dynamics applied to its parent's state (a root state or an earlier
layer's step) and its control; the line search rolls out several step sizes at once
(``[nA, ...]``) with the feedback law ``u = u_old - alpha k - K (x_parent - x_parent_old)``. The
kinematic bicycle runs through :func:`mind.planning.dynamics.bicycle_step` (the step
:meth:`~mind.planning.dynamics.KinematicBicycle.step` calls) inside one TorchScript loop; other
dynamics through their own ``step``.
"""

from __future__ import annotations

import math

import torch

from mind.planning.dynamics import Dynamics, KinematicBicycle, LinearDynamics, bicycle_step

_EMPTY = torch.empty(0)


@torch.jit.script
def _rollout(
    xs: torch.Tensor,
    us: torch.Tensor,
    base: torch.Tensor,
    k_x: torch.Tensor,
    parent_old: torch.Tensor,
    offsets: list[int],
    parent_aug: torch.Tensor,
    n_trees: int,
    closed: bool,
    mode: int,
    dt: float,
    inv_wheelbase: float,
    a_t: torch.Tensor,
    b_t: torch.Tensor,
    phase: torch.Tensor,
    steer_limit: float,
    speed_floor: float,
) -> None:
    """Forward pass over time layers, in place into ``xs [nA, B+S, n]`` and ``us [nA, S, m]``.

    ``mode`` 0: kinematic bicycle (:func:`~mind.planning.dynamics.bicycle_step` with ``dt``,
    ``inv_wheelbase``, ``phase = (0, pi/2)``, the new speed floored at ``speed_floor`` and the new
    steering angle clamped to ``±steer_limit``, ``inf``: no limit); 1: linear ``x A^T + u B^T``.
    ``closed``: apply the feedback ``-K (x_parent - parent_old)`` to ``base``.
    """
    for i in range(len(offsets) - 1):
        lo = offsets[i]
        hi = offsets[i + 1]
        xp = xs.index_select(1, parent_aug[lo:hi])
        if closed:
            u = base[:, lo:hi] - (k_x[lo:hi] * (xp - parent_old[lo:hi]).unsqueeze(-2)).sum(-1)
            us[:, lo:hi] = u
        else:
            u = base[:, lo:hi]
        if mode == 0:
            xs[:, n_trees + lo : n_trees + hi] = bicycle_step(xp, u, dt, inv_wheelbase, phase, steer_limit, speed_floor)
        else:
            xs[:, n_trees + lo : n_trees + hi] = torch.matmul(xp, a_t) + torch.matmul(u, b_t)


def forward_rollout(
    dynamics: Dynamics,
    x0: torch.Tensor,
    controls: torch.Tensor,
    gains: torch.Tensor | None,
    parent_old: torch.Tensor | None,
    alphas: torch.Tensor,
    offsets: list[int],
    parent_aug: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Roll out ``len(alphas)`` candidates ``u = u_old - alpha k - K (x_parent - x_parent_old)``.

    Args:
        dynamics: the system (the bicycle and linear systems run in the compiled loop).
        x0: ``[B, n]`` root states; controls: ``[S, m]`` (or ``[nA, S, m]`` open loop) controls.
        gains: ``[S, m, n+1]`` feedback gains ``G = [K, k]`` and parent_old: ``[S, n]`` the parents'
            states of the previous iterate (both ``None``: open loop, ``u = controls``).
        alphas: ``[nA]`` step sizes; offsets: the problem's layer offsets; parent_aug: ``[S]`` parent
            index into ``[roots; steps]``.
    Returns:
        ``states [nA, B+S, n]`` (rows ``:B`` are the roots) and ``controls [nA, S, m]``.
    """
    n_alpha = alphas.shape[0]
    n_trees = x0.shape[0]
    xs = x0.new_empty(n_alpha, n_trees + controls.shape[-2], x0.shape[-1])
    xs[:, :n_trees] = x0
    if gains is None or parent_old is None:
        base = controls if controls.ndim == 3 else controls.expand(n_alpha, *controls.shape)
        base = base.contiguous()
        k_x = torch.empty(0, dtype=x0.dtype, device=x0.device)
        parent_old = torch.empty(0, dtype=x0.dtype, device=x0.device)
        closed = False
    else:
        nx = x0.shape[-1]
        base = controls[None] - alphas[:, None, None] * gains[None, :, :, nx]
        k_x = gains[:, :, :nx].contiguous()
        closed = True
    us = base.clone()
    dyn = dynamics
    if isinstance(dyn, KinematicBicycle):
        _rollout(xs, us, base, k_x, parent_old, offsets, parent_aug, n_trees, closed, 0,
                 float(dyn.dt_s), 1.0 / dyn.wheelbase_m, _EMPTY, _EMPTY,
                 torch.tensor([0.0, 0.5 * math.pi], dtype=x0.dtype, device=x0.device),
                 dyn.steer_limit_rad, dyn.speed_floor_mps)
    elif isinstance(dyn, LinearDynamics):
        a_t = dyn.a_matrix.to(dtype=x0.dtype, device=x0.device).T.contiguous()
        b_t = dyn.b_matrix.to(dtype=x0.dtype, device=x0.device).T.contiguous()
        _rollout(xs, us, base, k_x, parent_old, offsets, parent_aug, n_trees, closed, 1, 0.0, 0.0, a_t, b_t, _EMPTY,
                 math.inf, -math.inf)
    else:
        for i in range(len(offsets) - 1):
            lo, hi = offsets[i], offsets[i + 1]
            xp = xs.index_select(1, parent_aug[lo:hi])
            if closed:
                us[:, lo:hi] = base[:, lo:hi] - (k_x[lo:hi] * (xp - parent_old[lo:hi]).unsqueeze(-2)).sum(-1)
            xs[:, n_trees + lo : n_trees + hi] = dyn.step(xp, us[:, lo:hi])
    return xs, us
