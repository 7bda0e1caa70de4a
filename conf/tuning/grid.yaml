# @package _global_
# One grid procedure for the ablation rows' extras (experiment=tune_<extra>: guard, margin, cap,
# input budget): the experiment's hydra.sweeper.params grid over the extra's settings, every other
# setting as the planner's main row (its tuned values), 10 + 10 episodes per cell on the tuning
# seeds (conf/tuning/base.yaml), two jobs at a time; the same grid and budget for each planner it applies
# to. The report: python -m mind.report.tuning multirun/tune_<planner> --out results/tuning
defaults:
  - base
  - override /hydra/launcher: joblib
  - _self_

task_name: tune_${planner.name}
task:
  num_episodes: 10
