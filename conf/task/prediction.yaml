# Table I protocol: K=6 joint worlds of all scored agents, official av2 metrics.
name: prediction
runner:
  _target_: mind.tasks.prediction.run
  _partial_: true
use_route: true
