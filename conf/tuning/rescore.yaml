# @package _global_
# The second stage of the tuning procedure (+tuning=rescore): one trial of a study (its overrides
# typed after it) scored again on task.num_episodes `rescore` + as many `rescore_slow` episodes, tuning
# seeds that no trial of the first stage ran (conf/task/closed_loop.yaml). Run by
#   python -m mind.tasks.rescore multirun/tune_<planner> [--top 5]
# which starts one job per best trial into multirun/rescore_<study>/<trial>.
defaults:
  - base
  - _self_

scenario: rescore_both
task:
  num_episodes: 25
