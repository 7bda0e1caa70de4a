# Planner "ss": the NN+CP planner (nn_cp.yaml) under its Table II name: single-shot tree of the
# scene network + contingency planning.
defaults:
  - nn_cp
  - _self_

name: ss
