# Planner variant "aime" (draft): the aime scenario-tree builder + the contingency-planning optimiser.
# Planning uses the first 5 s of the tree (horizon_steps 50); Table II overrides it back to 60.
defaults:
  - tree: aime
  - optim: ilqr
  - _self_

name: aime
tree:
  horizon_steps: 50
