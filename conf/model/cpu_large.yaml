# A larger CPU model for the accuracy-vs-compute comparison of the predictor-at-scale issue: the CPU
# default (conf/model/cpu.yaml) widened to d=96 with 3 fusion layers and a third history scale; every
# other setting as model=cpu.
#   python train.py model=cpu_large
defaults:
  - cpu
  - _self_

net:
  config:
    d_model: 96
    d_edge: 48
    num_fusion_layers: 3
    d_ffn: 192
    agent_channels: [32, 64, 96]
    lane_hidden: 96
