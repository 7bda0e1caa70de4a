# Ablation row "nn_cp_guard": NN+CP with the emergency braking guard (planner/guard/emergency.yaml:
# a constant-velocity check of the executed plan; its horizon and clearance are chosen for each
# planner by the same grid on the tune seeds, experiment=tune_guard). Everything else as planner=nn_cp.
defaults:
  - nn_cp
  - _self_

name: nn_cp_guard
guard:
  enabled: true
  # horizon_s and margin_m: the guard's defaults (1 s, 0 m) are this row's choice on 20 tune episodes per
  # cell, on top of the main row's weights (at 7bab774): results/tuning/tune_nn_cp_guard.md
