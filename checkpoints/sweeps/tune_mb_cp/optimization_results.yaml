name: optuna
best_params:
  planner.optim.ilqr.costs.decision: 0.11713982919961984
  planner.optim.ilqr.costs.collision: 1601.2292300367687
  planner.optim.reward.lambda_safe: 1.3722916543935744
  planner.optim.reward.lambda_eff: 1.7459699890138758
  planner.model.num_key_agents: 4
  planner.model.hypotheses_per_key_agent: 2
  planner.model.interaction_radius_m: 15.849565995117128
  planner.model.max_scenarios: 6
  planner.model.branch_divergence_m: 1.3110867943798978
  planner.optim.reward.cvar_alpha: 0.7361281196700417
best_value: 4.583446274691343
