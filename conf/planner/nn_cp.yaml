# Planner "nn_cp": NN+CP baseline: single-shot tree of the same network + the same contingency planner.
defaults:
  - tree: ss
  - tree_closed_loop@tree: none
  - base@_here_: network_tree
  - _self_

name: nn_cp
