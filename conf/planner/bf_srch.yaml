# Planner "bf_srch": brute-force-search tree (branch every 1 s to depth 5: 6^5 leaves, slow) +
# contingency planning; the closed-loop settings are NN+CP's (planner/mixin/closed_loop.yaml).
defaults:
  - tree: bf_srch
  - tree_closed_loop@tree: none
  - base@_here_: network_tree
  - _self_

name: bf_srch
