# @package _global_
# Table II of the paper: effectiveness of AIME against SS and BF-SRCH (50 sequences per kind,
# horizon 60 steps, same network and delta for all three methods).
#   python evaluate.py -m experiment=table2
# Jobs: planner x data.kind (hydra.sweeper.params below); one job alone, e.g.
#   python evaluate.py -m experiment=table2 planner=aime data.kind=intersection
# quick variant (minutes): task.num_sequences=3 planner.tree.max_depth=3 task.reference.max_depth=3
# The sweep dir is fixed, so re-running the command resumes it (complete jobs are skipped); the
# BF-SRCH reference of every sequence is cached (task.reference_cache_dir) and shared by the jobs.
# At the end results/table2.md and results/table2.csv are written (ours beside the paper's, with
# the command and git revision), and the intersection AIME job draws results/figures/fig9_trees.png.
defaults:
  - override /task: aime_effectiveness
  - _self_

planner:
  tree:
    horizon_steps: 60
    # AIME's uncertainty tolerance for this study: chosen on 15 validation intersections (task.split=val,
    # seeds apart from the test sequences) as the best coverage of beta in {2,3,4,5,7,9}; the upstream 9
    # (the TreeConfig default, also the closed-loop planner's) branches later with this network.
    # See results/tuning/table2_beta_val.md.
    beta: 3.0

task:
  num_sequences: 50
  render_figure: true
  figure:
    kind: intersection
    method: aime
    trees:
      aime:
        beta: ${planner.tree.beta}   # Fig. 9's AIME panel is the study's AIME

hydra:
  sweeper:
    params:
      planner: ss,aime,bf_srch
      data.kind: highway,street,intersection
  sweep:
    dir: multirun/table2
    subdir: ${hydra.job.override_dirname}
  callbacks:
    aggregate:
      _target_: mind.report.callbacks.AggregateTablesCallback
      spec: table2
      # relative to the launch directory; callbacks are built before Hydra's runtime config exists,
      # so this cannot follow ${results_dir} (override hydra.callbacks.aggregate.results_dir=DIR)
      results_dir: results
      # true: a failed aggregation makes the command exit non-zero (the jobs' records stay)
      strict: false
      # true: write into the committed results/ folder from uncommitted code or configs, the table's
      # header saying so (else refused before any job runs: mind/report/commit_guard.py)
      allow_dirty: false
