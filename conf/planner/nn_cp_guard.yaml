# Ablation row "nn_cp_guard": NN+CP with the emergency braking guard (planner/guard/emergency.yaml:
# a constant-velocity check of the executed plan; its horizon and clearance are chosen for each
# planner by the same grid on the tune seeds, experiment=tune_guard). Everything else as planner=nn_cp.
defaults:
  - nn_cp
  - _self_

name: nn_cp_guard
guard:
  enabled: true
  # chosen on 20 tune episodes per cell (horizon_s: the guard's default, 1 s): results/tuning/tune_nn_cp_guard.md
  margin_m: 0.3
