"""What one tree-iLQR solve returns: the solution of every tree, its cost and how it was reached."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from mind.planning.costs.torch_cost import CostTargets
from mind.planning.trajectory_tree import TrajectoryTreeProblem


@dataclass(frozen=True)
class SolveTimings:
    """Wall times of one solve in milliseconds."""

    total_ms: float
    setup_ms: float
    derivatives_ms: float
    backward_ms: float
    forward_ms: float
    line_search_cost_ms: float
    finalize_ms: float
    iterations: int


@dataclass(frozen=True)
class ILQRResult:
    """Solution of a batch of trajectory trees.

    Attributes:
        states: ``[S, 6]`` state after each step; controls: ``[S, 2]`` control of each step.
        cost: ``[B]`` final cost per tree; initial_cost: ``[B]`` cost of the initial guess.
        iterations: int64 ``[B]``; converged: bool ``[B]``; fallback: bool ``[B]`` (braking plan).
        timings: :class:`SolveTimings`.
        targets: the problem's per-step cost data the solve used (``MindCost.prepare``), for reuse by
            the policy reward; ``None`` for other costs.
    """

    states: torch.Tensor
    controls: torch.Tensor
    cost: torch.Tensor
    initial_cost: torch.Tensor
    iterations: torch.Tensor
    converged: torch.Tensor
    fallback: torch.Tensor
    timings: SolveTimings
    targets: CostTargets | None = None

    def first_controls(self, problem: TrajectoryTreeProblem) -> torch.Tensor:
        """``[B, 2]`` control of each tree's first step (shared by all its branches)."""
        out = torch.zeros(problem.num_trees, self.controls.shape[-1], dtype=self.controls.dtype, device=self.controls.device)
        first = problem.layer(1)
        out[problem.step_tree[first]] = self.controls[first]
        return out

