# @package _global_
# Table III ablation: no clearance around the agents' boxes in any planner's collision cost (the
# paper's cost) instead of each planner's margin (results/tuning/tune_collision_margin.md).
#   python evaluate.py -m experiment=ablation_collision_margin_0
# writes results/ablations/collision_margin_0/table3.{md,csv}; everything else as table3.
defaults:
  - table3
  - _self_

planner:
  optim:
    ilqr:
      costs:
        collision_margin_m: 0.0

hydra:
  sweep:
    dir: multirun/ablations/collision_margin_0
  callbacks:
    aggregate:
      results_dir: results/ablations/collision_margin_0
