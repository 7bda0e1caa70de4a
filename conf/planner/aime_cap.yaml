# Ablation row "aime_cap": MIND with a compute budget on its AIME tree: only the most probable
# scenarios branch at each depth (Alg. 1 branches every one; on 2 CPU cores one pseudo-observation
# costs ~15-20 ms). An ablation row only; the main row is uncapped. Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_cap
tree:
  # chosen on 20 tune episodes per value, on top of the main row's weights (at 7bab774):
  # results/tuning/tune_aime_cap.md
  max_branch_nodes: 4
