name: optuna
best_params:
  planner.optim.ilqr.costs.decision: 0.008607711290537778
  planner.optim.ilqr.costs.collision: 818.2539626608897
  planner.optim.reward.lambda_safe: 1.4375676463367963
  planner.optim.reward.lambda_eff: 0.22958315011299696
  planner.tree.beta: 6.114435679537509
  planner.tree.delta_rad: 1.0239997491218356
  planner.tree.max_depth: 5
best_value: 6.7190902004584
