# @package _global_
# Choose the collision clearance of the ablation rows planner=<aime|nn_cp|mb_cp>_margin (the boundary
# of every agent's box in the collision cost and the reward's safety term grows by collision_margin_m;
# the paper's cost has none) on the tuning seeds, never on a Table III episode, for each planner on
# its own, by the grid procedure of conf/tuning/grid.yaml.
#   python evaluate.py -m experiment=tune_margin                          # MIND
#   python evaluate.py -m experiment=tune_margin planner=nn_cp_margin     # NN+CP (mb_cp_margin: MB+CP)
#   python -m mind.report.tuning multirun/tune_aime_margin --out results/tuning   # the report
# The chosen value (the best score) goes into conf/planner/<planner>_margin.yaml with a link.
defaults:
  - /tuning: grid
  - override /planner: aime_margin
  - _self_

hydra:
  sweeper:
    params:
      planner.optim.ilqr.costs.collision_margin_m: 0.25,0.5,0.75,1.0
