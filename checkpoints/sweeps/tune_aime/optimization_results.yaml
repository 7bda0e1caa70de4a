name: optuna
best_params:
  planner.optim.ilqr.costs.decision: 0.07134040265668994
  planner.optim.ilqr.costs.collision: 990.5746352975566
  planner.optim.reward.lambda_safe: 1.3441795839184456
  planner.optim.reward.lambda_eff: 1.6915133237283582
  planner.tree.beta: 7.399489865845057
  planner.tree.delta_rad: 0.5366871489697405
  planner.tree.max_depth: 6
best_value: 6.495873261134831
