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
      # clearance around every agent's box in the collision cost and the reward's safety term: NN+CP's,
      # chosen on tune + tune_slow (results/tuning/tune_collision_margin.md), which SS and BF-SRCH
      # keep; MIND and MB+CP state their own
      collision_margin_m: 0.25
