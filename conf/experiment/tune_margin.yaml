# @package _global_
# Choose the collision clearance of the ablation rows planner=<aime|nn_cp|mb_cp>_margin (the boundary
# of every agent's box in the collision cost and the reward's safety term grows by collision_margin_m;
# the paper's cost has none) on the `tune` seeds, never on a Table III episode, for each planner on
# its own: a grid over the clearance, every other setting as the planner's main row (its tuned values),
# the tuning procedure's objective sim/score, 20 `tune` episodes per value, two jobs at a time; the same
# grid and budget for each.
#   python evaluate.py -m experiment=tune_margin                          # MIND
#   python evaluate.py -m experiment=tune_margin planner=nn_cp_margin     # NN+CP (mb_cp_margin: MB+CP)
#   python -m mind.report.tuning multirun/tune_aime_margin --out results/tuning   # the report
# The chosen value (the best score) goes into conf/planner/<planner>_margin.yaml with a link.
defaults:
  - override /task: closed_loop
  - override /data: synthetic
  - override /planner: aime_margin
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
      planner.optim.ilqr.costs.collision_margin_m: 0.25,0.5,0.75,1.0
  sweep:
    dir: multirun/${task_name}
    subdir: ${hydra.job.num}
