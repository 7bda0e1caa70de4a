# best: lowest val/minFDE; last: rolling last.ckpt every N training steps, every epoch and at a
# SIGTERM / SIGINT (exact resume, mid-epoch too: `ckpt_path=<output_dir>/checkpoints/last.ckpt`).
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "best-epoch{epoch:03d}-minFDE{val/minFDE:.3f}"
  auto_insert_metric_name: false
  monitor: val/minFDE
  mode: min
  save_top_k: 1
  save_last: false
last_checkpoint:
  _target_: mind.model.lit_module.RollingLastCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  save_top_k: 0
  save_last: true
  every_n_train_steps: 200
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
# train/wall_s: training wall seconds (validation excluded, continued across resumes), the compute
# axis of python -m mind.report.learning_curve
training_clock:
  _target_: mind.model.lit_module.TrainingClock
