# @package _global_
# Choose the branching cap of the ablation row planner=aime_cap (MIND's AIME tree with at most
# max_branch_nodes scenarios branching per depth) on the `tune` seeds, never on a Table III episode:
# a grid over the cap, every other setting as planner=aime (its tuned weights and tree knobs), the
# tuning procedure's objective sim/score, 20 `tune` episodes per value, two jobs at a time.
#   python evaluate.py -m experiment=tune_cap
#   python -m mind.report.tuning multirun/tune_aime_cap --out results/tuning    # the report
# The chosen value (the best score) goes into conf/planner/aime_cap.yaml with a link to the report.
defaults:
  - override /task: closed_loop
  - override /data: synthetic
  - override /planner: aime_cap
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
      planner.tree.max_branch_nodes: 2,4,8,16
  sweep:
    dir: multirun/${task_name}
    subdir: ${hydra.job.num}
