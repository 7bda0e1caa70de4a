# Trajectory optimiser of the contingency planner: batched tree iLQR + reward-based selection.
# Every node is a frozen, validated dataclass built by hydra.utils.instantiate.
_target_: mind.planning.reward.ContingencyPlannerConfig
ilqr:
  _target_: mind.planning.ilqr.ILQRConfig
  dynamics:
    _target_: mind.planning.dynamics.BicycleConfig
    dt_s: 0.2            # planning step (upstream 0.2 s); horizon = number of steps of the tree (25 -> 5 s)
    wheelbase_m: 2.8
  limits:                # soft kinematic limits (squared-hinge barriers)
    _target_: mind.planning.costs.KinematicLimits
    speed_min_mps: 0.0
    speed_max_mps: 8.0
    accel_min_mps2: -6.0
    accel_max_mps2: 4.0
    steer_max_rad: 0.2
  costs:
    _target_: mind.planning.costs.CostWeights
    route_lateral: 1.0          # 1/m^2, squared distance to the reference polyline
    route_heading: 2.0          # 1/rad^2, heading error to the nearest route segment
    speed: 1.0                  # s^2/m^2, (v - v_target)^2
    accel: 0.2
    jerk: 0.1
    steer_rate: 5.0
    steer: 1.0
    lateral_accel: 0.1
    limits: 100.0               # squared-hinge barrier weight (speed, accel, steer)
    decision: 0.2               # gamma: squared Mahalanobis distance to the ego-decision Gaussian
    decision_min_std_m: 0.5     # floor on the ego-decision std (m)
    collision: 200.0            # G(h) = collision * h^2, h = max(D_bnd - D, 0)
    collision_violation_prob: 0.05   # p: D_bnd = sqrt(chi2.ppf(1 - p, 2))
    collision_margin_m: 0.0     # clearance added around every agent's footprint (m); 0 = the paper's cost
    # ego footprint: a length x width box whose centre lies ego_offset_m ahead of the state's (x, y)
    # along the heading, covered by ego_circles equal circles (radius: half-diagonal of a
    # length/ego_circles x width sub-box). The closed-loop task sets ego_offset_m per episode from its
    # simulator's config.ego_box_offset_m (AV2: 1.4, the logged rear axle; synthetic: 0.0).
    ego_offset_m: 0.0
    ego_length_m: 4.6           # the simulator's vehicle box (mind.types.BOX_SIZE_M)
    ego_width_m: 1.9
    ego_circles: 3
    distance_eps: 1.0e-6
  solver:
    _target_: mind.planning.ilqr.SolverConfig
    max_iterations: 30
    rel_tolerance: 1.0e-4
    line_search_steps: [1.0, 0.5, 0.25, 0.1, 0.03]
    line_search: backtracking   # or parallel: all steps rolled out at once (wide GPU batches)
    armijo: 1.0e-4
    reg_init: 1.0e-6
    reg_min: 1.0e-9
    reg_max: 1.0e8
    reg_factor: 10.0
    dtype: float64
    backend: auto        # auto: numpy float64 kernel on the CPU (bicycle + MIND cost); torch: always torch
    compiled: true       # numpy kernel: rollout and backward pass as compiled (numba) step loops; false: numpy per layer
    seed_steer_rate: 1.0e-3   # rad/s of the default start (breaks the mirror symmetry of a zero-steer start)
    hard_limits: true    # clamp steer to ±limits.steer_max_rad and floor speed at limits.speed_min_mps in every rollout
  fallback:
    _target_: mind.planning.ilqr.FallbackConfig
    brake_decel_mps2: 3.0
    max_speed_mps: 40.0
    max_abs_accel_mps2: 15.0
    max_abs_steer_rad: 0.8
reward:
  _target_: mind.planning.reward.RewardConfig
  lambda_safe: 10.0   # a near-contact step (F_safe -1 per agent) outweighs 2 m/s of lost speed (F_eff -0.5 per m/s) by 10x
  lambda_eff: 0.5
  lambda_comf: 0.1
  prob_exponent: 1.0
  safe_mahalanobis: 3.0
  comfort_accel: 1.0
  comfort_jerk: 0.1
  comfort_steer_rate: 1.0
  comfort_lateral_accel: 0.2
