name: optuna
best_params:
  planner.optim.ilqr.costs.decision: 0.14771419232772237
  planner.optim.ilqr.costs.collision: 294.97204139118446
  planner.optim.reward.lambda_safe: 7.825257089125485
  planner.optim.reward.lambda_eff: 1.8515179087101032
best_value: 6.491237404405706
