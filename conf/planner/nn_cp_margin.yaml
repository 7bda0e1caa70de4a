# Ablation row "nn_cp_margin": NN+CP with a clearance around every agent's box in the collision
# cost and the reward's safety term (the paper's cost has none). Everything else as planner=nn_cp.
defaults:
  - nn_cp
  - _self_

name: nn_cp_margin
optim:
  ilqr:
    costs:
      collision_margin_m: 0.25   # chosen per planner on tune + tune_slow: results/tuning/tune_collision_margin.md
