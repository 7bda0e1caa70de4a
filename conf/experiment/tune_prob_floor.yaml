# @package _global_
# Choose the pruning floor of the ablation row planner=aime_prob_floor (MIND pruning scenarios whose
# path probability is below it while the tree grows; the main row keeps the builder's 0.001) on the
# tuning seeds, never on a Table III episode, by the grid procedure of conf/tuning/grid.yaml.
#   python evaluate.py -m experiment=tune_prob_floor
#   python -m mind.report.tuning multirun/tune_aime_prob_floor --out results/tuning    # the report
# The chosen value (the best score) goes into conf/planner/aime_prob_floor.yaml with a link to the report.
defaults:
  - /tuning: grid
  - override /planner: aime_prob_floor
  - _self_

hydra:
  sweeper:
    params:
      planner.tree.prob_floor: 0.01,0.02,0.05,0.1
