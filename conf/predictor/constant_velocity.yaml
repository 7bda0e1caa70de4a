# Constant-velocity baseline (Table I), same JointPrediction output as the network.
_target_: mind.model.baselines.ConstantVelocityPredictor
config:
  _target_: mind.model.baselines.ConstantVelocityConfig
