# Planner "ss": single-shot tree of the scene network + contingency planning (Table II name; same as nn_cp).
# Built with hydra.utils.instantiate (_partial_: the task passes the loaded predictor and data.features).
# Planning uses the first 5 s of the tree (horizon_steps 50); Table II overrides it back to 60.
defaults:
  - tree: ss
  - optim: ilqr
  - bridge: default
  - guard: emergency
  - inputs: budget
  - _self_

_target_: mind.planning.planners.NetworkTreePlanner
_partial_: true
name: ss
tree:
  horizon_steps: 50
optim:
  ilqr:
    solver:
      max_iterations: 10   # real-time budget per 10 Hz cycle (warm-started from the previous plan); benchmarks solve to 30
    costs:
      collision: 1000.0    # closed loop: chosen on the tune seeds (results/tune_collision_weight.md); the optimiser's default 200
      collision_margin_m: 0.25   # NN+CP's (conf/planner/nn_cp.yaml; results/tune_collision_margin.md)
