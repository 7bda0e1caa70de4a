# Ablation row "aime_velocity_fit": MIND's pseudo-observation velocities by one-step differences
# instead of the builder's causal polynomial fit (chosen in results/tuning/tune_velocity_fit.md).
# Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_velocity_fit
tree:
  velocity_window_steps: 1
  velocity_fit_order: 1
