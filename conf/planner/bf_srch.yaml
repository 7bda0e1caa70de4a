# Planner variant "bf_srch" (draft): the bf_srch scenario-tree builder + the contingency-planning optimiser.
# Planning uses the first 5 s of the tree (horizon_steps 50); Table II overrides it back to 60.
defaults:
  - tree: bf_srch
  - optim: ilqr
  - _self_

name: bf_srch
tree:
  horizon_steps: 50
