# Planner "aime": MIND: AIME scenario tree of the scene network + contingency planning (paper §IV-V).
# Built with hydra.utils.instantiate (_partial_: the task passes the loaded predictor and data.features).
# Planning uses the first 5 s of the tree (horizon_steps 50); Table II overrides it back to 60.
defaults:
  - tree: aime
  - optim: ilqr
  - bridge: default
  - _self_

_target_: mind.planning.planners.NetworkTreePlanner
_partial_: true
name: aime
tree:
  horizon_steps: 50
