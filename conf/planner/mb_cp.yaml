# Planner "mb_cp" (MB+CP baseline, MARC-style): model-based lane-following hypotheses per agent
# (constant velocity / IDM free road / yield speed profiles, covariance growing with time) and
# go / keep / yield ego policies, feeding the same contingency planner as MIND.
# See mind/planning/model_based.py. No network is loaded.
defaults:
  - optim: ilqr
  - bridge: default
  - guard: emergency
  - _self_

_target_: mind.planning.model_based.ModelBasedPlanner
_partial_: true
name: mb_cp
model:
  _target_: mind.planning.model_based.ModelBasedConfig
  agent_radius_m: 60.0
  max_agents: 32
  lane_points: 20
  lane_match_radius_m: 2.5
  lane_heading_tol_rad: 0.8
  path_depth: 3               # lanes per path: the matched lane + 2 successor hops
  max_paths_per_agent: 3
  max_paths_per_lane: 6
  profile_probs: [0.4, 0.4, 0.2]   # constant velocity, IDM free road, yield
  idm_desired_speed_mps: 8.0
  idm_max_accel_mps2: 1.5
  yield_decel_mps2: 2.0
  sigma0_m: 0.3
  sigma_lon_growth_mps: 0.8
  sigma_lat_growth_mps: 0.25
  num_key_agents: 2           # scenarios = combinations of the key agents' top hypotheses
  hypotheses_per_key_agent: 2
  branch_step: 10             # trunk of 1 s before the scenarios branch
  ego_go_accel_mps2: 1.0
  ego_yield_decel_mps2: 2.0
  ego_sigma0_m: 0.5
  ego_sigma_growth_mps: 0.5
optim:
  ilqr:
    solver:
      max_iterations: 10   # real-time budget per 10 Hz cycle (warm-started from the previous plan); benchmarks solve to 30
    costs:
      collision: 1000.0    # closed loop: chosen on the tune seeds (results/tune_collision_weight.md); the optimiser's default 200
      # clearance around every agent's box in the collision cost and the reward's safety term, chosen per
      # planner on `tune` + `tune_slow` (results/tune_collision_margin.md; the paper's cost has none)
      collision_margin_m: 0.75
