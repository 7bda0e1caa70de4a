# The planners on a scenario tree of the scene network (aime, nn_cp, ss, bf_srch): each selects its
# tree preset (planner/tree) and extends this file. Built with hydra.utils.instantiate (_partial_:
# the task passes the loaded predictor and data.features).
defaults:
  - /planner/optim@optim: ilqr
  - /planner/bridge@bridge: default
  - /planner/guard@guard: emergency
  - /planner/inputs@inputs: budget
  - /planner/mixin@_here_: closed_loop
  - _self_

_target_: mind.planning.planners.NetworkTreePlanner
_partial_: true
tree:
  horizon_steps: 50   # planning uses the first 5 s of the tree; Table II (experiment=table2) plans 60
