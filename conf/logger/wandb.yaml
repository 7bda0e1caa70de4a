# CSV is always written; wandb in addition, offline unless `logger.wandb.offline=false`.
defaults:
  - csv
  - _self_
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  save_dir: ${paths.output_dir}
  offline: true
  project: mind
  name: null
  log_model: false
  group: ""
  tags: []
