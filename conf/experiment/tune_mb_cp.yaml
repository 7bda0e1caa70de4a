# @package _global_
# Tune MB+CP with the procedure every planner shares (conf/tuning/closed_loop.yaml): the weight space
# of hydra/sweeper/optuna_planner.yaml plus its MARC structure (key agents, their hypotheses and
# interaction radius, scenarios kept, the divergence that ends the trunk, the CVaR tail mass),
# 40 trials x (5 `tune` + 5 `tune_slow`) episodes.
#   python evaluate.py -m experiment=tune_mb_cp
defaults:
  - /tuning: closed_loop
  - override /planner: mb_cp
  - _self_

task_name: tune_mb_cp
hydra:
  sweeper:
    study_name: tune_mb_cp
    params:
      planner.model.num_key_agents: int(interval(1, 6))
      planner.model.hypotheses_per_key_agent: int(interval(2, 3))
      planner.model.interaction_radius_m: interval(4.0, 20.0)
      planner.model.max_scenarios: int(interval(4, 16))
      planner.model.branch_divergence_m: interval(0.5, 3.0)
      planner.optim.reward.cvar_alpha: interval(0.2, 1.0)
