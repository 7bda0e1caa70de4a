# @package _global_
# Tune NN+CP with the procedure every planner shares (conf/tuning/closed_loop.yaml): the weight space
# of hydra/sweeper/optuna_planner.yaml (its single-shot tree has no structural knob), 40 trials x
# (5 `tune` + 5 `tune_slow`) episodes.
#   python evaluate.py -m experiment=tune_nn_cp
#   python evaluate.py -m experiment=tune_nn_cp hydra.sweeper.n_trials=2 task.num_episodes=1 \
#       sim.synthetic.config.episode_length_s=5.4                                  # smoke run
defaults:
  - /tuning: closed_loop
  - override /planner: nn_cp
  - _self_

task_name: tune_nn_cp
hydra:
  sweeper:
    study_name: tune_nn_cp
