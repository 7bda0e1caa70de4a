# Network input of a planning cycle (mind.planning.planners.InputBudget, at its defaults: the
# network's own data.features, the paper's setting). A planner may cap it (the nearest agents and map
# tokens are kept): one scene evaluation costs about linearly in its tokens and a tree evaluates many.
# The input-budget ablation rows (planner=<aime|nn_cp>_input_budget) set the caps.
defaults:
  - /schema@_here_: mind.planning.planners.InputBudget
  - _self_
