# @package _global_
# One tuning procedure for every planner (experiment=tune_<planner>): Optuna TPE (seeded) over the
# shared search space of hydra/sweeper/optuna_planner.yaml (cost and reward weights; no collision
# clearance, which the paper's cost does not have) plus the planner's own structural knobs where it
# has them, the same trial budget, on the
# `tune` seeds only (task.aliases in conf/task/closed_loop.yaml: 3,500,000.., apart from Table III's
# suites and every training / validation / test seed), maximising sim/score = avgSpd
# - 10 * collision share - rmsAcc. Best values: <sweep dir>/optimization_results.yaml.
defaults:
  - override /task: closed_loop
  - override /data: synthetic
  - override /hydra/sweeper: optuna_planner
  - _self_

scenario: tune
objective: sim/score
task:
  num_episodes: 5
  num_threads: 1

hydra:
  sweep:
    # one fixed dir per study, so that a stopped study resumes: the seeded sampler proposes the same
    # trials again, each finished trial is read back from its record (skip_complete: same config) and
    # a trial stopped part-way goes on after its last finished episode
    dir: multirun/${task_name}
    # trial number (the trial's parameters are in its .hydra/overrides.yaml)
    subdir: ${hydra.job.num}
