# @package _global_
# The second stage of the tuning procedure (+tuning=rescore): one trial of a study (its overrides
# typed after it) scored again on task.num_episodes `rescore` + as many `rescore_slow` episodes, tuning
# seeds that no trial of the first stage ran (conf/task/closed_loop.yaml). Run by
#   python -m mind.tasks.rescore multirun/tune_<planner>          # its 10 best trials (--top)
# which starts one job per best trial into multirun/rescore_<study>/<trial>. The third stage, the same
# for every planner: the two best of the second stage on 100 + 100 of these episodes (the second
# stage's 25 + 25 among them), whose best is the chosen trial:
#   python -m mind.tasks.rescore multirun/rescore_tune_<planner> --top 2 --episodes 100
defaults:
  - base
  - _self_

scenario: rescore_both
task:
  num_episodes: 25
