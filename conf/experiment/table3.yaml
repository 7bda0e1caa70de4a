# @package _global_
# Table III of the paper: closed-loop planning.
#   python evaluate.py -m experiment=table3 planner=mb_cp,nn_cp,aime
#   python evaluate.py -m experiment=table3 planner=mb_cp,nn_cp,aime task.num_episodes=5   # quick
# Jobs: planner x scenario in {scen1, scen2, scen3} (AV2 samples of ../shared/av2_samples when
# present, else synthetic stand-ins), `suite` (task.num_episodes synthetic intersections with
# reactive agents) and `suite_slow` (as many whose ego is handed over at <= 5 m/s). At the end,
# results/table3.{md,csv} are written beside the paper's numbers.
defaults:
  - override /task: closed_loop
  - override /data: av2
  - _self_

task_name: table3
data:
  root: ${paths.root_dir}/../shared/av2_samples
task:
  num_episodes: 100
  num_threads: 1

hydra:
  sweeper:
    params:
      scenario: scen1,scen2,scen3,suite,suite_slow
  sweep:
    dir: multirun/table3
    subdir: ${hydra.job.override_dirname}
  callbacks:
    aggregate:
      _target_: mind.report.callbacks.AggregateTablesCallback
      spec: table3
      # relative to the launch directory (callbacks are built before Hydra's runtime config)
      results_dir: results
      strict: false
