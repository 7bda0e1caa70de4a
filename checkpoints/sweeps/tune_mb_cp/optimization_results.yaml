name: optuna
best_params:
  planner.optim.ilqr.costs.decision: 0.15649335559000016
  planner.optim.ilqr.costs.collision: 1707.7347262910494
  planner.optim.reward.lambda_safe: 22.18456254534652
  planner.optim.reward.lambda_eff: 1.665246100943581
  planner.model.num_key_agents: 5
  planner.model.hypotheses_per_key_agent: 2
  planner.model.interaction_radius_m: 17.285747064246657
  planner.model.max_scenarios: 5
  planner.model.branch_divergence_m: 2.204494395824236
  planner.optim.reward.cvar_alpha: 0.7907177261376156
best_value: 4.744690832205685
