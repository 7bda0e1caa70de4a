# Single-shot scenario tree: one network call, K end nodes, no branching, merging or pruning.
_target_: mind.tree.config.TreeConfig
name: ss
branching: none
beta: 9.0
check_stride_steps: 2
branch_interval_steps: 10
delta_rad: 0.5235987755982988 # same delta as AIME (Table II: same modality hyper-parameters)
max_depth: 1
abandon_at_max_depth: true
horizon_steps: 60
prob_floor: 0.0
route_deviation_m: null
merge: false
accumulate_covariance: true
use_route: true
chunk_size: 512
max_branch_nodes: null       # compute budget: most scenarios branching per depth (most probable first); null = no cap
velocity_window_steps: 9      # pseudo-observation velocities: slope of a causal least-squares fit over 0.9 s ...
velocity_fit_order: 2         # ... of degree 2 (chosen on validation re-prediction consistency: results/benchmarks/reprediction.md)
min_heading_speed_mps: 0.5
dt_s: 0.1
