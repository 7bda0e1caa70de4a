# The search every planner is tuned with (conf/tuning/closed_loop.yaml, experiment=tune_<planner>):
# Optuna's TPE sampler, seeded, the same budget, and the same weight space for all; an experiment
# adds its planner's structural knobs (AIME: beta, delta, d_max; MB+CP: branch time and hypotheses).
defaults:
  - optuna
  - _self_

sampler:
  seed: 0
  n_startup_trials: 10
  multivariate: true
  warn_independent_sampling: false
direction: maximize
storage: null
n_trials: 40
n_jobs: 2
max_failure_rate: 0.25
params:
  # gamma of the ego-decision cost term (paper: not tuned; optimiser default 0.2)
  planner.optim.ilqr.costs.decision: interval(0.0, 0.5)
  # weight of the collision cost (closed-loop value today: 1000, planner/mixin/closed_loop.yaml). Its
  # clearance is not searched: the tuned planners are Table III's main rows, the paper's setting, whose
  # cost has none; a clearance is an ablation row (planner=<base>_margin)
  planner.optim.ilqr.costs.collision: tag(log, interval(200.0, 3000.0))
  # reward weights of the policy selection (safety, efficiency)
  planner.optim.reward.lambda_safe: tag(log, interval(1.0, 30.0))
  planner.optim.reward.lambda_eff: interval(0.1, 2.0)
