# Synthetic interactive traffic (DESIGN §3.2), features cached on disk by config hash.
#   python train.py data=synthetic data.synthetic.num_train=20000 data.num_workers=4
#   python evaluate.py ... data.kind=highway          # one scenario family only
_target_: mind.data.datamodule.SceneDataModule
source: synthetic
cache_dir: ${oc.env:MIND_CACHE_DIR,cache}/features
kind: null
batch_size: 32
eval_batch_size: 32
num_workers: 2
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
synthetic:
  _target_: mind.data.datamodule.SyntheticSource
  kinds: [highway, street, intersection]
  mix: [1.0, 1.0, 1.0]
  num_train: 3000
  num_val: 300
  num_test: 2000             # held-out test scenes (Table I: ~4,800 scored actors, enough to resolve actorCR6 ~ 1 %)
  # disjoint seed ranges [seed, seed + num) per split; test seeds are held out
  train_seed: 0
  val_seed: 1000000
  test_seed: 2000000
  generator: null
