# Ablation row "aime_guard": MIND with the emergency braking guard (planner/guard/emergency.yaml:
# a constant-velocity check of the executed plan, the same for every planner; its horizon and margin
# were chosen in results/tuning/tune_guard.md). Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_guard
guard:
  enabled: true
