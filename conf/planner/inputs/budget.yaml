# Network input of a planning cycle (mind.planning.planners.InputBudget, at its defaults): the
# nearest agents and map tokens, capped below the network's data.features. One scene evaluation costs
# about linearly in its tokens and a tree evaluates many; at 5 s horizons the defaults hold everything
# the planner reacts to. null keeps the network's value.
defaults:
  - /schema@_here_: mind.planning.planners.InputBudget
  - _self_
