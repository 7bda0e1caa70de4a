# @package _global_
# Table I of the paper: joint prediction, K = 6 worlds of all scored agents, official av2 metrics,
# for the MIND network (joint loss), the same network trained marginally, and constant velocity,
# on the synthetic test split (held-out seeds) of the data the networks were trained on
# (data=synthetic_av2_like, the scale runs of checkpoints/README.md) and on the AV2 samples.
#   python evaluate.py -m experiment=table1
# writes results/table1.md and results/table1.csv (paper's AV2-test rows alongside).
defaults:
  - override /task: prediction
  - _self_

hydra:
  sweeper:
    params:
      predictor: mind,marginal,constant_velocity
      data: synthetic_av2_like,av2_samples
  sweep:
    dir: multirun/table1
    subdir: ${hydra.job.override_dirname}
  callbacks:
    aggregate:
      _target_: mind.report.callbacks.AggregateTablesCallback
      spec: table1
      results_dir: results
      strict: false
      # true: write into the committed results/ folder from uncommitted code or configs, the table's
      # header saying so (else refused before any job runs: mind/report/commit_guard.py)
      allow_dirty: false
