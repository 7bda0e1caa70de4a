# The closed-loop planners' network (the planning-at-25-Hz issue): model=cpu narrowed to d=32,
# 16 fusion neighbours and the last 2 s of history, so that AIME's trees of 40-160 predicted scenes
# cost a fraction of model=cpu's. Shape fixed from forward cost alone (no accuracy was compared
# before it was chosen); trained on model=cpu's data and schedule (checkpoints/README.md).
#   python train.py model=planner
defaults:
  - cpu
  - _self_

net:
  config:
    d_model: 32
    d_edge: 16
    num_heads: 2
    d_ffn: 64
    num_neighbors: 16
    agent_channels: [16, 32]
    lane_hidden: 32
    history_steps: 20
