# @package _global_
# Choose the emergency braking guard's settings of the ablation rows planner=<aime|nn_cp|mb_cp>_guard
# (planner/guard/emergency.yaml: horizon of the constant-velocity check and its clearance) on the
# `tune` seeds, never on a Table III episode, for each planner on its own: a grid over both settings,
# every other setting as the planner's main row (its tuned values), the tuning procedure's objective
# sim/score, 20 `tune` episodes per cell, two jobs at a time; the same grid and budget for each.
#   python evaluate.py -m experiment=tune_guard                           # MIND
#   python evaluate.py -m experiment=tune_guard planner=nn_cp_guard       # NN+CP (mb_cp_guard: MB+CP)
#   python -m mind.report.tuning multirun/tune_aime_guard --out results/tuning   # the report
# The chosen values (the best score) go into conf/planner/<planner>_guard.yaml with a link.
defaults:
  - override /task: closed_loop
  - override /data: synthetic
  - override /planner: aime_guard
  - override /hydra/launcher: joblib
  - _self_

task_name: tune_${planner.name}
scenario: tune
objective: sim/score
task:
  num_episodes: 20
  num_threads: 1

hydra:
  sweeper:
    params:
      planner.guard.horizon_s: 1.0,1.5
      planner.guard.margin_m: 0.0,0.3
  sweep:
    dir: multirun/${task_name}
    subdir: ${hydra.job.num}
