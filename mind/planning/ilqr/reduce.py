"""Per-tree reductions of per-step values of a :class:`~mind.planning.trajectory_tree.TrajectoryTreeProblem`.

Steps of all trees of a batch are stored flat (``step_tree [S]`` names each step's tree), so a
tree's total is an ``index_add`` over its steps.
"""

from __future__ import annotations

import torch


def tree_sum(values: torch.Tensor, step_tree: torch.Tensor, n_trees: int) -> torch.Tensor:
    """Sum ``[..., S]`` per tree -> ``[..., B]``."""
    out = torch.zeros(*values.shape[:-1], n_trees, dtype=values.dtype, device=values.device)
    return out.index_add_(-1, step_tree, values)


def tree_any(flags: torch.Tensor, step_tree: torch.Tensor, n_trees: int) -> torch.Tensor:
    """``flags [S]`` bool -> ``[B]`` whether any step of the tree is flagged."""
    return tree_sum(flags.to(torch.float64 if flags.device.type == "cpu" else torch.float32), step_tree, n_trees) > 0
