# Ablation row "aime_prob_floor": MIND pruning scenarios whose path probability is below a floor while
# the tree grows (the builder's floor, the main row's, is 0.1 %). Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_prob_floor
tree:
  # chosen on 20 tune episodes per value, on top of the main row's weights (at 9f0d3b0):
  # results/tuning/tune_aime_prob_floor.md (the top of its grid)
  prob_floor: 0.1
