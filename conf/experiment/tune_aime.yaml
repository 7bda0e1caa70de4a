# @package _global_
# Tune the AIME scenario-tree settings (planner.tree.beta, delta_rad, max_depth: the search space of
# conf/hydra/sweeper/optuna_aime.yaml) in closed loop with Optuna's TPE sampler:
#   python evaluate.py -m experiment=tune_aime                                  # 40 trials x 5 episodes
#   python evaluate.py -m experiment=tune_aime hydra.sweeper.n_trials=2 task.num_episodes=1 \
#       sim.synthetic.config.episode_length_s=5.4                               # smoke run (5 cycles)
#   python evaluate.py -m experiment=tune_aime logger=wandb                      # + one offline wandb run per trial
# Each trial runs the MIND planner on task.num_episodes synthetic intersections with reactive agents
# (alias `tune`: seeds 3,500,000 + seed + i, apart from Table III's suite at 3,000,000.. and from every
# training / validation / test seed) and returns sim/score = avgSpd - 10 * collision share - rmsAcc
# (mind/tasks/closed_loop.py), maximised.
# Best values: <sweep dir>/optimization_results.yaml (best_params, best_value), also logged by the
# sweeper at the end ("Best parameters: ..."); every trial's metrics.json / record.json is in
# <sweep dir>/<job number>/.
defaults:
  - override /task: closed_loop
  - override /planner: aime
  - override /data: synthetic
  - override /hydra/sweeper: optuna_aime
  - _self_

task_name: tune_aime
scenario: tune
objective: sim/score
task:
  num_episodes: 5
  num_threads: 1
  aliases:
    tune: {suite: true, first_seed: 3500000, kind: intersection}

hydra:
  sweeper:
    direction: maximize
    study_name: tune_aime
    n_trials: 40
  sweep:
    dir: multirun/tune_aime/${now:%Y-%m-%d}/${now:%H-%M-%S}
    # trial number (the trial's parameters are in its .hydra/overrides.yaml)
    subdir: ${hydra.job.num}
