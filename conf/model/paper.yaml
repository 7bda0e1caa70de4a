# Paper-size network (SIMPL encoder: d=128, 6 fusion layers, 8 heads, full attention; K=6).
defaults:
  - cpu
  - _self_
net:
  config:
    d_model: 128
    d_edge: 128
    num_heads: 8
    num_fusion_layers: 6
    d_ffn: 512
    dropout: 0.1
    num_neighbors: 0
    agent_channels: [32, 64, 128]
    agent_blocks_per_scale: 2
    lane_hidden: 128
    num_decoder_blocks: 3
scheduler:
  warmup_steps: 1000
