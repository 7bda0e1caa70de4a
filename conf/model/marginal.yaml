# Table I baseline: the same network (cpu sizes) trained with the marginal (per-agent WTA) loss.
defaults:
  - cpu
  - _self_
loss:
  assignment: marginal
