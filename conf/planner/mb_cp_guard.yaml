# Ablation row "mb_cp_guard": MB+CP with the emergency braking guard (planner/guard/emergency.yaml:
# a constant-velocity check of the executed plan, the same for every planner; its horizon and margin
# were chosen in results/tuning/tune_guard.md). Everything else as planner=mb_cp.
defaults:
  - mb_cp
  - _self_

name: mb_cp_guard
guard:
  enabled: true
