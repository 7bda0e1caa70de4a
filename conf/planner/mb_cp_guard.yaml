# Ablation row "mb_cp_guard": MB+CP with the emergency braking guard (planner/guard/emergency.yaml:
# a constant-velocity check of the executed plan; its horizon and clearance are chosen for each
# planner by the same grid on the tune seeds, experiment=tune_guard). Everything else as planner=mb_cp.
defaults:
  - mb_cp
  - _self_

name: mb_cp_guard
guard:
  enabled: true
  # chosen on 20 tune episodes per cell (horizon_s: the guard's default, 1 s): results/tuning/tune_mb_cp_guard.md
  margin_m: 0.3
