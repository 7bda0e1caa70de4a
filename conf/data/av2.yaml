# Argoverse 2 motion forecasting (DESIGN §3.1): <root>/{train,val,test}/<scenario_id>/.
#   AV2_ROOT=/data/av2 python train.py data=av2
#   python evaluate.py ... data=av2 data.av2.root=../shared/av2_samples data.av2.test_split=""
# The module's test split reads AV2 "val" by default (AV2 "test" has no ground-truth future).
# features (mind.data.features.FeatureConfig) and av2 (mind.data.sources.AV2Source: the split
# folder of each module split, a cap on the scenario count) at their dataclass defaults.
defaults:
  - /schema@features: mind.data.features.FeatureConfig
  - /schema@av2: mind.data.sources.AV2Source
  - _self_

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
av2:
  root: ${oc.env:AV2_ROOT,data/av2}
