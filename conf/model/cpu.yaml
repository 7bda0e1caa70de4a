# Small CPU default of the scene predictor (batch-1 forward of 50 agents / 150 lanes under
# 25 ms on 2 cores, see results/benchmarks/model.md). Each fusion token attends to its 32
# nearest real tokens (num_neighbors); model=paper uses full attention.
_target_: mind.model.lit_module.ScenePredictionModule
use_route: true
route_dropout: 0.2
num_plot_scenes: 1
net:
  _target_: mind.model.network.ScenePredictor
  config:
    _target_: mind.model.network.NetworkConfig
    d_model: 64
    d_edge: 32
    num_heads: 4
    num_fusion_layers: 2
    d_ffn: 128
    dropout: 0.0
    num_neighbors: 32
    num_modes: 6
    num_future_steps: 60
    agent_channels: [32, 64]
    agent_blocks_per_scale: 1
    lane_hidden: 64
    num_decoder_blocks: 2
    use_route: true
    sigma_min_m: 0.05
    rho_max: 0.95
    pos_scale_m: 20.0
    vel_scale_mps: 10.0
    rpe_dist_scale_m: 50.0
    cv_prior: true
    dt_s: 0.1
loss:
  _target_: mind.model.losses.LossConfig
  assignment: joint
  nll_weight: 1.0
  reg_weight: 0.0
  cls_weight: 1.0
  margin: 1.0
  smooth_l1_beta_m: 1.0
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  lr: 1.0e-3
  weight_decay: 1.0e-2
scheduler:
  _target_: mind.model.lit_module.ScheduleConfig
  warmup_steps: 100
  warmup_start_factor: 0.01
  min_lr_factor: 0.01
  total_steps: null
