name: optuna
best_params:
  planner.optim.ilqr.costs.decision: 0.19064433024034533
  planner.optim.ilqr.costs.collision: 276.67837173785796
  planner.optim.reward.lambda_safe: 16.883934856339614
  planner.optim.reward.lambda_eff: 1.5351003620091146
best_value: 6.392265851179001
