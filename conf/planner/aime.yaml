# Planner "aime": MIND: AIME scenario tree of the scene network + contingency planning (paper §IV-V),
# in the paper's setting: the tree of Alg. 1 at the builder's defaults (uncapped), no clearance
# margin, no emergency guard, the network's full input. Each closed-loop extra is an ablation row
# of its own (planner=aime_<guard|margin|cap|velocity_fit|prob_floor|input_budget|gamma>).
defaults:
  - tree: aime
  - tree_closed_loop@tree: none
  - base@_here_: network_tree
  - _self_

name: aime
