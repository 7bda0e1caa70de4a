# AIME scenario tree (paper §IV, Alg. 1): the TreeConfig defaults (base.yaml) as they are.
defaults:
  - base
  - _self_
