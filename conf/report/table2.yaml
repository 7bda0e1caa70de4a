# Table II of the paper: effectiveness of AIME against single shot (SS) and brute-force search
# (BF-SRCH), 50 sequences per scenario kind, same network and delta for all methods.
#   python evaluate.py -m experiment=table2
# Jobs: mind.tasks.aime_effectiveness (conf/task/aime_effectiveness.yaml); each job's metrics.json
# holds means over its sequences under the metric keys below.
# Coverage: share of BF-SRCH's distinct interaction modalities the method's leaves contain
# (the job reports a fraction; scale 100 shows percent). Ours counts the agents near the ego in
# the modality tuple (task.modality_agents), the paper all moving agents. Comp.Cost: tree build
# wall time divided by the SS row of the same kind (relative_to), as in the paper. Network calls:
# ours only.
name: table2
title: "Table II: AIME effectiveness"
reference: "MIND paper, Table II"
aggregate: mean
rows:
  - name: kind
    source: data.kind
    labels: {highway: Highway, street: Street, intersection: Intersection}
  - name: method
    source: planner
    labels: ${planner_labels:tree}   # each planner variant's tree-builder name (mind/report/labels.py)
columns:
  - {key: coverage, metric: tree/coverage, header: Coverage (%), fmt: .1f, scale: 100}
  - {key: scen_num, metric: tree/num_leaves, header: Scen.Num, fmt: .1f}
  - {key: cost, metric: tree/wall_time_s, header: Comp.Cost (x SS), fmt: .1f, relative_to: {method: ss}}
  - {key: calls, metric: tree/network_calls, header: Network calls, fmt: .1f}
  # ours only: BF-SRCH modalities found per sequence (coverage's numerator), coverage pooled over
  # the sequences, and the share of the method's own modalities that BF-SRCH's leaves also hold
  - {key: found, metric: tree/modalities_found, header: Modalities found, fmt: .1f}
  - {key: pooled, metric: tree/pooled_coverage, header: Pooled coverage (%), fmt: .1f, scale: 100}
  - {key: precision, metric: tree/modality_precision, header: Own modalities in BF-SRCH (%), fmt: .0f, scale: 100}
paper:
  highway/ss: {coverage: 93.6, scen_num: 6, cost: 1.0}
  highway/aime: {coverage: 96.4, scen_num: 11.4, cost: 2.7}
  highway/bf_srch: {coverage: 100.0, scen_num: 7776, cost: 1974.8}
  street/ss: {coverage: 79.2, scen_num: 6, cost: 1.0}
  street/aime: {coverage: 88.9, scen_num: 34.3, cost: 4.6}
  street/bf_srch: {coverage: 100.0, scen_num: 7776, cost: 2567.7}
  intersection/ss: {coverage: 17.8, scen_num: 6, cost: 1.0}
  intersection/aime: {coverage: 79.5, scen_num: 197.1, cost: 17.2}
  intersection/bf_srch: {coverage: 100.0, scen_num: 7776, cost: 3179.5}
