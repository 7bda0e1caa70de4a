data:
  features:
    _target_: mind.data.features.config.FeatureConfig
    max_agents: 64
    max_lanes: 160
    lane_points: 20
    history_steps: 50
    future_steps: 60
    agent_radius_m: 150.0
    lane_radius_m: 100.0
    include_crosswalks: true
    route_points: 20
    route_length_m: 100.0
    route_match_stride: 5
    route_match_max_dist_m: 8.0
    route_heading_weight_m: 5.0
    velocity_from_positions: false
    dt_s: 0.1
  av2:
    _target_: mind.data.sources.AV2Source
    root: ${oc.env:AV2_ROOT,data/av2}
    train_split: train
    val_split: val
    test_split: val
    max_scenarios: null
  _target_: mind.data.datamodule.SceneDataModule
  source: av2
  cache_dir: ${oc.env:MIND_CACHE_DIR,cache}/features
  kind: null
  batch_size: 32
  eval_batch_size: 32
  num_workers: 4
  pin_memory: true
  prepare_workers: 0
  shuffle_seed: ${oc.select:seed,0}
  root: ${paths.root_dir}/../shared/av2_samples
predictor:
  _target_: mind.model.lit_module.load_predictor
  ckpt_path: ${ckpt_path}
planner:
  tree:
    _target_: mind.tree.config.TreeConfig
    name: aime
    branching: uncertainty
    beta: 8.753372350630597
    check_stride_steps: 2
    branch_interval_steps: 10
    delta_rad: 0.7537790639413451
    max_depth: 5
    abandon_at_max_depth: true
    horizon_steps: 50
    prob_floor: 0.001
    route_deviation_m: 10.0
    merge: true
    accumulate_covariance: true
    use_route: true
    chunk_size: 512
    max_branch_nodes: null
    velocity_window_steps: 1
    velocity_fit_order: 1
    min_heading_speed_mps: 0.5
    dt_s: 0.1
  optim:
    _target_: mind.planning.reward.ContingencyPlannerConfig
    ilqr:
      _target_: mind.planning.ilqr.config.ILQRConfig
      dynamics:
        _target_: mind.planning.dynamics.BicycleConfig
        dt_s: 0.2
        wheelbase_m: 2.8
      limits:
        _target_: mind.planning.costs.config.KinematicLimits
        speed_min_mps: 0.0
        speed_max_mps: 8.0
        accel_min_mps2: -6.0
        accel_max_mps2: 4.0
        steer_max_rad: 0.2
      costs:
        _target_: mind.planning.costs.config.CostWeights
        route_lateral: 1.0
        route_heading: 2.0
        speed: 1.0
        accel: 0.2
        jerk: 0.1
        steer_rate: 5.0
        steer: 1.0
        lateral_accel: 0.1
        limits: 100.0
        decision: 0.19562534256923325
        decision_min_std_m: 0.5
        collision: 677.3172427790058
        collision_violation_prob: 0.05
        collision_margin_m: 0.0
        ego_offset_m: 0.0
        ego_length_m: 4.6
        ego_width_m: 1.9
        ego_circles: 3
        distance_eps: 1.0e-06
      solver:
        _target_: mind.planning.ilqr.config.SolverConfig
        max_iterations: 10
        rel_tolerance: 0.0001
        line_search_steps:
        - 1.0
        - 0.5
        - 0.25
        - 0.1
        - 0.03
        line_search: backtracking
        armijo: 0.0001
        reg_init: 1.0e-06
        reg_min: 1.0e-09
        reg_max: 100000000.0
        reg_factor: 10.0
        dtype: float64
        backend: auto
        compiled: true
        seed_steer_rate: 0.001
        hard_limits: true
      fallback:
        _target_: mind.planning.ilqr.config.FallbackConfig
        brake_decel_mps2: 3.0
        max_speed_mps: 40.0
        max_abs_accel_mps2: 15.0
        max_abs_steer_rad: 0.8
    reward:
      _target_: mind.planning.reward.RewardConfig
      lambda_safe: 2.7449691920604455
      lambda_eff: 1.5408042915607427
      lambda_comf: 0.1
      prob_exponent: 1.0
      safe_mahalanobis: 3.0
      comfort_accel: 1.0
      comfort_jerk: 0.1
      comfort_steer_rate: 1.0
      comfort_lateral_accel: 0.2
      cvar_alpha: 1.0
      policy_log_prior: 0.0
  bridge:
    _target_: mind.planning.planners.bridge.BridgeConfig
    horizon_steps: 50
    max_agents: 16
    agent_radius_m: 40.0
    route_behind_m: 10.0
    route_ahead_m: 120.0
    route_points: 48
    cov_floor_m2: 0.0001
    warm_start: true
    overlay: true
    overlay_ellipse_every_steps: 5
    device: cpu
    max_jerk_mps3: 30.0
    max_steer_rate_radps: 2.0
  guard:
    _target_: mind.planning.safety.EmergencyBrakeConfig
    enabled: false
    horizon_s: 1.0
    margin_m: 0.0
    decel_mps2: 6.0
    max_jerk_mps3: 30.0
    control_period_s: 0.1
    trajectory_dt_s: ${..optim.ilqr.dynamics.dt_s}
    ego_length_m: ${..optim.ilqr.costs.ego_length_m}
    ego_width_m: ${..optim.ilqr.costs.ego_width_m}
    ego_offset_m: 0.0
  inputs:
    _target_: mind.planning.planners.network.InputBudget
    max_agents: null
    max_lanes: null
  _target_: mind.planning.planners.NetworkTreePlanner
  _partial_: true
  name: aime_velocity_fit
paths:
  root_dir: ${hydra:runtime.cwd}
  output_dir: ${hydra:runtime.output_dir}
task_name: table3
seed: 0
ckpt_path: ${paths.root_dir}/checkpoints/mind_planner.ckpt
print_config: false
objective: null
skip_complete: true
results_dir: ${paths.root_dir}/results
fail_on_job_errors: true
sim:
  av2:
    _target_: mind.tasks.suite.SimSuite
    config:
      _target_: mind.sim.env.SimConfig
      plan_rate_hz: 10.0
      substep_s: 0.02
      episode_length_s: 10.0
      handover_time_s: 4.0
      target_speed_mps: 8.0
      wheelbase_m: 2.8
      ego_box_offset_m: 1.4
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
      _target_: mind.sim.agent_config.AgentsConfig
      default_behavior: replay
      reactive_types:
      - vehicle
      - bus
      - motorcyclist
      - cyclist
      idm:
        _target_: mind.sim.agent_config.IDMConfig
        desired_speed_mps: null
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
        yield_to_ego: true
        conflict_radius_m: 2.0
        conflict_min_angle_deg: 20.0
        critical_gap_s: 1.5
        commit_decel_mps2: 3.5
        stop_margin_m: 1.5
        yield_range_m: 50.0
      agents: []
    metrics:
      _target_: mind.metrics.driving.DrivingMetricsConfig
      comfort:
        _target_: mind.metrics.driving.ComfortBounds
        min_lon_accel_mps2: -4.05
        max_lon_accel_mps2: 2.4
        max_abs_lon_jerk_mps3: 4.13
      ttc_horizon_s: 5.0
      ttc_step_s: 0.1
      moving_speed_mps: 0.1
    scenarios:
    - _target_: mind.tasks.suite.ScenarioSetup
      scenario_id: 24520ce8-038f-4e5e-a455-8c06877504ab
      target_speed_mps: 4.0
    - _target_: mind.tasks.suite.ScenarioSetup
      scenario_id: f4eaa49a-74a1-4829-81b2-052a650878c3
      target_speed_mps: 8.0
    - _target_: mind.tasks.suite.ScenarioSetup
      scenario_id: 08a8b0c9-f93f-4ade-bcaa-e5348aeca381
      target_speed_mps: 8.0
    - _target_: mind.tasks.suite.ScenarioSetup
      scenario_id: 624a047f-598b-4d2f-ba4b-27e6699896dc
      target_speed_mps: 8.0
    _convert_: object
  synthetic:
    _target_: mind.tasks.suite.SimSuite
    config:
      _target_: mind.sim.env.SimConfig
      plan_rate_hz: 10.0
      substep_s: 0.02
      episode_length_s: 10.9
      handover_time_s: 4.9
      target_speed_mps: 8.0
      wheelbase_m: 2.8
      ego_box_offset_m: 0.0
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
      _target_: mind.sim.agent_config.AgentsConfig
      default_behavior: reactive
      reactive_types:
      - vehicle
      - bus
      - motorcyclist
      - cyclist
      - pedestrian
      idm:
        _target_: mind.sim.agent_config.IDMConfig
        desired_speed_mps: null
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
        yield_to_ego: true
        conflict_radius_m: 2.0
        conflict_min_angle_deg: 20.0
        critical_gap_s: 1.5
        commit_decel_mps2: 3.5
        stop_margin_m: 1.5
        yield_range_m: 50.0
      agents: []
    metrics:
      _target_: mind.metrics.driving.DrivingMetricsConfig
      comfort:
        _target_: mind.metrics.driving.ComfortBounds
        min_lon_accel_mps2: -4.05
        max_lon_accel_mps2: 2.4
        max_abs_lon_jerk_mps3: 4.13
      ttc_horizon_s: 5.0
      ttc_step_s: 0.1
      moving_speed_mps: 0.1
    scenarios: []
    _convert_: object
scenario: scen3
render: false
task:
  name: closed_loop
  runner:
    _target_: mind.tasks.closed_loop.run
    _partial_: true
  num_episodes: 300
  score_collision_penalty: 100.0
  num_threads: 1
  progress: false
  aliases:
    scen1:
      av2: 24520ce8-038f-4e5e-a455-8c06877504ab
      synthetic_seed: 3000101
      kind: intersection
    scen2:
      av2: 624a047f-598b-4d2f-ba4b-27e6699896dc
      synthetic_seed: 3000102
      kind: intersection
    scen3:
      av2: 08a8b0c9-f93f-4ade-bcaa-e5348aeca381
      synthetic_seed: 3000103
      kind: intersection
    suite:
      suite: true
      first_seed: 3000000
      kind: intersection
    suite_slow:
      suite: true
      first_seed: 3100000
      kind: intersection
      max_handover_speed_mps: 5.0
    tune:
      suite: true
      first_seed: 3500000
      kind: intersection
    tune_slow:
      suite: true
      first_seed: 3600000
      kind: intersection
      max_handover_speed_mps: 5.0
    tune_both:
      parts:
      - tune
      - tune_slow
    rescore:
      suite: true
      first_seed: 3550000
      kind: intersection
    rescore_slow:
      suite: true
      first_seed: 3650000
      kind: intersection
      max_handover_speed_mps: 5.0
    rescore_both:
      parts:
      - rescore
      - rescore_slow
