# Argoverse 2 motion forecasting (DESIGN §3.1): <root>/{train,val,test}/<scenario_id>/.
#   AV2_ROOT=/data/av2 python train.py data=av2
#   python evaluate.py ... data=av2 data.av2.root=../shared/av2_samples data.av2.test_split=""
# The module's test split reads AV2 "val" by default (AV2 "test" has no ground-truth future).
_target_: mind.data.datamodule.SceneDataModule
source: av2
cache_dir: ${oc.env:MIND_CACHE_DIR,cache}/features
kind: null
batch_size: 32
eval_batch_size: 32
num_workers: 4
pin_memory: true
prepare_workers: 0
# train order of epoch e: a permutation seeded by shuffle_seed + e (the run's seed; resumable)
shuffle_seed: ${oc.select:seed,0}
features:
  _target_: mind.data.features.FeatureConfig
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
av2:
  _target_: mind.data.datamodule.AV2Source
  root: ${oc.env:AV2_ROOT,data/av2}
  train_split: train
  val_split: val
  test_split: val
  max_scenarios: null
