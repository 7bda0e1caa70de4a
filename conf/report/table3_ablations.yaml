# Table III's ablations: each paper planner (the main rows of table3.yaml, in the paper's setting)
# beside its ablation rows, the paper's planner plus one extra (conf/planner/<base>_<extra>.yaml,
# mind.report.labels.ABLATIONS): emergency guard, collision margin, input budget, AIME branch cap,
# one-step pseudo-observation velocities, AIME pruning floor, MIND's own decision weight, and MB+CP's
# simple (fixed-branch, expectation-scored) form. Written by the same sweep:
#   python evaluate.py -m experiment=table3
# Columns and intervals as table3.yaml, and a paired test of each ablation row against its paper
# planner on the same episodes; no paper numbers (the paper has no such rows).
name: table3_ablations
title: "Table III ablations: the paper's planners and one extra each"
reference: "ours only (the paper reports the bare planners)"
aggregate: mean
rows:
  - name: scenario
    source: scenario
    labels:
      scen1: Public MIND demo 24520ce8 (AV2 val)
      scen2: Public MIND demo 624a047f (AV2 val)
      scen3: Public MIND demo 08a8b0c9 (AV2 val)
      suite: Synthetic suite
      suite_slow: Synthetic suite (slow hand-over)
  - name: method
    source: planner
    labels: ${planner_labels:planner}
columns:
  - {key: avg_spd, metric: sim/avg_speed_mps, header: avgSpd (m/s), fmt: .2f, interval: true}
  - {key: max_abs_acc, metric: sim/max_abs_acc_mps2, header: maxAbsAcc (m/s^2), fmt: .2f}
  - {key: rms_acc, metric: sim/rms_acc_mps2, header: rmsAcc (m/s^2), fmt: .2f, interval: true}
  - {key: collisions, metric: sim/collisions, header: Collision share, fmt: .2f, interval: true}
  - {key: at_fault, metric: sim/at_fault_collision, header: At-fault collision share, fmt: .2f, interval: true}
  - {key: latency, metric: sim/latency_median_s, header: Median plan (ms), fmt: .0f, scale: 1000}
# each ablation row against the paper planner it extends, on the episodes both ran (same scenario and seed)
paired:
  by: method
  reference: ${planner_ablations:}
  metrics: {collision: share, avg_speed_mps: mean, rms_acc_mps2: mean}
