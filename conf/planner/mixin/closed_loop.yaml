# The closed-loop settings of every planner (mixed into planner/base/network_tree.yaml and
# planner/mb_cp.yaml at the planner's package): the trajectory optimiser of a 10 Hz planning cycle.
optim:
  ilqr:
    solver:
      # real-time budget per cycle, warm-started from the previous plan (the benchmarks solve to the
      # solver's default)
      max_iterations: 10
    costs:
      collision: 1000.0           # chosen on the tune seeds: results/tuning/tune_collision_weight.md
      # no clearance around the agents' boxes (collision_margin_m 0, the paper's cost): the margin
      # ablation rows (planner=<aime|nn_cp|mb_cp>_margin) add one
