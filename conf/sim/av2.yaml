# Closed-loop simulation on AV2 logs (DESIGN §7): the ego is handed to the planner at 4.0 s
# (step 40) and driven until 10 s; every other track replays its log (non-reactive).
_target_: mind.tasks.suite.SimSuite
_convert_: object   # nested lists of dataclasses stay dataclasses
config:
  _target_: mind.sim.env.SimConfig
  plan_rate_hz: 10.0
  substep_s: 0.02
  episode_length_s: 10.0
  handover_time_s: 4.0
  target_speed_mps: 8.0
  wheelbase_m: 2.8
  ego_box_offset_m: 1.4   # AV2 logs the ego at its rear axle
  history_steps: 50
  max_speed_mps: 20.0
  min_accel_mps2: -8.0
  max_accel_mps2: 5.0
  max_steer_rad: 0.6
  max_jerk_mps3: 30.0
  max_steer_rate_radps: 2.0
  observation_noise_m: 0.0
  route_match:
    _target_: mind.sim.route.MatchConfig
    heading_weight: 20.0
    max_lateral_m: 4.0
    lane_change_cost: 25.0
    min_length_m: 150.0
    extension_m: 30.0
    backward_m: 10.0
agents:
  _target_: mind.sim.agents.AgentsConfig
  default_behavior: replay
  reactive_types: [vehicle, bus, motorcyclist, cyclist]
  idm:
    _target_: mind.sim.agents.IDMConfig
    desired_speed_mps: null   # each agent's largest logged speed
    min_desired_speed_mps: 0.5
    time_headway_s: 1.5
    min_gap_m: 2.0
    max_accel_mps2: 1.5
    comfort_decel_mps2: 2.0
    max_decel_mps2: 8.0
    exponent: 4.0
    lateral_threshold_m: 1.8
    lookahead_m: 60.0
    path_spacing_m: 0.5
    path_extension_m: 100.0
    path_points: 320
    param_jitter: 0.0
    # gap acceptance at crossings with the ego's route (as the synthetic generator's drivers do)
    yield_to_ego: true
    conflict_radius_m: 2.0        # path points this close to the ego route are in the conflict zone
    conflict_min_angle_deg: 20.0  # shallower meetings are a shared lane (plain IDM leader rule)
    critical_gap_s: 1.5           # the follower goes first only if it arrives this much before the ego
    commit_decel_mps2: 3.5        # ... or if stopping before the zone would need harder braking
    stop_margin_m: 1.5            # a yielding follower stops this far before the zone (a stop line)
    yield_range_m: 50.0
  agents: []
metrics:
  _target_: mind.metrics.driving.DrivingMetricsConfig
  comfort:
    _target_: mind.metrics.driving.ComfortBounds
    min_lon_accel_mps2: -4.05
    max_lon_accel_mps2: 2.40
    max_abs_lon_jerk_mps3: 4.13
  ttc_horizon_s: 5.0
  ttc_step_s: 0.1
  moving_speed_mps: 0.1
scenarios: []
