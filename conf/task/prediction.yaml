# Table I protocol: K=6 joint worlds of all scored agents, official av2 metrics.
name: prediction
runner:
  _target_: mind.tasks.prediction.run
  _partial_: true
use_route: true
# Fig. 8: conditioned predictions (turn left / straight / right) of one synthetic intersection
render_figure: false
figure:
  kind: intersection
  seed: 2000000           # first synthetic test seed tried for a scene with a fork ahead of the ego
  out: ${results_dir}/figures/fig8_conditioned.png
