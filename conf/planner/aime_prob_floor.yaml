# Ablation row "aime_prob_floor": MIND pruning scenarios below 5 % path probability (the builder's
# floor is 0.1 %; chosen in results/tuning/tune_prob_floor.md). Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_prob_floor
tree:
  prob_floor: 0.05
