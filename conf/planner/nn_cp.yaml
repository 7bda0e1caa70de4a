# Planner "nn_cp": NN+CP baseline: single-shot tree of the same network + the same contingency planner.
defaults:
  - tree: ss
  - tree_closed_loop@tree: none
  - base@_here_: network_tree
  - _self_

name: nn_cp
# Chosen by experiment=tune_nn_cp (the procedure every planner is tuned with: 40 trials x
# (5 `tune` + 5 `tune_slow`) episodes on tune_both, conf/tuning/closed_loop.yaml; then its 5 best trials
# scored again on 25 `rescore` + 25 `rescore_slow` unseen episodes, python -m mind.tasks.rescore,
# conf/tuning/rescore.yaml; then the 2 best of those on 100 + 100): trial 35 of the study at dc50049,
# the best of the second stage (at 1798ab1's code) and of the third (at 0c530f9), on the planners'
# network: results/tuning/tune_nn_cp.md, results/tuning/rescore_tune_nn_cp.md and
# results/tuning/rescore_rescore_tune_nn_cp.md. The _guard / _margin / _input_budget ablation rows inherit these values.
optim:
  ilqr:
    costs:
      decision: 0.13404984640875658
      collision: 1483.3420540548518
  reward:
    lambda_safe: 9.397785732840362
    lambda_eff: 0.197199650476106
