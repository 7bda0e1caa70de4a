# @package _global_
# Table III ablation: MIND's pseudo-observation velocities from the tree builders' causal degree-2
# fit over 0.9 s (Table II's setting) instead of the closed-loop planner's one-step differences
# (conf/planner/aime.yaml; chosen in results/tuning/tune_velocity_fit.md).
#   python evaluate.py -m experiment=ablation_velocity_fit
# writes results/ablations/velocity_fit/table3.{md,csv} (MIND rows); everything else as table3.
defaults:
  - table3
  - _self_

planner:
  tree:
    velocity_window_steps: 9
    velocity_fit_order: 2

hydra:
  sweeper:
    params:
      planner: aime
  sweep:
    dir: multirun/ablations/velocity_fit
  callbacks:
    aggregate:
      results_dir: results/ablations/velocity_fit
