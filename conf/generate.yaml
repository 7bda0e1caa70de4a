# Synthetic scenario generation: python -m mind.data.generate kind=intersection num_scenes=20 seed=0 out_dir=DIR
# Writes DIR/<scenario_id>/{scenario_<id>.parquet, log_map_archive_<id>.json} (AV2 layout).
defaults:
  # generator settings (mind.data.synthetic.SyntheticConfig) at their dataclass defaults
  - /schema@synthetic: mind.data.synthetic.SyntheticConfig
  # kind=av2_map: scene settings (mind.data.synthetic.real_map.RealMapConfig) and route tables
  # (mind.data.synthetic.real_map_layout.RealMapRoutes) at their dataclass defaults
  - /schema@real_map: mind.data.synthetic.real_map.RealMapConfig
  - /schema@real_map_routes: mind.data.synthetic.real_map_layout.RealMapRoutes
  - override hydra/job_logging: stdout
  - _self_

kind: intersection        # intersection | street | highway | av2_map (synthetic traffic on a real map)
map: null                 # kind=av2_map: a log_map_archive_*.json or an AV2 scenario folder (only its map is read)
num_scenes: 20
seed: 0                   # scene i uses seed + i (scenario id synthetic-<kind>-<seed + i>; av2_map: av2map-<map id>-<seed + i>)
out_dir: data/synthetic/${kind}
overwrite: true           # false: skip scenes whose folder already exists

hydra:
  run:
    dir: ${out_dir}
  output_subdir: null
  job:
    chdir: false
