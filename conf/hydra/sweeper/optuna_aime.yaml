# Hyper-parameter search of the AIME scenario-tree settings with Optuna's TPE sampler
# (hydra-optuna-sweeper). The task's main function must return the objective as a float
# (e.g. evaluate.py returns the metric named by its config); `direction` says which way is better:
#   maximize for rewards / coverage / avgSpd, minimize for costs, rmsAcc, maxAbsAcc, collisions.
#   python evaluate.py -m hydra/sweeper=optuna_aime experiment=table3 planner=aime \
#       hydra.sweeper.direction=minimize hydra.sweeper.n_trials=40 [hydra/launcher=joblib]
# Search space (keys of TreeConfig, conf/planner/tree): beta (uncertainty-rate tolerance,
# upstream 9), delta_rad (homotopy quantisation, upstream pi/6 = 0.524), max_depth (d_max, upstream 5).
defaults:
  - optuna
  - _self_

sampler:
  # TPE, seeded so that a study is reproducible
  seed: 0
  n_startup_trials: 10
  multivariate: true
  warn_independent_sampling: false
direction: maximize
study_name: aime_tree
# null: the study lives in memory (its trials are still recorded per job and in
# <sweep_dir>/optimization_results.yaml). A database URL ("sqlite:///optuna.db") keeps a study
# to resume, but the optuna 2.x that hydra-optuna-sweeper pins needs SQLAlchemy < 2 for that.
storage: null
n_trials: 40
# trials asked per batch and handed to the launcher together (parallel with hydra/launcher=joblib)
n_jobs: 4
# share of failed trials (a job that raised or returned no number) tolerated in one batch before
# the study stops: 0.25 = one in a batch of 4
max_failure_rate: 0.25
params:
  planner.tree.beta: interval(3.0, 15.0)
  planner.tree.delta_rad: interval(0.26, 1.05)
  planner.tree.max_depth: int(interval(3, 6))
