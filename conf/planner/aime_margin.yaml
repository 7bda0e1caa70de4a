# Ablation row "aime_margin": MIND with a clearance around every agent's box in the collision
# cost and the reward's safety term (the paper's cost has none). Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_margin
optim:
  ilqr:
    costs:
      # chosen on 20 tune episodes per value: results/tuning/tune_aime_margin.md (the top of its grid)
      collision_margin_m: 1.0
