# Planner "nn_cp": NN+CP baseline: single-shot tree of the same network + the same contingency planner.
defaults:
  - tree: ss
  - tree_closed_loop@tree: none
  - base@_here_: network_tree
  - _self_

name: nn_cp
# Chosen by experiment=tune_nn_cp (the procedure every planner is tuned with: 40 trials x 5 `tune`
# episodes, conf/tuning/closed_loop.yaml), its best trial 20 at 5a4e8ec on the planners' network:
# results/tuning/tune_nn_cp.md. The _guard / _margin / _input_budget ablation rows inherit these values.
optim:
  ilqr:
    costs:
      decision: 0.010030633895206663
      collision: 913.8834172745077
  reward:
    lambda_safe: 1.4543083852691638
    lambda_eff: 0.5125344782778358
