# Ablation row "aime_cap": MIND with a compute budget on its AIME tree: the 6 most probable scenarios
# branch per depth (Alg. 1 branches every one; on 2 CPU cores one pseudo-observation costs ~15-20 ms).
# Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_cap
tree:
  max_branch_nodes: 6
