# Ablation row "nn_cp_margin": NN+CP with a clearance around every agent's box in the collision
# cost and the reward's safety term (the paper's cost has none). Everything else as planner=nn_cp.
defaults:
  - nn_cp
  - _self_

name: nn_cp_margin
optim:
  ilqr:
    costs:
      # chosen on 20 tune episodes per value, on top of the main row's weights (at 7bab774):
      # results/tuning/tune_nn_cp_margin.md
      collision_margin_m: 0.5
