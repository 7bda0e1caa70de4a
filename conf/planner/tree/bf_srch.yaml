# Brute-force search: every node branches every 10 steps (1 s) down to depth 5, no merging, no
# pruning: K^5 = 7776 leaves for K = 6. Depths are predicted in chunks of chunk_size scenes.
_target_: mind.tree.config.TreeConfig
name: bf_srch
branching: fixed
beta: 9.0
check_stride_steps: 2
branch_interval_steps: 10
delta_rad: 0.5235987755982988
max_depth: 5
abandon_at_max_depth: false   # depth-5 nodes end at the horizon
horizon_steps: 60
prob_floor: 0.0
route_deviation_m: null
merge: false
accumulate_covariance: true
use_route: true
chunk_size: 256
max_branch_nodes: null       # compute budget: most scenarios branching per depth (most probable first); null = no cap
velocity_window_steps: 9      # pseudo-observation velocities: slope of a causal least-squares fit over 0.9 s ...
velocity_fit_order: 2         # ... of degree 2 (chosen on validation re-prediction consistency: results/benchmarks/reprediction.md)
min_heading_speed_mps: 0.5
dt_s: 0.1
