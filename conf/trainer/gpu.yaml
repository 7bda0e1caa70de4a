defaults:
  - cpu
  - _self_
accelerator: gpu
precision: 16-mixed
max_epochs: 50
