# @package _global_
# Tune MIND (AIME) with the procedure every planner shares (conf/tuning/closed_loop.yaml): the weight
# space of hydra/sweeper/optuna_planner.yaml plus the scenario-tree knobs beta, delta and d_max,
# 40 trials x (5 `tune` + 5 `tune_slow`) episodes, maximising sim/score.
#   python evaluate.py -m experiment=tune_aime
#   python evaluate.py -m experiment=tune_aime hydra.sweeper.n_trials=2 task.num_episodes=1 \
#       sim.synthetic.config.episode_length_s=5.4                               # smoke run (5 cycles)
#   python evaluate.py -m experiment=tune_aime logger=wandb                      # + one offline wandb run per trial
# Best values: <sweep dir>/optimization_results.yaml (best_params, best_value), also logged by the
# sweeper at the end ("Best parameters: ..."); every trial's metrics.json / record.json is in
# <sweep dir>/<job number>/. The tree-only search: hydra/sweeper=optuna_aime.
defaults:
  - /tuning: closed_loop
  - override /planner: aime
  - _self_

task_name: tune_aime
hydra:
  sweeper:
    study_name: tune_aime
    params:
      planner.tree.beta: interval(3.0, 15.0)
      planner.tree.delta_rad: interval(0.26, 1.05)
      # [1, 6]: the study at dc50049 searched [3, 6] only; on the tuning seeds shallower trees drove
      # faster at equal weights with no more collisions (results/analysis/weights_and_trees/README.md)
      planner.tree.max_depth: int(interval(1, 6))
