# Constant-velocity baseline (Table I), same JointPrediction output as the network
# (mind.model.baselines.ConstantVelocityConfig at its defaults: one world, sigma growing with time).
defaults:
  - /schema@config: mind.model.baselines.ConstantVelocityConfig
  - _self_

_target_: mind.model.baselines.ConstantVelocityPredictor
