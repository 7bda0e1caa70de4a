"""Warm starts of the tree iLQR: the previous plan, shifted in time, as the next initial guess."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from mind.planning.ilqr.result import ILQRResult
from mind.planning.trajectory_tree import TrajectoryTreeProblem


@dataclass(frozen=True)
class WarmStart:
    """Controls per tree and time index used as the initial guess of the next solve.

    Attributes:
        controls: ``[B, T, 2]`` (row ``t - 1`` is the control of time index ``t``); ``B = 1``
            is broadcast to every tree.
    """

    controls: torch.Tensor

    @classmethod
    def from_result(cls, problem: TrajectoryTreeProblem, result: ILQRResult, shift_steps: int = 1) -> WarmStart:
        """Shift the previous plan by ``shift_steps`` along each tree's most probable path.

        The path starts at the root and follows the most probable child at every branch point; its
        controls shifted by ``shift_steps`` (the last one held) seed the next solve.
        """
        if shift_steps < 0:
            raise ValueError(f"WarmStart.from_result: shift_steps must be >= 0, got {shift_steps}")
        n_trees, n_layers = problem.num_trees, problem.num_layers
        dev = problem.device
        controls = torch.zeros(n_trees, n_layers, result.controls.shape[-1], dtype=result.controls.dtype, device=dev)
        current = torch.full((n_trees,), -1, dtype=torch.int64, device=dev)
        big = problem.num_steps + 1
        for t in range(1, n_layers + 1):
            sl = problem.layer(t)
            idx = torch.arange(sl.start, sl.stop, device=dev)
            tree = problem.step_tree[sl]
            cand = problem.step_parent[sl] == current[tree]
            score = torch.where(cand, problem.step_weight[sl], torch.full_like(problem.step_weight[sl], -1.0))
            best = torch.full((n_trees,), -1.0, dtype=score.dtype, device=dev).scatter_reduce(0, tree, score, "amax")
            chosen = cand & (score == best[tree])
            pick = torch.full((n_trees,), big, dtype=torch.int64, device=dev).scatter_reduce(
                0, tree, torch.where(chosen, idx, torch.full_like(idx, big)), "amin"
            )
            has = pick < big
            current = torch.where(has, pick, current)
            prev = controls[:, t - 2] if t > 1 else torch.zeros_like(controls[:, 0])
            controls[:, t - 1] = torch.where(has[:, None], result.controls[pick.clamp(max=problem.num_steps - 1)], prev)
        if shift_steps > 0:
            tail = controls[:, -1:].expand(n_trees, min(shift_steps, n_layers), controls.shape[-1])
            controls = torch.cat((controls[:, shift_steps:], tail), dim=1)[:, :n_layers]
        return cls(controls=controls)

    def initial_controls(self, problem: TrajectoryTreeProblem) -> torch.Tensor:
        """``[S, 2]`` initial guess for ``problem`` (times beyond the warm start hold its last control)."""
        ctrl = self.controls.to(dtype=problem.dtype, device=problem.device)
        if ctrl.ndim != 3 or ctrl.shape[0] not in (1, problem.num_trees) or ctrl.shape[1] < 1:
            raise ValueError(f"WarmStart.controls must be [1 or {problem.num_trees}, T, 2], got {tuple(ctrl.shape)}")
        tree = problem.step_tree if ctrl.shape[0] > 1 else torch.zeros_like(problem.step_tree)
        t_idx = (problem.step_time - 1).clamp(max=ctrl.shape[1] - 1)
        return ctrl[tree, t_idx]

