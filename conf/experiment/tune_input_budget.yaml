# @package _global_
# Choose the network input caps of the ablation rows planner=<aime|nn_cp>_input_budget (the nearest
# max_agents agents and max_lanes map tokens per scene evaluation; the network reads 64 / 160) on the
# `tune` seeds, never on a Table III episode: a grid over both caps, every other setting as the
# planner's main row (its tuned values), the tuning procedure's objective sim/score, 20 `tune`
# episodes per cell, two jobs at a time; the same grid and budget for both planners.
#   python evaluate.py -m experiment=tune_input_budget                                  # MIND
#   python evaluate.py -m experiment=tune_input_budget planner=nn_cp_input_budget       # NN+CP
#   python -m mind.report.tuning multirun/tune_aime_input_budget --out results/tuning   # the report
# The chosen values (the best score) go into conf/planner/<planner>_input_budget.yaml with a link.
defaults:
  - override /task: closed_loop
  - override /data: synthetic
  - override /planner: aime_input_budget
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
      planner.inputs.max_agents: 16,32
      planner.inputs.max_lanes: 48,96
  sweep:
    dir: multirun/${task_name}
    subdir: ${hydra.job.num}
