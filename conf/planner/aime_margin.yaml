# Ablation row "aime_margin": MIND with a clearance around every agent's box in the collision
# cost and the reward's safety term (the paper's cost has none). Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_margin
optim:
  ilqr:
    costs:
      # chosen on 20 tune episodes per value, on top of the main row's weights (at 7bab774):
      # results/tuning/tune_aime_margin.md
      collision_margin_m: 0.25
