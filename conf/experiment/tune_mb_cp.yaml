# @package _global_
# Tune MB+CP with the procedure every planner shares (conf/tuning/closed_loop.yaml): the weight space
# of hydra/sweeper/optuna_planner.yaml plus its hypotheses' structure (branch time in 0.1 s steps,
# key agents, hypotheses per key agent), 40 trials x 5 `tune` episodes.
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
      planner.model.branch_step: int(interval(5, 20))
      planner.model.num_key_agents: int(interval(1, 4))
      planner.model.hypotheses_per_key_agent: int(interval(2, 3))
