"""Contingency planning: trajectory trees, MIND costs, batched tree iLQR, reward-based selection."""

from mind.planning.costs import CostWeights, KinematicLimits, MindCost
from mind.planning.dynamics import BicycleConfig, KinematicBicycle, LinearDynamics, S, U
from mind.planning.ilqr import FallbackConfig, ILQRConfig, ILQRResult, SolverConfig, TreeILQR, WarmStart
from mind.planning.reward import (
    ContingencyPlanner,
    ContingencyPlannerConfig,
    PolicySelection,
    RewardConfig,
    load_planner_config,
    tree_rewards,
)
from mind.planning.trajectory_tree import TrajectoryTreeProblem

__all__ = [
    "S",
    "U",
    "BicycleConfig",
    "ContingencyPlanner",
    "ContingencyPlannerConfig",
    "CostWeights",
    "FallbackConfig",
    "ILQRConfig",
    "ILQRResult",
    "KinematicBicycle",
    "KinematicLimits",
    "LinearDynamics",
    "MindCost",
    "PolicySelection",
    "RewardConfig",
    "SolverConfig",
    "TrajectoryTreeProblem",
    "TreeILQR",
    "WarmStart",
    "load_planner_config",
    "tree_rewards",
]
