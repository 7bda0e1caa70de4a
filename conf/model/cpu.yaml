# Small CPU default of the scene predictor (batch-1 forward of 50 agents / 150 lanes under
# 25 ms on 2 cores, see results/benchmarks/model.md): mind.model.network.NetworkConfig,
# LossConfig (joint WTA + max-margin) and the warm-up / cosine schedule at their dataclass defaults.
# Each fusion token attends to its 32 nearest real tokens (num_neighbors); model=paper uses full
# attention.
defaults:
  - /schema@net.config: mind.model.network.NetworkConfig
  - /schema@loss: mind.model.losses.LossConfig
  - /schema@scheduler: mind.model.lit_module.ScheduleConfig
  - _self_

_target_: mind.model.lit_module.ScenePredictionModule
use_route: true
route_dropout: 0.2
num_plot_scenes: 1
net:
  _target_: mind.model.network.ScenePredictor
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  lr: 1.0e-3
  weight_decay: 1.0e-2
