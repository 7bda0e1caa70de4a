# Trajectory optimiser of the contingency planner: batched tree iLQR + reward-based selection
# (mind.planning.reward.ContingencyPlannerConfig with its nodes ilqr.{dynamics, limits, costs,
# solver, fallback} and reward, every field at its dataclass default; units and meanings in the
# dataclasses' docstrings). The closed-loop planners change the solver budget, the collision weight
# and margin (planner/mixin/closed_loop.yaml); the benchmarks solve this file as it is. The ego
# footprint offset (ilqr.costs.ego_offset_m) is set per episode by the closed-loop task from its
# simulator's config.ego_box_offset_m (AV2: 1.4, the logged rear axle; synthetic: 0.0).
defaults:
  - /schema@_here_: mind.planning.reward.ContingencyPlannerConfig
  - _self_
