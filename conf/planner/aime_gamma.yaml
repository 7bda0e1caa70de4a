# Ablation row "aime_gamma": MIND with its own ego-decision weight gamma, below the optimiser's
# default that every other planner keeps (chosen on tune + tune_slow in
# results/tuning/tune_decision_weight.md). Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_gamma
optim:
  ilqr:
    costs:
      decision: 0.05
