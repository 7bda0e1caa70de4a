# Synthetic interactive traffic (DESIGN §3.2), features cached on disk by config hash.
#   python train.py data=synthetic data.synthetic.num_train=20000 data.num_workers=4
#   python evaluate.py ... data.kind=highway          # one scenario family only
# features (mind.data.features.FeatureConfig) and synthetic (mind.data.sources.SyntheticSource:
# the scenario kinds and their mix, scenes per split, disjoint seed ranges [seed, seed + num) per
# split with the test seeds held out) at their dataclass defaults but num_test.
defaults:
  - /schema@features: mind.data.features.FeatureConfig
  - /schema@synthetic: mind.data.sources.SyntheticSource
  - _self_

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
synthetic:
  # held-out test scenes (the class default is 300): Table I needs ~4,800 scored actors to resolve
  # actorCR6 ~ 1 %
  num_test: 2000
