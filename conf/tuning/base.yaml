# @package _global_
# What every tuning study shares (conf/tuning/closed_loop.yaml: the Optuna studies of each planner's
# weights; conf/tuning/grid.yaml: the grid studies of the ablation rows' extras): closed-loop episodes
# on the synthetic tuning seeds only, task.num_episodes of each kind (alias tune_both in
# conf/task/closed_loop.yaml: `tune` from 3,500,000 and `tune_slow`, the slow hand-overs from
# 3,600,000, as Table III has both kinds of suite; apart from Table III's suites and every training /
# validation / test seed), maximising sim/score = avgSpd - task.score_collision_penalty * collision share - rmsAcc,
# one torch thread per job.
defaults:
  - override /task: closed_loop
  - override /data: synthetic
  - _self_

scenario: tune_both
objective: sim/score
task:
  num_threads: 1

hydra:
  sweep:
    # one fixed dir per study, so that a stopped study resumes: each finished trial or grid cell is
    # read back from its record (skip_complete: same config) and one stopped part-way goes on after
    # its last finished episode (an Optuna study's seeded sampler proposes the same trials again)
    dir: multirun/${task_name}
    # trial / cell number (its parameters are in its .hydra/overrides.yaml)
    subdir: ${hydra.job.num}
