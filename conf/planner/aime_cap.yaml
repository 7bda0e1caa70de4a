# Ablation row "aime_cap": MIND with a compute budget on its AIME tree: the 6 most probable scenarios
# branch per depth (Alg. 1 branches every one; on 2 CPU cores one pseudo-observation costs ~15-20 ms).
# The cap of 6 was set after MIND hit the left-turning car of demo 24520ce8, an episode Table III
# reports: it is an ablation row only, never a main-row setting, until a tuning study chooses a cap.
# Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_cap
tree:
  max_branch_nodes: 6
