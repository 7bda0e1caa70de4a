# Synthetic scenario generation: python -m mind.data.generate kind=intersection num_scenes=20 seed=0 out_dir=DIR
# Writes DIR/<scenario_id>/{scenario_<id>.parquet, log_map_archive_<id>.json} (AV2 layout).
defaults:
  - override hydra/job_logging: stdout
  - _self_

kind: intersection        # intersection | street | highway | av2_map (synthetic traffic on a real map)
map: null                 # kind=av2_map: a log_map_archive_*.json or an AV2 scenario folder (only its map is read)
num_scenes: 20
seed: 0                   # scene i uses seed + i (scenario id synthetic-<kind>-<seed + i>; av2_map: av2map-<map id>-<seed + i>)
out_dir: data/synthetic/${kind}
overwrite: true           # false: skip scenes whose folder already exists

synthetic:
  _target_: mind.data.synthetic.SyntheticConfig
  intersection_min_vehicles: 4
  intersection_max_vehicles: 12
  intersection_max_pedestrians: 4
  street_min_agents: 5
  street_max_agents: 15
  highway_min_vehicles: 10
  highway_max_vehicles: 30
  cyclist_prob: 0.3
  ramp_prob: 0.5
  lane_change_intent_prob: 0.3
  style_prob_timid: 0.25
  style_prob_normal: 0.5
  style_prob_aggressive: 0.25
  scored_radius_m: 40.0
  max_abs_accel_mps2: 6.0
  position_noise_m: 0.0
  max_attempts: 12
  frame_offset_m: 5000.0

# kind=av2_map: scene settings and route tables at their dataclass defaults (override with +real_map.<key>=...)
real_map:
  _target_: mind.data.synthetic.real_map.RealMapConfig
real_map_routes:
  _target_: mind.data.synthetic.real_map_layout.RealMapRoutes

hydra:
  run:
    dir: ${out_dir}
  output_subdir: null
  job:
    chdir: false
