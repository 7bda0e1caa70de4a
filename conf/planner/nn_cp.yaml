# Planner "nn_cp": NN+CP baseline: single-shot tree of the same network + the same contingency planner.
defaults:
  - tree: ss
  - tree_closed_loop@tree: none
  - base@_here_: network_tree
  - _self_

name: nn_cp
# Chosen by experiment=tune_nn_cp with the procedure every planner is tuned with, as revised at 1463967
# (README "Tuning procedure"): 40 trials x (5 `tune` + 5 `tune_slow`) episodes on tune_both
# (conf/tuning/closed_loop.yaml), objective avgSpd - 100 x collision share - rmsAcc; its 10 best trials
# scored again on 25 `rescore` + 25 `rescore_slow` unseen episodes, then the 2 best of those on
# 100 + 100 (python -m mind.tasks.rescore, conf/tuning/rescore.yaml): trial 17 of the study at 1463967,
# the best of the third stage (2.5 % collisions of 200), on the planners' network:
# results/tuning/tune_nn_cp.md, results/tuning/rescore_tune_nn_cp.md and
# results/tuning/rescore_rescore_tune_nn_cp.md. The _guard / _margin / _input_budget ablation rows inherit these values.
optim:
  ilqr:
    costs:
      decision: 0.3319830048325852
      collision: 2741.6179342723935
  reward:
    lambda_safe: 2.061657846264448
    lambda_eff: 1.763108285975124
