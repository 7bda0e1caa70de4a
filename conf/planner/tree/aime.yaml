# AIME scenario tree (paper §IV, Alg. 1; DESIGN §5). Built by hydra.utils.instantiate into a frozen,
# validated mind.tree.config.TreeConfig; every key can be overridden, e.g. planner.tree.beta=5.
_target_: mind.tree.config.TreeConfig
name: aime
branching: uncertainty        # branch at the first check step where max sigma_t / sigma_start > beta
beta: 9.0                     # uncertainty change-rate tolerance (upstream 9)
check_stride_steps: 2         # the rate is checked at absolute steps that are multiples of this
branch_interval_steps: 10     # only used by branching=fixed
delta_rad: 0.5235987755982988 # homotopy quantisation delta = pi/6 (upstream)
max_depth: 5                  # d_max (root = depth 0)
abandon_at_max_depth: true    # a node at d_max that would still branch is dropped
horizon_steps: 60             # T: 60 steps (6 s) for Table II / prediction; planners use 50
prob_floor: 1.0e-3            # prune scenarios whose path probability is below this
route_deviation_m: 10.0       # prune ego decisions farther than this (beyond sigma) from the route; null = off
merge: true                   # merge siblings with the same interaction modality
accumulate_covariance: true   # child covariance = own + parent's at the branch time
use_route: true               # condition the predictor on the route command
chunk_size: 512               # most pseudo-observations per network call
max_branch_nodes: null       # compute budget: most scenarios branching per depth (most probable first); null = no cap
velocity_window_steps: 9      # pseudo-observation velocities: slope of a causal least-squares fit over 0.9 s ...
velocity_fit_order: 2         # ... of degree 2 (chosen on validation re-prediction consistency: results/benchmarks/reprediction.md)
min_heading_speed_mps: 0.5    # slower predicted motion keeps the previous heading
dt_s: 0.1
