# Single-shot scenario tree: one network call, K end nodes, no branching, merging or pruning
# (same delta as AIME: Table II compares the trees at the same modality hyper-parameters).
defaults:
  - base
  - _self_

name: ss
branching: none
max_depth: 1
merge: false
prob_floor: 0.0
route_deviation_m: null
