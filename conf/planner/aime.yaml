# Planner "aime": MIND: AIME scenario tree of the scene network + contingency planning (paper §IV-V).
# Built with hydra.utils.instantiate (_partial_: the task passes the loaded predictor and data.features).
# Planning uses the first 5 s of the tree (horizon_steps 50); Table II overrides it back to 60.
defaults:
  - tree: aime
  - optim: ilqr
  - bridge: default
  - guard: emergency
  - inputs: budget
  - _self_

_target_: mind.planning.planners.NetworkTreePlanner
_partial_: true
name: aime
tree:
  horizon_steps: 50
  # compute budget of a planning cycle: the 6 most probable scenarios branch per depth (on 2 CPU
  # cores one pseudo-observation costs ~15-20 ms at any batch size); Table II keeps the uncapped tree
  max_branch_nodes: 6
  # closed loop: pseudo-observation velocities by one-step differences, chosen on the 40 tune seeds
  # (results/tune_velocity_fit.md); the tree builders' fitted 9:2 (Table II's) drove slower with more
  # collisions there (Table III under it: results/ablations/velocity_fit/table3.md)
  velocity_window_steps: 1
  velocity_fit_order: 1
  # closed loop: prune scenarios below 5 % path probability (the tree builder's default 1e-3), chosen on
  # the 40 tune seeds (results/tune_prob_floor.md); Table II keeps 1e-3
  prob_floor: 0.05
optim:
  ilqr:
    solver:
      max_iterations: 10   # real-time budget per 10 Hz cycle (warm-started from the previous plan); benchmarks solve to 30
    costs:
      collision: 1000.0    # closed loop: chosen on the tune seeds (results/tune_collision_weight.md); the optimiser's default 200
      # clearance around every agent's box in the collision cost and the reward's safety term, chosen per
      # planner on `tune` + `tune_slow` (results/tune_collision_margin.md; the paper's cost has none)
      collision_margin_m: 0.75
      # gamma of the ego-decision term, chosen on the tune seeds with and without a slow ego hand-over
      # (`tune` + `tune_slow`, results/tune_decision_weight.md; the optimiser's default 0.2, which NN+CP
      # and MB+CP keep): the tree's ego decisions follow the network's human-like ego futures, whose
      # slowing down the planner otherwise copies cycle after cycle; a smaller gamma (0.02) drove as fast
      # but collided more where the ego is handed over slowly and must yield
      decision: 0.05
