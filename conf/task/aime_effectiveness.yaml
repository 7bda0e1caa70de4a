# Table II task (paper §VII-B, DESIGN §5): effectiveness of the scenario-tree builder selected by
# `planner` (ss | aime | bf_srch; its `planner.tree` node) against the brute-force reference.
#   python evaluate.py task=aime_effectiveness planner=aime data.kind=intersection planner.tree.horizon_steps=60
#   python evaluate.py -m experiment=table2 planner=ss,aime,bf_srch data.kind=highway,street,intersection
# Per sequence: the BF-SRCH reference modality set (cached on disk, see reference_cache_dir), the
# method's tree, coverage / leaves / wall time / network calls; metrics.json holds the means
# (keys tree/coverage, tree/num_leaves, tree/wall_time_s, tree/network_calls as conf/report/table2.yaml
# reads them) and sequences.csv one row per sequence. See mind/tasks/aime_effectiveness.py.
defaults:
  # the reference tree: BF-SRCH with the method's horizon, delta and route setting (same network)
  - /planner/tree@reference: bf_srch
  # the SS and AIME trees of Fig. 9 (its BF-SRCH panel uses `reference`); built only for the figure
  - /planner/tree@figure.trees.ss: ss
  - /planner/tree@figure.trees.aime: aime
  # which agents enter the interaction-modality tuple of coverage, the same rule for every method
  # (mind.tree.coverage.ModalityAgentRule at its defaults: the nearest moving agents that some
  # root-prediction mode brings near the ego at the same step)
  - /schema@modality_agents: mind.tree.coverage.ModalityAgentRule
  # every tree builder with its own settings, open loop: no closed-loop tree knobs
  # (planner/tree_closed_loop/none.yaml; planner=aime's tuned ones are for closed loop only)
  - override /planner/tree_closed_loop@_global_.planner.tree: none
  - _self_

name: aime_effectiveness
runner:
  _target_: mind.tasks.aime_effectiveness.run
  _partial_: true

num_sequences: 50           # first N sequences of data.kind in the split
kind: ${data.kind}          # scenario family; null = all kinds of the split
split: test                 # test (Table II) | val (choose settings such as planner.tree.beta apart from it) | train
torch_threads: 1            # torch intra-op threads of this job (1 per job when jobs run in parallel)
warmup_calls: 2             # untimed network calls before the first tree (first-call allocations)
# BF-SRCH modality sets are cached here, keyed by scenario id, predictor weights hash and the
# reference / feature / agent-rule config hash, so the SS and AIME jobs of a sweep reuse them.
reference_cache_dir: ${oc.env:MIND_CACHE_DIR,cache}/aime_reference
# when the job's own tree config equals the reference's (the BF-SRCH job), report the cached
# build (its leaves, wall time, network calls; coverage 1) instead of building it a second time
reuse_reference_build: true

reference:
  horizon_steps: ${planner.tree.horizon_steps}
  delta_rad: ${planner.tree.delta_rad}
  use_route: ${planner.tree.use_route}

# Fig. 9 (predictions of SS / AIME / BF-SRCH with 2-sigma ellipses + the three topologies)
render_figure: false
figure:
  kind: intersection        # render only in the job of this kind (null = any)
  method: null              # ... and of this planner tree name (null = any)
  sequence: 0               # index of the sequence drawn
  out: ${results_dir}/figures/fig9_trees.png
  max_scenarios: 60         # most probable scenarios drawn per prediction panel
  trees:
    ss:
      horizon_steps: ${planner.tree.horizon_steps}
      delta_rad: ${planner.tree.delta_rad}
    aime:
      horizon_steps: ${planner.tree.horizon_steps}
      delta_rad: ${planner.tree.delta_rad}
