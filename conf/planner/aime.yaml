# Planner "aime": MIND: AIME scenario tree of the scene network + contingency planning (paper §IV-V).
defaults:
  - tree: aime
  - base@_here_: network_tree
  - _self_

name: aime
tree:
  # compute budget of a planning cycle: the 6 most probable scenarios branch per depth (on 2 CPU
  # cores one pseudo-observation costs ~15-20 ms at any batch size); Table II keeps the uncapped tree
  max_branch_nodes: 6
  # pseudo-observation velocities by one-step differences (the builders' default is a causal
  # polynomial fit, which Table II keeps), chosen in results/tuning/tune_velocity_fit.md
  velocity_window_steps: 1
  velocity_fit_order: 1
  # prune scenarios below 5 % path probability (a higher floor than the builder's default, which
  # Table II keeps), chosen in results/tuning/tune_prob_floor.md
  prob_floor: 0.05
optim:
  ilqr:
    costs:
      collision_margin_m: 0.75    # chosen in results/tuning/tune_collision_margin.md
      # gamma of the ego-decision term (below the optimiser's default, which NN+CP and MB+CP keep),
      # chosen on tune + tune_slow in results/tuning/tune_decision_weight.md
      decision: 0.05
