# @package _global_
# Table III ablation: MIND at the optimiser's ego-decision weight gamma = 0.2 (NN+CP's and MB+CP's)
# instead of its own 0.05 (conf/planner/aime.yaml; chosen in results/tuning/tune_decision_weight.md).
#   python evaluate.py -m experiment=ablation_decision_weight_0.2
# writes results/ablations/decision_weight_0.2/table3.{md,csv} (MIND rows); everything else as table3.
defaults:
  - table3
  - _self_

planner:
  optim:
    ilqr:
      costs:
        decision: 0.2

hydra:
  sweeper:
    params:
      planner: aime
  sweep:
    dir: multirun/ablations/decision_weight_0.2
  callbacks:
    aggregate:
      results_dir: results/ablations/decision_weight_0.2
