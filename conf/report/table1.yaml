# Table I of the paper: joint (scene-level) prediction, K = 6 worlds of all scored agents.
# Loaded by mind.report.table_spec.load_table_spec (TableSpec); used by
#   python evaluate.py -m experiment=table1   (AggregateTablesCallback, spec: table1)
# rows[].source: an override key / Hydra group / config path of each job; labels give display
# names and the row order. columns[].metric: flattened key of the job's metrics.json
# (mind.tasks.prediction.summarise -> {"overall": {...}}). paper: "<row values joined by />" ->
# column key -> the paper's number (null where none).
name: table1
title: "Table I: joint prediction (K = 6)"
reference: "MIND paper, Table I (AV2 motion-forecasting test split); ours on the evaluated split of each job"
aggregate: mean
rows:
  - name: split
    source: data
    labels:
      synthetic: synthetic test split
      synthetic_av2_like: synthetic test split (AV2-like world + sample maps)
      av2_samples: AV2 samples (4)
      av2_test: AV2 test split (paper)
  - name: method
    source: predictor
    labels:
      fjmp: FJMP
      ffinet: FFINet
      mind: MIND
      marginal: MIND (marginal)
      constant_velocity: Constant velocity
columns:
  - {key: ade, metric: overall/avg_min_ade6, header: avgMinADE6 (m), fmt: .2f}
  - {key: fde, metric: overall/avg_min_fde6, header: avgMinFDE6 (m), fmt: .2f}
  - {key: mr, metric: overall/actor_mr6, header: actorMR6, fmt: .2f}
  - {key: cr, metric: overall/actor_cr6, header: actorCR6, fmt: .3f}
  - {key: brier, metric: overall/avg_brier_min_fde6, header: avgBrierMinFDE6 (m), fmt: .2f}
  # share of predicted mean steps a road user could drive (mind.metrics.prediction.plausible_steps)
  - {key: plausible, metric: overall/plausible_share, header: plausible steps, fmt: .3f}
# MIND against each other predictor on the same scenarios: actorCR6 (collided actors / actors) with
# the paired bootstrap interval of the difference (mind.report.tables.paired_comparisons)
paired:
  by: method
  reference: mind
  metrics: {num_collided/num_actors: ratio, min_fde: mean}
  keys: [scenario_id]
  file: scenarios.csv
paper:
  av2_test/fjmp: {ade: 0.81, fde: 1.89, mr: 0.23, cr: 0.01}
  av2_test/ffinet: {ade: 0.77, fde: 1.77, mr: 0.24, cr: 0.02}
  av2_test/mind: {ade: 0.70, fde: 1.62, mr: 0.20, cr: 0.009}
