"""The tree iLQR's safety net: input and solution sanity checks and the braking plan.

A tree whose inputs are not finite, whose start state is outside the sanity bounds of
:class:`~mind.planning.ilqr.config.FallbackConfig`, or whose solution is not finite / leaves them
is replaced by a braking plan (constant comfortable deceleration along the current heading to
standstill, steering returned to zero) and flagged in ``ILQRResult.fallback``.
"""

from __future__ import annotations

import math

import torch

from mind.core.state import S, U
from mind.planning.ilqr.config import FallbackConfig
from mind.planning.ilqr.reduce import tree_any
from mind.planning.trajectory_tree import TrajectoryTreeProblem


def invalid_inputs(problem: TrajectoryTreeProblem, fb: FallbackConfig, state_dim: int) -> torch.Tensor:
    """``[B]`` trees with non-finite inputs or a start state outside the sanity bounds (``state_dim = 6``:
    the bicycle's speed, acceleration and steering are checked)."""
    x0 = problem.x0
    bad = ~torch.isfinite(x0).all(-1)
    if state_dim == len(S):
        bad |= (x0[:, S.V].abs() > fb.max_speed_mps) | (x0[:, S.ACC].abs() > fb.max_abs_accel_mps2)
        bad |= x0[:, S.STEER].abs() > fb.max_abs_steer_rad
    step_bad = ~torch.isfinite(problem.ego_mean).all(-1) | ~torch.isfinite(problem.ego_cov).flatten(-2).all(-1)
    agent_bad = (~torch.isfinite(problem.agent_mean).all(-1)) | (~torch.isfinite(problem.agent_cov).flatten(-2).all(-1))
    step_bad |= (agent_bad & problem.agent_valid).any(-1)
    step_bad |= ~torch.isfinite(problem.target_speed) | ~torch.isfinite(problem.step_weight)
    bad |= tree_any(step_bad, problem.step_tree, problem.num_trees)
    bad |= ~torch.isfinite(problem.route).flatten(1).all(-1)
    return bad


def unsane_trees(problem: TrajectoryTreeProblem, states: torch.Tensor, controls: torch.Tensor, fb: FallbackConfig,
                 state_dim: int) -> torch.Tensor:
    """``[B]`` trees whose solution is not finite or leaves the sanity bounds."""
    step_bad = ~torch.isfinite(states).all(-1) | ~torch.isfinite(controls).all(-1)
    if state_dim == len(S):
        step_bad |= (states[:, S.V] < -1.0) | (states[:, S.V] > fb.max_speed_mps)
        step_bad |= states[:, S.ACC].abs() > fb.max_abs_accel_mps2
        step_bad |= states[:, S.STEER].abs() > fb.max_abs_steer_rad
    return tree_any(step_bad, problem.step_tree, problem.num_trees)


def braking_plan(problem: TrajectoryTreeProblem, fb: FallbackConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Braking fallback for every tree: ``(states [S, 6], controls [S, 2])``, always finite.

    Constant deceleration ``brake_decel_mps2`` along the start heading until standstill (then
    ``a = 0``); steering returned to zero in the first step. The start state is sanitised
    (non-finite -> 0, speed clipped to ``[0, max_speed_mps]``).
    """
    dt = problem.dt_s
    x0 = torch.nan_to_num(problem.x0, nan=0.0, posinf=0.0, neginf=0.0)
    x0 = torch.where(x0.abs() > 1e9, torch.zeros_like(x0), x0)
    start = x0[problem.step_tree]  # [S, 6]
    v0 = start[:, S.V].clamp(0.0, fb.max_speed_mps)
    b = fb.brake_decel_mps2
    tau = problem.step_time.to(x0.dtype) * dt
    tau_prev = tau - dt
    t_stop = v0 / b
    tm = torch.minimum(tau, t_stop)
    dist = v0 * tm - 0.5 * b * tm * tm
    yaw = torch.remainder(start[:, S.YAW] + math.pi, 2 * math.pi) - math.pi
    states = torch.zeros_like(start)
    states[:, S.X] = start[:, S.X] + dist * torch.cos(yaw)
    states[:, S.Y] = start[:, S.Y] + dist * torch.sin(yaw)
    states[:, S.V] = (v0 - b * tau).clamp_min(0.0)
    states[:, S.YAW] = yaw
    acc = torch.where(v0 - b * tau > 0, torch.full_like(tau, -b), torch.zeros_like(tau))
    acc_prev = torch.where(v0 - b * tau_prev > 0, torch.full_like(tau, -b), torch.zeros_like(tau))
    acc_prev = torch.where(problem.step_time == 1, start[:, S.ACC].clamp(-fb.max_abs_accel_mps2, fb.max_abs_accel_mps2), acc_prev)
    states[:, S.ACC] = acc
    controls = torch.zeros(problem.num_steps, 2, dtype=x0.dtype, device=x0.device)
    controls[:, U.JERK] = (acc - acc_prev) / dt
    first_steer = start[:, S.STEER].clamp(-fb.max_abs_steer_rad, fb.max_abs_steer_rad)
    controls[:, U.STEER_RATE] = torch.where(problem.step_time == 1, -first_steer / dt, torch.zeros_like(tau))
    return states, controls
