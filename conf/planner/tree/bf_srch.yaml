# Brute-force search: every node branches every branch_interval_steps (10 steps, 1 s) down to
# depth 5, no merging, no pruning: K^5 = 7776 leaves for K = 6. Depths are predicted in chunks of
# chunk_size scenes.
defaults:
  - base
  - _self_

name: bf_srch
branching: fixed
abandon_at_max_depth: false   # depth-5 nodes end at the horizon
prob_floor: 0.0
route_deviation_m: null
merge: false
chunk_size: 256
