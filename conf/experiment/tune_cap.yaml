# @package _global_
# Choose the branching cap of the ablation row planner=aime_cap (MIND's AIME tree with at most
# max_branch_nodes scenarios branching per depth) on the tuning seeds, never on a Table III episode,
# by the grid procedure of conf/tuning/grid.yaml.
#   python evaluate.py -m experiment=tune_cap
#   python -m mind.report.tuning multirun/tune_aime_cap --out results/tuning    # the report
# The chosen value (the best score) goes into conf/planner/aime_cap.yaml with a link to the report.
defaults:
  - /tuning: grid
  - override /planner: aime_cap
  - _self_

hydra:
  sweeper:
    params:
      planner.tree.max_branch_nodes: 2,4,8,16
