# Planner variant "ss" (draft): the ss scenario-tree builder + the contingency-planning optimiser.
# Planning uses the first 5 s of the tree (horizon_steps 50); Table II overrides it back to 60.
defaults:
  - tree: ss
  - optim: ilqr
  - _self_

name: ss
tree:
  horizon_steps: 50
