# Ablation row "aime_margin": MIND with a clearance around every agent's box in the collision
# cost and the reward's safety term (the paper's cost has none). Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_margin
optim:
  ilqr:
    costs:
      collision_margin_m: 0.75   # chosen per planner on tune + tune_slow: results/tuning/tune_collision_margin.md
