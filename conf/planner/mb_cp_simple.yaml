# Planner "mb_cp_simple": the small MARC of the MB+CP ablation row: a fixed 1 s branch time, the two
# nearest agents' two most probable hypotheses each, policies scored by the expected reward
# (everything else as planner=mb_cp).
defaults:
  - mb_cp
  - _self_

name: mb_cp_simple
model:
  num_key_agents: 2
  hypotheses_per_key_agent: 2
  interaction_radius_m: 0.0
  max_scenarios: 0
  branch_step: 10
  branch_divergence_m: 0.0
optim:
  reward:
    cvar_alpha: 1.0
