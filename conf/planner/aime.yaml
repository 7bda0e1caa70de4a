# Planner "aime": MIND: AIME scenario tree of the scene network + contingency planning (paper §IV-V).
defaults:
  - tree: aime
  - tree_closed_loop@tree: aime   # the closed-loop tree settings (planner/tree_closed_loop/aime.yaml)
  - base@_here_: network_tree
  - _self_

name: aime
optim:
  ilqr:
    costs:
      collision_margin_m: 0.75    # chosen in results/tuning/tune_collision_margin.md
      # gamma of the ego-decision term (below the optimiser's default, which NN+CP and MB+CP keep),
      # chosen on tune + tune_slow in results/tuning/tune_decision_weight.md
      decision: 0.05
