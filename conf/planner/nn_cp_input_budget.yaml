# Ablation row "nn_cp_input_budget": NN+CP reading at most the nearest agents (ego included) and
# map tokens per scene evaluation (mind.planning.planners.InputBudget), below the
# network's own data.features: one evaluation costs about linearly in its tokens and a tree evaluates
# many. An ablation row only (the main row reads the network's own 64 agents / 160 tokens).
# Everything else as planner=nn_cp.
defaults:
  - nn_cp
  - _self_

name: nn_cp_input_budget
inputs:
  # chosen on 20 tune episodes per cell, on top of the main row's weights (at 7bab774):
  # results/tuning/tune_nn_cp_input_budget.md. 16 and 32 agents score the same (the synthetic intersections
  # hold few agents); the tie goes to the larger budget, the nearer to the network's own input
  max_agents: 32
  max_lanes: 48
