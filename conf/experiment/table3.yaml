# @package _global_
# Table III of the paper: closed-loop planning.
#   python evaluate.py -m experiment=table3
#   python evaluate.py -m experiment=table3 task.num_episodes=5            # quick
#   python evaluate.py -m experiment=table3 planner=aime scenario=scen1    # one job
# Jobs: planner x scenario (hydra.sweeper.params below), scenario in {scen1, scen2, scen3} (AV2
# samples of ../shared/av2_samples when present, else synthetic stand-ins), `suite`
# (task.num_episodes synthetic intersections with reactive agents) and `suite_slow` (as many whose
# ego is handed over at <= 5 m/s); two jobs at a time (hydra/launcher=joblib, one torch thread
# each); a stopped sweep resumes (skip_complete, and each job after its last finished episode).
# Planners: the paper's three in the paper's setting (mind.report.labels.PAPER_PLANNERS: the main
# rows, results/table3.{md,csv}, beside the paper's numbers) and each one's ablation rows, the
# paper's planner plus one extra (conf/planner/<base>_<extra>.yaml, mind.report.labels.ABLATIONS:
# results/table3_ablations.{md,csv}).
defaults:
  - override /task: closed_loop
  - override /data: av2
  - override /hydra/launcher: joblib
  - _self_

task_name: table3
data:
  root: ${paths.root_dir}/../shared/av2_samples
task:
  # episodes per synthetic suite, the same seeds for every planner: with 300 a collision share of 5 %
  # has a Wilson 95 % interval of [3.1, 8.1] %, and paired tests on the seeds rank planners
  num_episodes: 300
  num_threads: 1

hydra:
  sweeper:
    params:
      planner: >-
        mb_cp,nn_cp,aime,
        mb_cp_simple,mb_cp_guard,nn_cp_guard,aime_guard,mb_cp_margin,nn_cp_margin,aime_margin,
        nn_cp_input_budget,aime_input_budget,aime_cap,aime_velocity_fit,aime_prob_floor
      scenario: scen1,scen2,scen3,suite,suite_slow
  sweep:
    dir: multirun/table3
    subdir: ${hydra.job.override_dirname}
  callbacks:
    aggregate:
      _target_: mind.report.callbacks.AggregateTablesCallback
      spec: [table3, table3_ablations]
      # relative to the launch directory (callbacks are built before Hydra's runtime config)
      results_dir: results
      strict: false
      # true: write into the committed results/ folder from uncommitted code or configs, the table's
      # header saying so (else refused before any job runs: mind/report/commit_guard.py)
      allow_dirty: false
