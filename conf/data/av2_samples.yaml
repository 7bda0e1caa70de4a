# The four real AV2 samples beside the checkout (../shared/av2_samples, a flat folder: no split).
# Used by Table I's AV2 rows and the closed-loop demos; a full download uses data=av2 (extended here).
defaults:
  - av2
  - _self_

num_workers: 0
av2:
  root: ${paths.root_dir}/../shared/av2_samples
  test_split: ""
