# @package _global_
# Choose the emergency braking guard's settings of the ablation rows planner=<aime|nn_cp|mb_cp>_guard
# (planner/guard/emergency.yaml: horizon of the constant-velocity check and its clearance) on the
# tuning seeds, never on a Table III episode, for each planner on its own, by the grid procedure of
# conf/tuning/grid.yaml.
#   python evaluate.py -m experiment=tune_guard                           # MIND
#   python evaluate.py -m experiment=tune_guard planner=nn_cp_guard       # NN+CP (mb_cp_guard: MB+CP)
#   python -m mind.report.tuning multirun/tune_aime_guard --out results/tuning   # the report
# The chosen values (the best score) go into conf/planner/<planner>_guard.yaml with a link.
defaults:
  - /tuning: grid
  - override /planner: aime_guard
  - _self_

hydra:
  sweeper:
    params:
      planner.guard.horizon_s: 1.0,1.5
      planner.guard.margin_m: 0.0,0.3
