# Ablation row "nn_cp_guard": NN+CP with the emergency braking guard (planner/guard/emergency.yaml:
# a constant-velocity check of the executed plan, the same for every planner; its horizon and margin
# were chosen in results/tuning/tune_guard.md). Everything else as planner=nn_cp.
defaults:
  - nn_cp
  - _self_

name: nn_cp_guard
guard:
  enabled: true
