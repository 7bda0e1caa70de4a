# Planner "mb_cp_simple": the small MARC of the MB+CP ablation row: a fixed 1 s branch time (branch_step
# at its default, 10 steps), the two nearest agents' two most probable hypotheses each, policies scored
# by the expected reward (everything else as planner=mb_cp).
defaults:
  - mb_cp
  - _self_

name: mb_cp_simple
model:
  num_key_agents: 2
  # hypotheses_per_key_agent: 2, as planner=mb_cp's tuned value (conf/planner/mb_cp.yaml)
  interaction_radius_m: 0.0   # the nearest agents, however far
  max_scenarios: 0            # every combination
  branch_divergence_m: 0.0    # the fixed branch_step
optim:
  reward:
    cvar_alpha: 1.0
