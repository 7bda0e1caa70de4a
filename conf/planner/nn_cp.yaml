# Planner "nn_cp": NN+CP baseline: single-shot tree of the same network + the same contingency planner.
defaults:
  - tree: ss
  - tree_closed_loop@tree: none
  - base@_here_: network_tree
  - _self_

name: nn_cp
# Chosen by experiment=tune_nn_cp (the procedure every planner is tuned with: 40 trials x
# (5 `tune` + 5 `tune_slow`) episodes on tune_both, conf/tuning/closed_loop.yaml), its best trial 15 at dc50049 on the planners' network:
# results/tuning/tune_nn_cp.md. The _guard / _margin / _input_budget ablation rows inherit these values.
optim:
  ilqr:
    costs:
      decision: 0.19064433024034533
      collision: 276.67837173785796
  reward:
    lambda_safe: 16.883934856339614
    lambda_eff: 1.5351003620091146
