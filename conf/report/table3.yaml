# Table III of the paper: closed-loop planning (conf/experiment/table3.yaml).
#   python evaluate.py -m experiment=table3   (also writes the ablation table, table3_ablations.yaml)
# Rows: three public MIND demo scenarios (AV2 samples, or their synthetic stand-ins when the samples
# are absent), the synthetic intersection suites (means over task.num_episodes episodes; ours only):
# all hand-overs, and only those at <= 5 m/s; then the paper's Scen. I-III numbers in rows of their own.
# avgSpd (m/s, higher is better), maxAbsAcc and rmsAcc (m/s^2, lower is better) per episode;
# the collision shares (any contact; contacts the ego caused) and the median planning latency are ours only.
# interval: true shows each cell's 95 % interval over its episodes (Wilson / bootstrap, mind.metrics.intervals).
name: table3
title: "Table III: closed-loop planning"
reference: "MIND paper, Table III (AV2 validation scenarios I-III)"
aggregate: mean
rows:
  - name: scenario
    source: scenario
    # the AV2 rows are three public MIND demo scenarios (AV2 val, ../shared/av2_samples); nothing shows
    # they are the paper's Scen. I-III, whose numbers stand in their own rows below ours (paper_scen*)
    labels:
      scen1: Public MIND demo 24520ce8 (AV2 val)
      scen2: Public MIND demo 624a047f (AV2 val)
      scen3: Public MIND demo 08a8b0c9 (AV2 val)
      suite: Synthetic suite
      suite_slow: Synthetic suite (slow hand-over)
      paper_scen1: "Paper: Scen. I (AV2 val, scene not released)"
      paper_scen2: "Paper: Scen. II (AV2 val, scene not released)"
      paper_scen3: "Paper: Scen. III (AV2 val, scene not released)"
  - name: method
    source: planner
    labels: ${planner_labels:planner}   # each planner variant's name (mind/report/labels.py)
    # the paper's planners in the paper's setting (mind.report.labels.PAPER_PLANNERS); the sweep's
    # ablation rows go to table3_ablations
    only: [mb_cp, nn_cp, aime]
columns:
  - {key: avg_spd, metric: sim/avg_speed_mps, header: avgSpd (m/s), fmt: .2f, interval: true}
  - {key: max_abs_acc, metric: sim/max_abs_acc_mps2, header: maxAbsAcc (m/s^2), fmt: .2f}
  - {key: rms_acc, metric: sim/rms_acc_mps2, header: rmsAcc (m/s^2), fmt: .2f, interval: true}
  - {key: collisions, metric: sim/collisions, header: Collision share, fmt: .2f, interval: true}
  - {key: at_fault, metric: sim/at_fault_collision, header: At-fault collision share, fmt: .2f, interval: true}
  - {key: latency, metric: sim/latency_median_s, header: Median plan (ms), fmt: .0f, scale: 1000}
# MIND against each baseline on the episodes both ran (same scenario and seed; mind.report.tables.paired_comparisons)
paired:
  by: method
  reference: aime
  metrics: {collision: share, avg_speed_mps: mean, rms_acc_mps2: mean}
paper:
  paper_scen1/mb_cp: {avg_spd: 4.00, max_abs_acc: 1.53, rms_acc: 0.75}
  paper_scen1/nn_cp: {avg_spd: 3.42, max_abs_acc: 1.65, rms_acc: 0.84}
  paper_scen1/aime: {avg_spd: 4.25, max_abs_acc: 0.89, rms_acc: 0.59}
  paper_scen2/mb_cp: {avg_spd: 3.83, max_abs_acc: 1.01, rms_acc: 0.82}
  paper_scen2/nn_cp: {avg_spd: 3.25, max_abs_acc: 1.30, rms_acc: 0.98}
  paper_scen2/aime: {avg_spd: 4.14, max_abs_acc: 0.99, rms_acc: 0.76}
  paper_scen3/mb_cp: {avg_spd: 2.24, max_abs_acc: 1.22, rms_acc: 0.67}
  paper_scen3/nn_cp: {avg_spd: 2.42, max_abs_acc: 1.43, rms_acc: 0.74}
  paper_scen3/aime: {avg_spd: 2.63, max_abs_acc: 1.04, rms_acc: 0.66}
