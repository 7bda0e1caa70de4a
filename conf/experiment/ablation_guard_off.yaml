# @package _global_
# Table III ablation: every planner without its emergency braking guard (the paper's bare planners).
#   python evaluate.py -m experiment=ablation_guard_off
# writes results/ablations/guard_off/table3.{md,csv}; everything else as conf/experiment/table3.yaml.
defaults:
  - table3
  - _self_

planner:
  guard:
    enabled: false

hydra:
  sweep:
    dir: multirun/ablations/guard_off
  callbacks:
    aggregate:
      results_dir: results/ablations/guard_off
