# @package _global_
# One tuning procedure for every planner (experiment=tune_<planner>): Optuna TPE (seeded) over the
# shared search space of hydra/sweeper/optuna_planner.yaml (cost and reward weights; no collision
# clearance, which the paper's cost does not have) plus the planner's own structural knobs where it
# has them, the same trial budget, 5 + 5 episodes per trial on the tuning seeds (conf/tuning/base.yaml).
# Best values: <sweep dir>/optimization_results.yaml.
defaults:
  - base
  - override /hydra/sweeper: optuna_planner
  - _self_

task:
  num_episodes: 5
